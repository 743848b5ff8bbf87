"""`guidance` (§6.3): the stick force points to the next way point, grows with distance up
to a cap, and cues push away from joint limits and obstacles."""

import dataclasses

import numpy as np
import pytest

from atvs_study.modes.guidance import attraction
from atvs_study.operators.base import OperatorInput
from tests.atvs_study.modes_support import SYSTEMS, arbiter_for, buttons, make_system


def test_attraction_law():
    assert attraction(0.5, 0.5, 0.6) == pytest.approx(0.25)
    assert attraction(1.0, 0.5, 0.6) == pytest.approx(0.5)
    assert attraction(3.0, 0.5, 0.6) == 0.6


def world_direction(g: np.ndarray) -> np.ndarray:
    """Boom-tip layout: right stick (x, y) = world (x, z), left stick y = world y."""
    return np.array([g[1, 0], g[0, 1], g[1, 1]])


@pytest.mark.parametrize("name", SYSTEMS)
def test_force_points_to_the_next_way_point_and_grows_with_distance(name):
    system = make_system(name)
    arb = arbiter_for(
        system, "guidance", control="tip", force_gain=0.5, force_max=0.6, obstacle_margin=0.0,
        limit_margin=0.0, planner="lift",  # the force law, on a path whose first way
        # point is farther than `reach` (the smooth path's lift-off is 0.5 m)
    )  # fmt: skip
    obs = system.read()
    cmd = arb.command(OperatorInput.neutral(), obs, 0.0)
    assert arb.task.running  # guidance starts the cycle by itself
    np.testing.assert_allclose(cmd.qd_ref, 0.0)  # the operator drives; no input, no motion
    w = arb.mode.waypoint
    d = w - obs.tip
    f = world_direction(cmd.guidance)
    np.testing.assert_allclose(f / np.linalg.norm(f), d / np.linalg.norm(d), atol=1e-6)
    assert np.max(np.linalg.norm(cmd.guidance, axis=1)) == pytest.approx(
        attraction(np.linalg.norm(d), 0.5, 0.6)
    )
    assert cmd.authority == 1.0
    # the same way point seen from nearer and farther along the same line
    mags = []
    for frac in (0.4, 0.6, 0.9):  # farther than `reach` (0.25 m) from the way point
        view = dataclasses.replace(obs, tip=w - frac * d)
        g = arb.mode.arbitrate(
            arb.layout.refs(OperatorInput.neutral(), view), view, _auto(arb, view)
        )
        mags.append(np.max(np.linalg.norm(g.guidance, axis=1)))
    dist = np.linalg.norm(d) * np.array([0.4, 0.6, 0.9])
    np.testing.assert_allclose(mags, np.minimum(0.6, 0.5 * dist), atol=1e-9)
    assert mags[0] < mags[1] <= mags[2]


def _auto(arb, view):
    from atvs_study.modes.base import Automation

    return Automation(
        task=arb.task, running=True, leg=arb.task.leg, extra=np.zeros(arb.machine.n), t=0.0,
        dt=0.01,
    )  # fmt: skip


def test_joint_limit_and_obstacle_cues_push_away():
    system = make_system("loader2d-v1")
    arb = arbiter_for(system, "guidance", control="tip", limit_margin=0.1, obstacle_margin=0.6)
    obs = system.read()
    arb.command(OperatorInput.neutral(), obs, 0.0)  # guidance starts the cycle itself
    arb.task.stop(obs, 0.0)  # interrupted: no way point, only the cues remain
    spec = system.spec
    trolley = spec.joints[0]
    near_upper = obs.q.copy()
    near_upper[0] = trolley.upper - 0.02 * (trolley.upper - trolley.lower)
    view = dataclasses.replace(obs, q=near_upper, tip=np.array([near_upper[0], 0, obs.tip[2]]))
    cmd = arb.command(OperatorInput(np.zeros(6), buttons()), view, 0.01)
    assert cmd.guidance[1, 0] < 0  # right stick pushed left, away from the trolley's end stop
    # just above a pole top: pushed up
    pole = next(b for b in system.scene().obstacles if b.name == "pole_b_left")
    top = np.array([pole.center[0], 0.0, pole.center[2] + pole.half_size[2] + 0.2])
    q = obs.q.copy()
    q[0], q[1] = top[0], top[2] + 0.44
    view = dataclasses.replace(obs, q=q, tip=top + np.array([0.0, 0.0, 0.44]), grapple_pos=top)
    cmd = arb.command(OperatorInput(np.zeros(6), buttons()), view, 0.02)
    assert cmd.guidance[1, 1] > 0 and abs(cmd.guidance[1, 0]) < 1e-9


