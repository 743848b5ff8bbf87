"""`manual`: the sticks go straight to the PIDs; zero input holds the pose, on both systems."""

import numpy as np
import pytest

from atvs_study.operators.base import OperatorInput
from sims.base import JointRole
from tests.atvs_study.modes_support import (
    SYSTEMS,
    Scripted,
    arbiter_for,
    axes,
    buttons,
    make_system,
    run,
)


@pytest.mark.parametrize("name", SYSTEMS)
def test_zero_input_holds_pose(name):
    system = make_system(name)
    arb = arbiter_for(system, "manual")
    q0 = system.read().q.copy()
    recs = run(system, arb, Scripted(press_start=False), 3.0)
    spec = system.spec
    crane = np.concatenate([spec.indices(JointRole.TIP), spec.indices(JointRole.ROTATOR)])
    for r in recs:
        assert np.all(r.cmd.qd_ref == 0.0)
        assert r.cmd.authority == 1.0
    drift = np.abs(recs[-1].obs.q[crane] - q0[crane])
    assert drift.max() < 0.01, f"pose drifted by {drift} in 3 s"
    assert arb.state == "manual:manual" and not arb.done


@pytest.mark.parametrize("name", SYSTEMS)
def test_full_deflection_asks_for_the_joint_speed_limit(name):
    system = make_system(name)
    arb = arbiter_for(system, "manual", deadband=0.0)
    obs = system.read()
    i = system.spec.indices(JointRole.TIP)[0]
    axis = arb.layout.axis_of[i]
    a = np.zeros(6)
    a[axis] = 1.0
    cmd = arb.command(OperatorInput(a, buttons()), obs, 0.0)
    expect = np.zeros(len(system.spec.joints))
    expect[i] = system.spec.joints[i].speed_limit
    np.testing.assert_allclose(cmd.qd_ref, expect)
    np.testing.assert_allclose(cmd.operator_ref, expect)
    np.testing.assert_allclose(cmd.automation_ref, 0.0)
    assert cmd.disagreement == pytest.approx(expect[i])


def test_start_button_does_nothing_in_manual():
    system = make_system("loader2d-v1")
    arb = arbiter_for(system, "manual")
    cmd = arb.command(OperatorInput(axes(), buttons("start")), system.read(), 0.0)
    assert cmd.events == () and cmd.path is None
