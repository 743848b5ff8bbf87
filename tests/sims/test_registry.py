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


def test_current_options_are_the_factorys_and_a_record_without_them_gets_its_default():
    """The forwarder's held sensor, hydraulic PI tuning and right-claw damping: a protocol
    records today's "period", "simc" and "zeroed"; a record without them ran the
    constructor's defaults, the recorded "instant", "crossover" and "kept"."""
    from sims.actuation import OptionError
    from sims.forwarder import Forwarder830
    from sims.forwarder.system import HELD_SENSORS, RECORDED_HELD_SENSOR

    assert sims.current_options("forwarder830-v1") == {
        "held_sensor": "period",
        "hydraulic_tuning": "simc",
        "coupled_claw_damping": "zeroed",
    }
    # the loader's open claws let a log on their tips drop since "drop" (issue 15)
    from sims.loader2d import Loader2D
    from sims.loader2d.system import OPEN_CLAWS, RECORDED_OPEN_CLAWS

    assert sims.current_options("loader2d-v1") == {"open_claws": "drop"}
    today, accepted = sims._REGISTRY["loader2d-v1"].current["open_claws"]
    assert accepted == OPEN_CLAWS and today in accepted and today != RECORDED_OPEN_CLAWS
    assert Loader2D.__init__.__kwdefaults__["open_claws"] == RECORDED_OPEN_CLAWS
    today, accepted = sims._REGISTRY["forwarder830-v1"].current["held_sensor"]
    assert accepted == HELD_SENSORS and today in HELD_SENSORS
    assert today != RECORDED_HELD_SENSOR
    assert Forwarder830.__init__.__kwdefaults__["held_sensor"] == RECORDED_HELD_SENSOR
    from sims.forwarder.spec import RECORDED_TUNING, TUNINGS

    today, accepted = sims._REGISTRY["forwarder830-v1"].current["hydraulic_tuning"]
    assert accepted == TUNINGS and today in TUNINGS and today != RECORDED_TUNING
    assert Forwarder830.__init__.__kwdefaults__["hydraulic_tuning"] == RECORDED_TUNING
    from sims.forwarder.system import COUPLED_CLAW_DAMPINGS, RECORDED_COUPLED_CLAW_DAMPING

    today, accepted = sims._REGISTRY["forwarder830-v1"].current["coupled_claw_damping"]
    assert accepted == COUPLED_CLAW_DAMPINGS and today in accepted
    assert today != RECORDED_COUPLED_CLAW_DAMPING
    assert (
        Forwarder830.__init__.__kwdefaults__["coupled_claw_damping"]
        == RECORDED_COUPLED_CLAW_DAMPING
    )
    sims.check_options("forwarder830-v1", {"actuators": "direct", "held_sensor": "period"})
    with pytest.raises(OptionError, match="held_sensor"):
        sims.check_options("forwarder830-v1", {"held_sensor": "often"})


@pytest.mark.parametrize("name", sims.SHIPPED)
def test_every_system_records_the_name_it_is_made_by(name):
    """A trial records ``system.spec.name`` (`atvs_study.trial_runner`) and a
    re-simulation makes that name: each name builds the machine that says it, and the
    spec its options are checked on says it too."""
    assert sims.make(name).spec.name == name
    entry = sims._REGISTRY[name]
    if entry.spec is not None:
        assert sims._resolve(entry.spec)(hydraulic=False, **entry.fixed).name == name


@pytest.mark.parametrize(("name", "lean"), [("forwarder830-v1", False), ("forwarder830-v2", True)])
def test_a_forwarders_contact_model_is_its_version(name, lean):
    """v2 is the lean contact model and v1 is not, whatever a caller passes: another
    contact model is another system (issue 21), so v1's records re-simulate on v1."""
    system = sims.make(name, actuators="hydraulic", **sims.current_options(name))
    assert system.lean is lean and system.spec.name == name
    with pytest.raises(ValueError, match="another system"):
        sims.make(name, lean=not lean)
    assert sims.make(name, lean=lean).lean is lean  # its own value is no change
    # a protocol cannot ask for the other one either: lean is no option of either entry
    assert "lean" not in sims.option_names(name)
    assert sims.current_options(name) == sims.current_options("forwarder830-v1")
