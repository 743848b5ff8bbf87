"""The trial monitor: collisions are contact bursts with obstacles, not every contact."""

import numpy as np
import pytest

from atvs_study.command import Command
from atvs_study.goal import TaskGoal
from atvs_study.loop import StepRecord
from atvs_study.monitor import COLLISION_GAP, TrialMonitor
from atvs_study.operators.base import OperatorInput
from atvs_study.protocol import TaskSpec
from sims.base import (
    Box,
    Contact,
    Gantry,
    GrappleAxes,
    JointKind,
    JointRole,
    JointSpec,
    JointSticks,
    Observation,
    PidGains,
    Scene,
    SystemSpec,
)
from sims.motors import LinearMotorParams

SPEC = SystemSpec(
    name="test",
    # a rail along world x; its tests script the automation, so no tip kinematics
    # are ever built from this description
    structure=Gantry(),
    joint_sticks=JointSticks(tip=("right_x",), rotator="left_x"),
    grapple=GrappleAxes(rotator_axis=(0.0, 0.0, 1.0), grip_axis=(1.0, 0.0, 0.0)),
    joints=(
        JointSpec(
            name="x",
            kind=JointKind.PRISMATIC,
            role=JointRole.TIP,
            lower=-10.0,
            upper=10.0,
            speed_limit=1.0,
            u_limit=1.0,
            motor=LinearMotorParams(f_max=1.0, u_lin=1.0),
            gains=PidGains(kp=1.0, ki=1.0),
        ),
    ),
)
TARGET = Box(name="store_b", center=(5.0, 0.0, 0.0), half_size=(1.0, 1.0, 1.0))
SCENE = Scene(
    regions=(TARGET,),
    obstacles=(Box(name="pole", center=(3.0, 0.0, 1.0), half_size=(0.05, 1.0, 1.0)),),
    workspace=TARGET,
)
TASK = TaskSpec(
    goal=TaskGoal(source="store_a", target="store_b"),
    time_limit=60.0,
    settle_time=0.5,
    rest_speed=0.05,
)


class Events:
    def __init__(self) -> None:
        self.rows: list[tuple[float, str, str, float | None]] = []

    def write(self, t, kind, detail="", value=None) -> None:
        self.rows.append((t, kind, detail, value))


def obs(t: float, contacts=()) -> Observation:
    return Observation(
        t=t,
        q=np.zeros(1),
        qd=np.zeros(1),
        tip=np.zeros(3),
        grapple_pos=np.zeros(3),
        grapple_quat=np.array([1.0, 0, 0, 0]),
        claw_opening=0.0,
        log_pos=np.array([[0.0, 0.0, 0.0]]),
        log_quat=np.array([[1.0, 0, 0, 0]]),
        contacts=tuple(contacts),
    )


def run(contact_times: dict[float, list[Contact]], steps: int = 200):
    events = Events()
    monitor = TrialMonitor(
        spec=SPEC, scene=SCENE, task=TASK, period=0.01, events=events, first=obs(0.0)
    )
    cmd = Command.direct(np.zeros(1))
    for k in range(steps):
        t = round(k * 0.01, 9)
        o = obs(t, contact_times.get(t, ()))
        monitor.update(StepRecord(k, t, o, OperatorInput.neutral(), cmd, np.zeros(1)))
    monitor.finish()
    return monitor, [r for r in events.rows if r[1] == "collision"]


def hit(t: float, impulse: float, b: str = "pole") -> Contact:
    return Contact(t=t, a="log0", b=b, impulse=impulse)


def test_a_scrape_of_chattering_contacts_is_one_collision_with_its_peak_impulse():
    times = {round(0.5 + 0.02 * k, 9): [hit(round(0.5 + 0.02 * k, 9), 1.0 + k)] for k in range(20)}
    monitor, rows = run(times)
    assert rows == [(0.5, "collision", "log0|pole", 20.0)]
    assert monitor.counts().collisions == 1
    assert monitor.counts().collision_impulse == pytest.approx(20.0)


def test_contacts_further_apart_than_the_gap_are_separate_collisions():
    t2 = round(0.5 + COLLISION_GAP + 0.05, 9)
    monitor, rows = run({0.5: [hit(0.5, 2.0)], t2: [hit(t2, 3.0)]})
    assert [(r[0], r[3]) for r in rows] == [(0.5, 2.0), (t2, 3.0)]
    assert monitor.counts().collisions == 2


def test_resting_on_the_ground_is_not_a_collision_and_open_bursts_are_flushed():
    monitor, rows = run({0.3: [hit(0.3, 50.0, b="ground")], 1.98: [hit(1.98, 4.0)]})
    assert rows == [(1.98, "collision", "log0|pole", 4.0)]  # written by finish()
    assert monitor.counts().collisions == 1


