"""`replanning` (§6.2.3): a new path through the predicted point; along-path input sets
the progress speed, backward input backs the automation up."""

import numpy as np
import pytest

from atvs_study.control.trajectory import tangent_at
from atvs_study.operators.base import OperatorInput
from sims.base import Gantry
from tests.atvs_study.modes_support import (
    SYSTEMS,
    Scripted,
    arbiter_for,
    buttons,
    grip_script,
    make_system,
    run,
)


@pytest.mark.parametrize("name", SYSTEMS)
@pytest.mark.parametrize("variant", ["extended", "thesis"])
def test_across_input_replans_through_the_predicted_point(name, variant):
    system = make_system(name)
    arb = arbiter_for(
        system,
        "replanning",
        control="tip",
        tip_speed=0.5,
        horizon=1.0,
        deadband=0.0,
        variant=variant,
        replan_version=2,  # the default: a push in the open still re-plans
    )
    run(system, arb, Scripted(), 0.3)
    obs = system.read()
    assert not arb.task.walled_in(obs.tip)  # in the open, not between poles or stakes
    leg = arb.task.leg
    t_hat = tangent_at(leg.path, leg.s)
    # a push of 0.3 m/s square to the path, in the plane the tip moves in (a gantry's is
    # x–z; the slewing crane's first path starts mostly level, so a level push)
    planar = isinstance(system.spec.structure, Gantry)
    side = np.cross(t_hat, [0.0, 1.0, 0.0] if planar else [0.0, 0.0, 1.0])
    v = 0.3 * side / np.linalg.norm(side)
    cmd = arb.command(OperatorInput(arb.layout.axes_for(obs, v_tip=v), buttons()), obs, obs.t)
    predicted = obs.tip + v * 1.0  # beside the tip: the across-path input × horizon
    np.testing.assert_allclose(arb.mode.last_via, predicted, atol=1e-9)
    assert arb.task.leg.version > leg.version
    np.testing.assert_allclose(cmd.path[0], obs.tip)
    assert min(np.linalg.norm(cmd.path - predicted, axis=1)) < 1e-9  # passes through it
    np.testing.assert_allclose(cmd.path[-1], leg.path[-1])  # same goal


@pytest.mark.parametrize("name", SYSTEMS)
def test_along_path_input_changes_progress_speed_and_backs_up(name):
    system = make_system(name)
    # the first leg's vertical lift-off (cycle_version 1): a straight stretch to push along.
    # Without it the forwarder's first leg starts on its slew curve, and backing up over
    # one of its way points the push (aimed along the tangent the operator saw a period
    # before) is 0.08 m/s across the tangent there: a re-plan, which this test is not about
    arb = arbiter_for(
        system, "replanning", control="tip", tip_speed=0.5, deadband=0.0, cycle_version=1
    )
    run(system, arb, Scripted(), 1.5)
    version = arb.task.leg.version

    def along(value: float):
        """An operator pushing along the path (or against it), wherever the path goes."""

        def script(view, t, op):
            leg = arb.task.leg
            v = tangent_at(leg.path, leg.s) * value * 0.5  # tip_speed 0.5 m/s
            return OperatorInput(arb.layout.axes_for(view, v_tip=v), buttons())

        return script

    def progress(value: float, seconds: float) -> tuple[float, float]:
        s0 = arb.task.leg.s
        run(system, arb, Scripted(along(value), press_start=False), seconds)
        return arb.task.leg.s - s0, arb.mode.direction

    ds_none, d_none = progress(0.0, 0.5)
    ds_fwd, d_fwd = progress(0.5, 0.5)
    ds_back, d_back = progress(-1.0, 1.5)
    assert d_none == 1.0
    assert d_fwd == pytest.approx(1.5)
    assert d_back == pytest.approx(-1.0)
    assert ds_none > 0.05 and ds_fwd > ds_none  # hurried along the path
    assert ds_back < -0.05  # backed up along the path, toward where the tip came from
    assert arb.task.leg.version == version  # along-path input does not re-plan


@pytest.mark.xfail(
    strict=True,
    reason="issue 24: a path re-planned every period starts with a kink beside the tip that "
    "the timing slows for each period; a way point leading the tip removes it but sent "
    "co-driving operators' forwarder tips away from the log (every replanning trial timed "
    "out in a dry run)",
)
def test_replanning_every_period_keeps_the_cruise_speed():
    # A dry run found it: a supervising operator holding a small sideways push re-planned
    # the leg every period, each new path restarted the speed ramp at 15 % of cruise, and
    # the load crawled across the machine for two minutes. (The forwarder's first leg is
    # long enough to cruise on; the loader's is over in 3 s.)
    system = make_system("forwarder830-v1")
    arb = arbiter_for(
        system, "replanning", control="tip", tip_speed=0.5, deadband=0.0, speed=0.5, accel=0.4
    )
    run(system, arb, Scripted(), 3.0)  # under way at cruise on the first path

    def sideways(view, t, op):
        leg = arb.task.leg
        t_hat = tangent_at(leg.path, leg.s)
        across = np.cross(t_hat, [0.0, 1.0, 0.0] if abs(t_hat[1]) < 0.9 else [1.0, 0.0, 0.0])
        v = 0.15 * across / np.linalg.norm(across)  # 0.15 m/s > replan_threshold
        return OperatorInput(arb.layout.axes_for(view, v_tip=v), buttons())

    version = arb.task.leg.version
    recs = run(system, arb, Scripted(sideways, press_start=False), 1.0)
    assert arb.task.leg.version >= version + 90  # a new path nearly every period
    tips = np.array([r.obs.tip for r in recs])
    speed = np.linalg.norm(np.diff(tips[-31:], axis=0), axis=1).mean() / 0.01  # last 0.3 s
    assert speed > 0.6 * 0.5, speed