def test_forwarder_pilot_guidance_does_not_push_away_from_the_bunk():
    # A dry run found it: with the default limit cue (8 % of the ±190° slew range) the
    # sticks were pushed off the bunk (slew 180°) while the log was placed, and a third
    # of the simulated operators settled beside the spot and timed out.
    from pathlib import Path

    from atvs_study.protocol import load_protocol

    root = Path(__file__).resolve().parents[3]
    protocol = load_protocol(root / "protocols" / "pilot-forwarder.toml")
    (condition,) = [c for c in protocol.conditions if c.mode == "guidance"]
    system = make_system("forwarder830-v1")
    obs = system.read()
    slew = system.spec.joint_names.index("slew")
    q = obs.q.copy()
    q[slew] = np.pi  # over the bunk's long axis, behind the cab
    view = dataclasses.replace(obs, q=q)
    pilot = arbiter_for(system, "guidance", **condition.param_dict())
    np.testing.assert_array_equal(pilot.mode._limits(view), 0.0)
    default = arbiter_for(system, "guidance", control="tip")
    assert np.abs(default.mode._limits(view)).max() > 0.1  # what the pilot avoids


def test_guidance_plans_the_held_log_without_a_yaw_nobody_turns_it_to():
    # Guidance's operator works the rotator, so its way points may not assume the log
    # turned along the leg (`Entry.turns_load`): a demo trial whose route ran low between
    # the stakes for a log at its planned yaw took 132.7 s instead of 28.6 s.
    system = make_system("forwarder830-v1")
    view = dataclasses.replace(system.read(), held=(0,))
    for mode, turned in (("guidance", False), ("trajectory", True)):
        leg = arbiter_for(system, mode).task._make_leg("to_place", view)
        assert leg is not None
        assert (leg.plan.yaw is not None) is turned, mode


def _at_tip(obs, tip: np.ndarray):
    """The loader's view with its hook at ``tip`` (its tip joints are the tip's x, z)."""
    q = obs.q.copy()
    q[0], q[1] = tip[0], tip[2]
    return dataclasses.replace(obs, q=q, tip=tip.copy(), grapple_pos=tip - [0.0, 0.0, 0.44])


@pytest.mark.parametrize("version", [1, 2])
def test_the_loader_hoist_is_not_pushed_up_at_the_pick_point_it_guides_to(version):
    # The loader's logs lie low in the store: the hook at the pick point stands inside
    # the hoist's lower limit band (8 % of its 4.8 m range). Version 1's cue pushed the
    # hoist stick up there, against its own way point, at every grab (issue 15: the
    # demo's missed grabs). The reference is the task's own plan (its leg's end) and the
    # spec's stop: no cue at the planned point, the full cue still at the stop.
    from pathlib import Path

    from atvs_study.protocol import check_against_system, load_protocol

    root = Path(__file__).resolve().parents[3]
    protocol = load_protocol(root / "protocols" / "pilot-loader.toml")
    (condition,) = [c for c in protocol.conditions if c.mode == "guidance"]
    system = make_system("loader2d-v1")
    system.reset(scenario=check_against_system(protocol, system)["one-log"], seed=0)
    arb = arbiter_for(system, "guidance", **{**condition.param_dict(), "guide_version": version})
    obs = system.read()
    arb.command(OperatorInput.neutral(), obs, 0.0)  # starts the cycle: down to the log
    leg = arb.task.leg
    assert leg is not None
    pick = np.asarray(leg.path[-1], dtype=float)
    hoist = system.spec.joints[1]
    band = 0.08 * (hoist.upper - hoist.lower)
    assert hoist.lower < pick[2] < hoist.lower + band  # the case: the point is in the band
    at_pick = arb.mode._limits(_at_tip(obs, pick))
    at_stop = arb.mode._limits(_at_tip(obs, np.array([pick[0], 0.0, hoist.lower])))
    halfway = arb.mode._limits(
        _at_tip(obs, np.array([pick[0], 0.0, 0.5 * (pick[2] + hoist.lower)]))
    )
    full = arb.mode.repulsion * hoist.speed_limit
    np.testing.assert_allclose(at_stop, arb.mode._sticks(obs, qd=np.array([0.0, full, 0, 0])))
    assert 0 < halfway[1, 1] < at_stop[1, 1]  # still a cue between the point and the stop
    if version == 1:
        assert at_pick[1, 1] > 0.1  # the old cue: pushed up at the pick point
    else:
        np.testing.assert_allclose(at_pick, 0.0, atol=1e-9)
        # and so while the task waits at the point for the claws (no leg runs)
        from atvs_study.modes.base import Automation

        wait = Automation(
            task=arb.task, running=True, leg=None, extra=np.zeros(arb.machine.n), t=0.1,
            dt=0.01,
        )  # fmt: skip
        view = _at_tip(obs, pick + np.array([0.0, 0.0, 0.05]))
        blend = arb.mode.arbitrate(arb.layout.refs(OperatorInput.neutral(), view), view, wait)
        np.testing.assert_allclose(blend.guidance, 0.0, atol=1e-9)