def test_the_lower_bound_is_the_sum_of_the_cycles_lower_bound_events():
    from dataclasses import replace

    from atvs_study.command import Event

    events = Events()
    monitor = TrialMonitor(
        spec=SPEC, scene=SCENE, task=TASK, period=0.01, events=events, first=obs(0.0)
    )
    assert monitor.counts().lower_bound is None  # no automated state finished: none
    plain = Command.direct(np.zeros(1))
    bounds = {0.5: ("to_pick", 3.25), 1.0: ("grab", 1.5), 1.5: ("task_state", 0.0)}
    for k in range(200):
        t = round(k * 0.01, 9)
        cmd = plain
        if t in bounds:
            state, value = bounds[t]
            kind = "task_state" if state == "task_state" else "lower_bound"
            cmd = replace(plain, events=(Event(t=t, kind=kind, detail=state, value=value),))
        monitor.update(StepRecord(k, t, obs(t), OperatorInput.neutral(), cmd, np.zeros(1)))
    assert monitor.counts().lower_bound == pytest.approx(4.75)
    assert [r[3] for r in events.rows if r[1] == "lower_bound"] == [3.25, 1.5]  # written too


def numpy_limit_hits(lower, upper, qs):
    """The monitor's limit rule as it was on arrays (stop 34): the reference of the
    float one. Returns (step, joint, q) of every hit."""
    span = np.where(np.isfinite(upper - lower), upper - lower, 0.0)
    tol = np.maximum(1e-4, 0.002 * span)
    at_limit = (qs[0] <= lower + tol) | (qs[0] >= upper - tol)
    hits = []
    for k, q in enumerate(qs):
        at = (q <= lower + tol) | (q >= upper - tol)
        clear = (q > lower + 2 * tol) & (q < upper - 2 * tol)
        hits += [(k, int(j), float(q[j])) for j in np.flatnonzero(at & ~at_limit)]
        at_limit = (at_limit | at) & ~clear
    return hits


def test_limit_hits_are_those_of_the_array_rule_on_random_walks_about_the_limits():
    """Joints wandering about their limits (finite, infinite, a span narrower than the
    hysteresis), with NaN readings now and then: the same hits at the same steps."""
    from dataclasses import replace

    # spans where lower + 2 tol and lower + tol + tol round apart, and infinite ones
    limits = [(-1.57, 1.57), (0.0, 0.04), (-np.inf, 2.9), (-2.5, np.inf), (-np.inf, np.inf)]
    joints = tuple(
        replace(SPEC.joints[0], name=f"j{i}", lower=lo, upper=hi)
        for i, (lo, hi) in enumerate(limits)
    )
    spec = replace(SPEC, joints=joints)
    lower, upper = np.array(limits).T
    rng = np.random.default_rng(8)
    span = np.where(np.isfinite(upper - lower), upper - lower, 0.0)
    tol = np.maximum(1e-4, 0.002 * span)
    # At each limit: enter exactly at its threshold (a hit), step back to one ulp short
    # of the clearing threshold, exactly onto it (neither clears) and one ulp past it
    # (clears), entering again in between (a second hit only after the clear).
    middle = np.array([0.0, 0.02, 0.0, 0.0, 0.0])
    edges = []
    for enter, leave in ((lower + tol, lower + 2 * tol), (upper - tol, upper - 2 * tol)):
        toward = np.where(leave > enter, np.inf, -np.inf)
        ok = np.isfinite(enter)
        for v in (enter, np.nextafter(leave, -toward), enter, leave, enter):
            edges.append(np.where(ok, v, middle))
        edges += [np.where(ok, np.nextafter(leave, toward), middle), np.where(ok, enter, middle)]
        edges.append(middle)
    total = 0
    for trial in range(20):
        start = np.clip(rng.uniform(-3.5, 3.5, len(limits)), lower - 0.01, upper + 0.01)
        qs = start + np.cumsum(rng.normal(0.0, 0.004, (600, len(limits))), axis=0)
        qs[rng.random(qs.shape) < 0.01] = np.nan
        if trial == 0:
            qs = np.vstack([np.array(edges), qs])
        events = Events()

        def at(k: int, qs: np.ndarray = qs) -> Observation:
            return replace(obs(k * 0.01), q=qs[k], qd=np.zeros(len(limits)))

        monitor = TrialMonitor(
            spec=spec, scene=SCENE, task=TASK, period=0.01, events=events, first=at(0)
        )
        cmd = Command.direct(np.zeros(len(limits)))
        for k in range(len(qs)):
            o = at(k)
            monitor.update(
                StepRecord(k, o.t, o, OperatorInput.neutral(), cmd, np.zeros(len(limits)))
            )
        got = [
            (round(t / 0.01), int(d[1:]), v) for t, kind, d, v in events.rows if kind == "limit_hit"
        ]
        assert got == numpy_limit_hits(lower, upper, qs)
        assert monitor.limit_hits == len(got)
        total += len(got)
    assert total > 20