def _pushed_replanning(system, replan_version: int):
    """Replanning in tip control, every push read (no deadband), at 0.5 m/s."""
    return arbiter_for(
        system,
        "replanning",
        control="tip",
        tip_speed=0.5,
        deadband=0.0,
        replan_version=replan_version,
    )


@pytest.mark.parametrize("replan_version", [1, 2])
def test_a_push_aside_between_the_stakes_does_not_send_the_tip_back_up(replan_version):
    # A dry run found it (issue 15): a co-driver's small sideways push while the load went
    # down between the bunk's stakes re-planned the leg, and the planner leaves a point
    # within the obstacles' margins only straight up, so the new path climbed out over
    # the stakes and came back down; the co-driver's push down, toward the end, read as
    # braking along that climb and the tip rose for 12 s. Between the stakes the tip can
    # only go down the column or back up it: a push across it must not re-plan.
    system = make_system("forwarder830-v1")
    arb = _pushed_replanning(system, replan_version)

    def in_the_column(rec) -> bool:
        """On the way down into the bunk: the load between the stakes, the tip over the
        leg's end and more than 0.8 m above it."""
        leg = arb.task.leg
        if arb.task.phase != "to_place" or leg is None:
            return False
        end = leg.path[-1]
        tip = rec.obs.tip
        return bool(
            arb.task.walled_in(tip)
            and np.hypot(*(tip[:2] - end[:2])) < 0.05
            and tip[2] - end[2] > 0.8
        )

    recs = run(system, arb, Scripted(grip_script(arb)), 40.0, until=in_the_column)
    assert in_the_column(recs[-1])  # got there under the automation
    z0, version = recs[-1].obs.tip[2], arb.task.leg.version

    def aside(view, t, op):  # 0.15 m/s square to the vertical column (> replan_threshold)
        return OperatorInput(arb.layout.axes_for(view, v_tip=np.array([0.0, 0.15, 0.0])), buttons())

    recs = run(system, arb, Scripted(aside, press_start=False), 1.5)
    z = np.array([r.obs.tip[2] for r in recs])
    if replan_version == 1:  # as recorded before: re-planned up and out over the stakes
        assert arb.task.leg.version > version
        assert z[-1] > z0 + 0.3, z[-1] - z0  # the tip climbed back up its own descent
    else:
        assert arb.task.leg.version == version  # the leg kept its path down the column
        assert np.all(np.diff(z) < 0.0)  # the tip kept descending, every period
        assert z[-1] < z0 - 0.5, z[-1] - z0


@pytest.mark.parametrize("replan_version", [1, 2])
def test_a_push_toward_a_pole_does_not_fold_the_path_over_it(replan_version):
    # A dry run found it (issue 15): a loader co-driver, lowering into store b, pushed
    # toward a pole; the way point, within the pole's margins, was taken at the top of
    # its portal (the planner reaches it only from above), so the new path climbed over
    # the travel height to it and folded back down, and the tracker hovered on the fold
    # until the trial timed out. Here the same at store a: the tip just lifted the log,
    # clear of the margins, and a way point 0.15 m toward the pole within them.
    system = make_system("loader2d-v1")
    arb = _pushed_replanning(system, replan_version)
    toward = np.array([0.15, 0.0, 0.0])  # m/s along the trolley, > replan_threshold

    def at_the_edge(rec) -> bool:
        task = arb.task
        tip = rec.obs.tip
        return (
            task.phase == "to_place"
            and not task.walled_in(tip)
            and task.walled_in(tip + toward * 1.0)  # horizon 1 s
        )

    recs = run(system, arb, Scripted(grip_script(arb)), 20.0, until=at_the_edge)
    view = recs[-1].obs
    assert at_the_edge(recs[-1])
    leg = arb.task.leg
    version, before = leg.version, leg.path.copy()
    arb.command(OperatorInput(arb.layout.axes_for(view, v_tip=toward), buttons()), view, view.t)
    after = arb.task.leg.path
    if replan_version == 1:  # as recorded before: over the travel height and back down
        assert arb.task.leg.version > version
        top = int(np.argmax(after[:, 2]))
        assert after[top, 2] > before[:, 2].max() + 0.3
        assert after[top + 1, 2] < after[top, 2] - 0.3  # folded straight back down
    else:
        assert arb.task.leg.version == version
        np.testing.assert_array_equal(after, before)  # the leg kept its path
