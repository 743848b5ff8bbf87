"""The motion planner: collision-free polylines with the stated clearance, on both scenes."""

import numpy as np
import pytest

from atvs_study.control.planner import Carried, Planner, PlannerConfig, box_distance, box_push
from sims.base import Box, Scene
from tests.atvs_study.modes_support import SYSTEMS, make_system


def segment_box_distance(a: np.ndarray, b: np.ndarray, box: Box) -> float:
    """Exact: the distance to a box is convex along a segment, so a ternary search finds it."""
    lo, hi = 0.0, 1.0
    f = lambda t: box_distance(a + t * (b - a), box)  # noqa: E731
    for _ in range(100):
        m1, m2 = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        if f(m1) <= f(m2):
            hi = m2
        else:
            lo = m1
    return min(f(0.0), f(1.0), f(0.5 * (lo + hi)))


def path_clearance(path: np.ndarray, scene: Scene) -> float:
    return min(
        segment_box_distance(path[k], path[k + 1], box)
        for k in range(len(path) - 1)
        for box in scene.obstacles
    )


def random_free_points(scene: Scene, n: int, margin: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    ws = scene.workspace
    c, h = np.array(ws.center), np.array(ws.half_size)
    out = []
    while len(out) < n:
        p = c + rng.uniform(-1, 1, 3) * h
        if all(box_distance(p, b) > margin for b in scene.obstacles):
            out.append(p)
    return np.array(out)


@pytest.mark.parametrize("name", SYSTEMS)
@pytest.mark.parametrize("style", ["lift", "shortest"])
def test_paths_keep_the_clearance_from_every_obstacle(name, style):
    scene = make_system(name).scene()
    clearance = 0.2
    planner = Planner(scene, PlannerConfig(clearance=clearance, style=style))
    pts = random_free_points(scene, 24, clearance + 0.01, seed=3)
    kinds = set()
    for a, b in zip(pts[::2], pts[1::2], strict=True):
        plan = planner.plan(a, b)
        kinds.add(plan.kind)
        assert plan.ok
        np.testing.assert_allclose(plan.points[0], a)
        np.testing.assert_allclose(plan.points[-1], b)
        assert path_clearance(plan.points, scene) >= clearance - 1e-6
    assert kinds - {"straight"}, "some pairs need a detour"


def test_carried_body_keeps_the_clearance_too():
    scene = make_system("loader2d-v1").scene()
    body = Carried(below=0.8, radius=0.3)
    planner = Planner(scene, PlannerConfig(clearance=0.15))
    a, b = np.array([1.2, 0.0, 3.0]), np.array([8.8, 0.0, 3.0])  # both clear, poles between
    plan = planner.plan(a, b, body)
    assert plan.ok and plan.kind in ("straight", "lift")
    # Sample the carried box along the path: its distance to every pole stays ≥ clearance.
    for k in range(len(plan.points) - 1):
        for t in np.linspace(0.0, 1.0, 200):
            p = plan.points[k] + t * (plan.points[k + 1] - plan.points[k])
            for box in scene.obstacles:
                lo = np.subtract(box.center, box.half_size)
                hi = np.add(box.center, box.half_size)
                body_lo = p - np.array([body.radius, body.radius, body.below])
                body_hi = p + np.array([body.radius, body.radius, 0.0])
                gap = np.maximum(np.maximum(lo - body_hi, body_lo - hi), 0.0)
                assert np.linalg.norm(gap) >= 0.15 - 1e-6


def test_lift_path_has_the_three_loader_states():
    scene = make_system("loader2d-v1").scene()
    planner = Planner(scene, PlannerConfig(clearance=0.15))
    body = Carried(below=0.6, radius=1.75)  # a 3.5 m log hanging 0.6 m under the hook
    start, goal = np.array([2.5, 0.0, 1.2]), np.array([7.5, 0.0, 1.2])
    plan = planner.plan(start, goal, body)
    pts = plan.points
    assert plan.ok and len(pts) == 4
    assert pts[1][0] == pytest.approx(2.5) and pts[1][2] > 1.2  # straight up out of store a
    assert pts[2][0] == pytest.approx(7.5) and pts[2][2] == pytest.approx(pts[1][2])  # across
    # over the poles: pole top 1.8 + clearance 0.15 + what hangs below 0.6
    assert pts[1][2] == pytest.approx(1.8 + 0.15 + 0.6, abs=2e-3)
    assert path_clearance(pts, scene) >= 0.15 - 1e-6


def test_graph_goes_around_what_it_cannot_go_over():
    wall = Box(name="wall", center=(0.0, 0.0, 2.0), half_size=(0.2, 2.0, 2.0))
    ws = Box(name="ws", center=(0.0, 0.0, 2.0), half_size=(5.0, 5.0, 2.0))  # top at z = 4
    scene = Scene(regions=(), obstacles=(wall,), workspace=ws)
    planner = Planner(scene, PlannerConfig(clearance=0.25))
    plan = planner.plan(np.array([-2.0, 0.0, 1.0]), np.array([2.0, 0.0, 1.0]))
    assert plan.kind == "graph" and plan.ok
    assert np.abs(plan.points[:, 1]).max() >= 2.0 + 0.25  # round an end of the wall
    assert path_clearance(plan.points, scene) >= 0.25 - 1e-6


def test_plan_via_passes_through_the_way_point():
    scene = make_system("loader2d-v1").scene()
    planner = Planner(scene)
    via = np.array([5.0, 0.0, 4.5])
    plan = planner.plan_via(np.array([2.5, 0, 3.0]), via, np.array([7.5, 0, 3.0]))
    assert any(np.allclose(p, via) for p in plan.points)


def test_way_point_inside_a_grown_obstacle_does_not_fold_the_path():
    # From a forwarder dry run: lowering a 4 m log into the bunk, the supervising operator
    # braked sideways; the way point 6 cm beside the tip lies inside the grown stakes.
    # Planned as given, the path climbed out, came back down to it and climbed again,
    # and the tracker hovered on the fold for the rest of the trial.
    scene = make_system("forwarder830-v1").scene()
    planner = Planner(scene)
    body = Carried(below=1.3 + 0.16 + 0.35, radius=2.0)
    tip, via = np.array([-2.97, 0.05, 5.02]), np.array([-3.03, 0.05, 5.02])
    goal = np.array([-3.2, 0.0, 3.2])
    plan = planner.plan_via(tip, via, goal, body)
    z = plan.points[:, 2]
    rises = np.flatnonzero(np.diff(z) > 1e-9)
    falls = np.flatnonzero(np.diff(z) < -1e-9)
    # one climb out of the bunk, then one descent to the goal: never down and up again
    assert rises.size and falls.size and rises.max() < falls.min()
    np.testing.assert_allclose(plan.points[-1], goal)
    np.testing.assert_allclose(plan.points[0], tip)


def test_end_inside_a_grown_obstacle_gets_a_vertical_portal():
    scene = make_system("loader2d-v1").scene()
    planner = Planner(scene, PlannerConfig(clearance=0.15))
    body = Carried(below=0.6, radius=1.75)
    goal = np.array([7.5, 0.0, 1.0])  # between the poles of store b
    plan = planner.plan(np.array([2.5, 0.0, 4.0]), goal, body)
    last, before = plan.points[-1], plan.points[-2]
    np.testing.assert_allclose(last, goal)
    assert before[0] == pytest.approx(7.5) and before[2] > 2.5  # straight down into it


def test_box_push_points_away():
    box = Box(name="b", center=(0, 0, 0), half_size=(1, 1, 1))
    d, n = box_push(np.array([2.0, 0.0, 0.0]), box)
    assert d == pytest.approx(1.0)
    np.testing.assert_allclose(n, [1, 0, 0])
    d, n = box_push(np.array([0.0, 0.0, 0.9]), box)
    assert d == 0.0
    np.testing.assert_allclose(n, [0, 0, 1])
