"""Mode parameter declarations: validation messages name the parameter and the rule."""

import pytest

from atvs_study.modes import mode_spec
from atvs_study.modes.params import ModeSpec, ParamSpec

SPEC = ModeSpec(
    name="demo",
    summary="a mode for tests",
    params=(
        ParamSpec(name="gain", default=1.0, unit="1", minimum=0.0, maximum=5.0),
        ParamSpec(name="steps", default=3, minimum=1),
        ParamSpec(name="feedback", default=False),
        ParamSpec(name="control", default="joint", choices=("joint", "tip")),
    ),
)


def test_defaults_fill_missing_values_and_ints_become_floats_for_float_params():
    assert SPEC.resolve({"gain": 2}) == {
        "gain": 2.0,
        "steps": 3,
        "feedback": False,
        "control": "joint",
    }
    assert isinstance(SPEC.resolve({"gain": 2})["gain"], float)


@pytest.mark.parametrize(
    ("given", "match"),
    [
        ({"gain": 6.0}, "gain: must be <= 5.0"),
        ({"gain": -1}, "gain: must be >= 0.0"),
        ({"gain": "x"}, "gain: expected a number"),
        ({"gain": True}, "gain: expected a number"),
        ({"steps": 1.5}, "steps: expected a whole number"),
        ({"feedback": 1}, "feedback: expected true or false"),
        ({"control": "cartesian"}, "control: expected one of 'joint', 'tip'"),
    ],
)
def test_bad_values_are_refused_with_the_parameter_named(given, match):
    with pytest.raises(ValueError, match=match):
        SPEC.resolve(given)


def test_unknown_parameter_is_refused():
    with pytest.raises(KeyError, match="gian"):
        SPEC.resolve({"gian": 1.0})


def test_recorded_defaults_are_what_trials_from_before_a_parameter_ran_with():
    """`cycle_version` came after trials were recorded (issue 24): a recording without
    it is re-simulated as version 1, a new trial gets the newest, 11."""
    spec = mode_spec("autonomous")
    assert spec.resolve({})["cycle_version"] == 11
    assert spec.recorded_defaults() == {"cycle_version": 1}
    assert mode_spec("manual").recorded_defaults() == {}
    # issue 15: a replanning trial recorded before replan_version re-plans between stakes
    assert mode_spec("replanning").resolve({})["replan_version"] == 2
    assert mode_spec("replanning").recorded_defaults() == {"cycle_version": 1, "replan_version": 1}
    # issue 15: a blending trial recorded before blend_version kept its corner's cut
    assert mode_spec("blending").resolve({})["blend_version"] == 3
    assert mode_spec("blending").recorded_defaults() == {"cycle_version": 1, "blend_version": 1}
    # issue 15: a guidance trial recorded before guide_version pushed the loader's hoist
    # up at the pick point
    assert mode_spec("guidance").resolve({})["guide_version"] == 2
    assert mode_spec("guidance").recorded_defaults()["guide_version"] == 1
