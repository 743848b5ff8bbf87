"""The joystick path end to end without hardware: SDL's virtual joystick in pygame's SDL
drives `JoystickOperator.act`; rumble reaches the device callback; unplug/replug; the
constant-force path through a fake behind the `ForceFeedback` interface; calibration;
the keyboard fallback and device choice."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from atvs_study.errors import UserError
from atvs_study.operators.base import AXES, BUTTONS
from atvs_study.operators.devices import open_operator
from atvs_study.operators.haptics import FakeForceFeedback
from atvs_study.operators.joystick import (
    AxisBinding,
    JoystickMapping,
    JoystickOperator,
    apply_deadzone,
)
from atvs_study.operators.keyboard import KeyboardOperator, KeyRamp
from atvs_study.operators.stick_check import CalibrationCheck, check_calibration
from tests.atvs_study.ui_fixtures import headless, loader_obs  # noqa: F401
from tests.atvs_study.virtual_joystick import VirtualJoystick

OBS = loader_obs()
ZERO = np.zeros((2, 2))


@pytest.fixture
def stick(headless: None) -> Iterator[VirtualJoystick]:  # noqa: F811
    v = VirtualJoystick(name="pad").attach()
    yield v
    v.detach()


def axis(inp, name: str) -> float:
    return inp.axis(name)


def test_mapping_is_plain_checked_data() -> None:
    assert JoystickMapping().n_devices == 1
    two = JoystickMapping.two_sticks()
    assert two.n_devices == 2 and two.stick_device("left") == 0 and two.stick_device("right") == 1
    assert JoystickMapping(left_twist=AxisBinding(device=2, axis=5)).n_devices == 3
    with pytest.raises(ValueError, match="deadzone"):
        JoystickMapping(deadzone=0.7)
    with pytest.raises(ValueError, match="device"):
        JoystickMapping(device="wheel")
    with pytest.raises(ValueError):
        AxisBinding(device=-1, axis=0)


def test_deadzone_rescales_outside_and_zeroes_inside() -> None:
    v = apply_deadzone(np.array([0.05, -0.1, 0.55, -1.0, 1.5]), 0.1)
    np.testing.assert_allclose(v, [0.0, 0.0, 0.5, -1.0, 1.0])


def test_virtual_stick_drives_act_mapped_and_deadzoned(stick: VirtualJoystick) -> None:
    stick.set_axis(0, 0.5)  # left x
    stick.set_axis(1, -1.0)  # left y: SDL forward is negative, the mapping inverts it
    stick.set_axis(3, 0.05)  # right x inside the dead-zone
    stick.set_axis(4, 0.25)  # right y: back
    stick.set_button(2, True)  # start
    with JoystickOperator(JoystickMapping(deadzone=0.1)) as op:
        assert op.connected
        inp = op.act(OBS, ZERO, 0.0)
    assert axis(inp, "left_x") == pytest.approx((0.5 - 0.1) / 0.9)
    assert axis(inp, "left_y") == pytest.approx(1.0, abs=1e-4)
    assert axis(inp, "right_x") == 0.0
    assert axis(inp, "right_y") == pytest.approx(-(0.25 - 0.1) / 0.9)
    assert axis(inp, "left_twist") == 0.0
    assert inp.button("start") and not inp.button("confirm")
    assert inp.buttons.sum() == 1


def test_rumble_from_guidance_reaches_the_device(stick: VirtualJoystick) -> None:
    with JoystickOperator() as op:  # default feedback: the best the device has
        assert op.feedback_kinds == ("rumble",)
        stick.rumbles.clear()
        # A gamepad carries both sticks: the stronger force (right, magnitude 1) rumbles.
        op.act(OBS, np.array([[0.1, 0.0], [0.6, 0.8]]), 0.0)
        op.act(OBS, np.array([[0.3, 0.0], [0.0, 0.0]]), 0.01)
        op.act(OBS, ZERO, 0.02)
    low = [lo for lo, _ in stick.rumbles]
    assert low[:3] == [65535, round(0.3 * 65535), 0]
    assert all(lo == hi for lo, hi in stick.rumbles)


def test_unplug_pauses_and_replug_resumes(stick: VirtualJoystick) -> None:
    stick.set_axis(0, 1.0)
    fakes: list[FakeForceFeedback] = []

    def make(js) -> FakeForceFeedback:
        fakes.append(FakeForceFeedback())
        return fakes[-1]

    with JoystickOperator(feedback=make) as op:
        assert op.act(OBS, ZERO, 0.0).axis("left_x") == pytest.approx(1.0, abs=1e-4)
        stick.detach()
        assert not op.connected
        inp = op.act(OBS, np.ones((2, 2)), 0.01)
        assert not inp.axes.any(), "no input while unplugged"
        assert fakes[0].stopped, "force released on unplug"
        stick.attach()
        assert op.connected
        assert op.act(OBS, ZERO, 0.02).axis("left_x") == pytest.approx(1.0, abs=1e-4)
        assert len(fakes) == 2, "force feedback reopened on the new device"


def test_constant_force_path_gets_a_force_at_every_call(headless: None) -> None:  # noqa: F811
    left, right = VirtualJoystick(name="left").attach(), VirtualJoystick(name="right").attach()
    try:
        fakes: dict[str, FakeForceFeedback] = {}

        def make(js) -> FakeForceFeedback:
            fakes[js.get_name()] = FakeForceFeedback()
            return fakes[js.get_name()]

        forces = [np.array([[0.08 * k, -0.04 * k], [0.0, 0.02 * k]]) for k in range(10)]
        with JoystickOperator(JoystickMapping.two_sticks(), feedback=make) as op:
            for k, g in enumerate(forces):
                op.act(OBS, g, 0.01 * k)
        assert set(fakes) == {"left", "right"}
        np.testing.assert_allclose(fakes["left"].forces, [g[0] for g in forces])
        np.testing.assert_allclose(fakes["right"].forces, [g[1] for g in forces])
    finally:
        right.detach()
        left.detach()


def test_menu_events_from_stick_edges(stick: VirtualJoystick) -> None:
    now = [0.0]
    with JoystickOperator(feedback=lambda js: FakeForceFeedback(), clock=lambda: now[0]) as op:
        stick.set_axis(3, 0.9)
        assert op.menu_events() == ["right"]
        now[0] = 0.1
        assert op.menu_events() == [], "held, not yet repeating"
        now[0] = 0.5
        assert op.menu_events() == ["right"], "auto-repeat while held"
        stick.set_axis(3, 0.0)
        stick.set_axis(1, 0.9)  # back on the left stick → down
        stick.set_button(0, True)
        assert sorted(op.menu_events()) == ["confirm", "down"]
        assert op.menu_events() == [], "a held button fires once"


class ScreenLog:
    def __init__(self) -> None:
        self.messages: list[str] = []

    def message(self, title: str, body: str) -> None:
        self.messages.append(title)

    def poll(self) -> list[str]:
        return ["confirm"]


def test_calibration_check_with_the_virtual_stick(stick: VirtualJoystick) -> None:
    t = [0.0]

    def tick(dt: float) -> None:
        t[0] += dt
        # The participant: rests for the first second, then sweeps every axis to its ends.
        if t[0] > 1.0:
            phase = (t[0] - 1.0) * 4
            for a in (0, 1, 3, 4):
                stick.set_axis(a, float(np.clip(np.sin(phase + a), -1, 1)) * 1.0)

    stick.set_axis(0, 0.05)  # a slightly off-centre rest, within tolerance
    with JoystickOperator(feedback=lambda js: FakeForceFeedback()) as op:
        res = check_calibration(
            op, ScreenLog(), lambda: ["confirm"], clock=lambda: t[0], sleep=tick, move_seconds=10.0
        )
    assert res.ok, res.summary()
    assert [a.name for a in res.axes] == ["left_x", "left_y", "right_x", "right_y"]
    assert res.axes[0].centre == pytest.approx(0.05, abs=1e-3)


def test_calibration_reports_offset_centre_and_short_range() -> None:
    check = CalibrationCheck(["left_x", "left_y"], centre_tolerance=0.1, range_required=0.9)
    for _ in range(10):
        check.add_rest([0.3, 0.0])
    for v in (-1.0, 1.0):
        check.add_motion([v, 0.5 * v])
    res = check.result()
    assert not res.ok
    lx, ly = res.axes
    assert not lx.centre_ok and lx.range_ok
    assert ly.centre_ok and not ly.range_ok
    text = res.summary()
    assert "FAILED" in text and "rests at +0.30" in text and "reached -0.50..+0.50" in text


def test_keyboard_ramps_like_a_stick() -> None:
    held: set[str] = set()
    op = KeyboardOperator(ramp=KeyRamp(rise=0.2, fall=0.1), pressed=lambda k: k in held)
    held |= {"right", "w", "space"}
    vals = [op.act(OBS, ZERO, 0.01 * k) for k in range(31)]
    assert vals[10].axis("right_x") == pytest.approx(0.5)  # halfway after 0.1 s of 0.2 s
    assert vals[20].axis("right_x") == pytest.approx(1.0, abs=1e-4)
    assert vals[30].axis("left_y") == pytest.approx(1.0, abs=1e-4)
    assert vals[30].button("start") and not vals[30].button("confirm")
    held.clear()
    after = [op.act(OBS, ZERO, 0.30 + 0.01 * k) for k in range(1, 11)]
    assert after[4].axis("right_x") == pytest.approx(0.5)
    assert after[9].axis("right_x") == pytest.approx(0.0)
    assert set(AXES) and len(after[0].buttons) == len(BUTTONS)


def test_device_choice(headless: None) -> None:  # noqa: F811
    with pytest.raises(UserError, match=r"\[input\]\.device") as err:
        open_operator(JoystickMapping(device="joystick"), where="protocols/p.toml")
    assert "protocols/p.toml" in str(err.value) and "plug" in str(err.value)
    kb = open_operator(JoystickMapping())
    assert isinstance(kb, KeyboardOperator) and "no joystick" in kb.note
    v = VirtualJoystick().attach()
    try:
        js = open_operator(
            JoystickMapping(device="joystick"), feedback=lambda j: FakeForceFeedback()
        )
        assert isinstance(js, JoystickOperator) and js.connected
        js.disconnect()
        assert isinstance(open_operator(JoystickMapping(device="keyboard")), KeyboardOperator)
    finally:
        v.detach()
