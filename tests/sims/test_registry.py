"""Every system sims ships describes itself completely, and the study side can build
everything it needs from that description alone (no system is asked which one it is).

Over `sims.SHIPPED`, not `sims.names()`: the tests register numpy stand-ins of their
own (`tests/atvs_study/runner_fakes.py`) whose descriptions are placeholders."""

from __future__ import annotations

import pytest

import sims
from atvs_study.control.tip import make_kinematics
from atvs_study.modes import brief_for, mode_names
from atvs_study.operators.base import AXES
from atvs_study.operators.sticks import TipStickLayout
from sims.base import JointRole
from tests.sims.checker import check_description


@pytest.fixture(scope="module", params=sims.SHIPPED)
def system(request):
    return sims.make(request.param)


def test_every_registered_system_has_a_complete_description(system):
    check_description(system)
    sticks = system.spec.joint_sticks
    assert set(sticks.tip) | {sticks.rotator} <= set(AXES), "stick axes are operator axes"


def test_the_study_side_builds_its_objects_from_the_description(system):
    kin = make_kinematics(system)
    assert list(kin.joints) == list(system.spec.indices(JointRole.TIP))
    for mode in mode_names():
        brief = brief_for(system, mode)
        assert brief.sticks.spec is system.spec
        layout = TipStickLayout.for_system(system, brief.sticks)
        assert layout.rotator_axis == system.spec.grapple.rotator_axis
