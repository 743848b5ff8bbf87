"""Force rendering behind `ForceFeedback`: the SDL constant-force effect (through a fake SDL
library — there are no haptic devices here), rumble scaling, the recording fake."""

import ctypes

import pytest

from atvs_study.operators.haptics import (
    SDL_HAPTIC_CARTESIAN,
    SDL_HAPTIC_CONSTANT,
    SDL_HAPTIC_INFINITY,
    FakeForceFeedback,
    HapticEffect,
    RumbleFeedback,
    SDLConstantForce,
    clip_unit,
)


class FakeSDL:
    """Stands in for SDL's haptic calls; keeps a copy of every effect it is given."""

    def __init__(self, *, haptic: bool = True, constant: bool = True) -> None:
        self.calls: list[str] = []
        self.effects: list[HapticEffect] = []
        self.haptic, self.constant = haptic, constant

    def _copy(self, ref: object) -> None:
        e = HapticEffect()
        ctypes.memmove(ctypes.byref(e), ref, ctypes.sizeof(HapticEffect))
        self.effects.append(e)

    def SDL_WasInit(self, flags: int) -> int:
        return flags

    def SDL_JoystickFromInstanceID(self, iid: int) -> int:
        return 1000 + iid

    def SDL_JoystickIsHaptic(self, joy: int) -> int:
        return int(self.haptic)

    def SDL_HapticOpenFromJoystick(self, joy: int) -> int:
        self.calls.append("open")
        return 77

    def SDL_HapticQuery(self, h: int) -> int:
        return SDL_HAPTIC_CONSTANT if self.constant else 0

    def SDL_HapticNumAxes(self, h: int) -> int:
        return 2

    def SDL_HapticNewEffect(self, h: int, ref: object) -> int:
        self.calls.append("new")
        self._copy(ref)
        return 3

    def SDL_HapticRunEffect(self, h: int, eid: int, it: int) -> int:
        self.calls.append(f"run {eid} {it}")
        return 0

    def SDL_HapticUpdateEffect(self, h: int, eid: int, ref: object) -> int:
        self.calls.append(f"update {eid}")
        self._copy(ref)
        return 0

    def SDL_HapticStopEffect(self, h: int, eid: int) -> int:
        self.calls.append(f"stop {eid}")
        return 0

    def SDL_HapticDestroyEffect(self, h: int, eid: int) -> None:
        self.calls.append(f"destroy {eid}")

    def SDL_HapticClose(self, h: int) -> None:
        self.calls.append("close")


def test_constant_force_effect_carries_level_and_direction() -> None:
    lib = FakeSDL()
    ff = SDLConstantForce.open(5, lib=lib)
    assert ff is not None and ff.kind == "constant-force"
    ff.set_force(0.3, 0.4)  # magnitude 0.5, pushing right and forward
    ff.set_force(0.3, 0.4)  # unchanged: not sent again
    ff.set_force(2.0, 0.0)  # clipped to the unit disc
    assert lib.calls == ["open", "new", "run 3 1", "update 3"]
    first, second = (e.constant for e in lib.effects)
    assert first.type == SDL_HAPTIC_CONSTANT
    assert first.direction.type == SDL_HAPTIC_CARTESIAN
    assert first.length == SDL_HAPTIC_INFINITY
    assert first.level == round(0.5 * 32767)
    # SDL's direction is where the force comes from (north = −y): (−x, +y).
    assert list(first.direction.dir) == [-3000, 4000, 0]
    assert second.level == 32767 and list(second.direction.dir) == [-10000, 0, 0]
    ff.stop()
    assert lib.calls[-3:] == ["stop 3", "destroy 3", "close"]


@pytest.mark.parametrize("haptic, constant", [(False, True), (True, False)])
def test_constant_force_not_offered_without_support(haptic: bool, constant: bool) -> None:
    lib = FakeSDL(haptic=haptic, constant=constant)
    assert SDLConstantForce.open(0, lib=lib) is None
    assert "new" not in lib.calls


class FakePad:
    def __init__(self) -> None:
        self.rumbles: list[tuple[float, float, int]] = []

    def rumble(self, low: float, high: float, ms: int) -> bool:
        self.rumbles.append((low, high, ms))
        return True

    def stop_rumble(self) -> None:
        self.rumbles.append((0.0, 0.0, 0))


def test_rumble_strength_is_force_magnitude() -> None:
    pad = FakePad()
    fb = RumbleFeedback(pad, hold_ms=200)
    fb.set_force(0.6, 0.8)
    fb.set_force(0.0, -0.25)
    fb.set_force(3.0, 4.0)
    fb.stop()
    assert pad.rumbles == [(1.0, 1.0, 200), (0.25, 0.25, 200), (1.0, 1.0, 200), (0.0, 0.0, 0)]


def test_fake_records_every_call_and_clip() -> None:
    fake = FakeForceFeedback()
    with fake:
        for k in range(5):
            fake.set_force(0.1 * k, float("nan"))
    assert fake.forces == [(pytest.approx(0.1 * k), 0.0) for k in range(5)]
    assert fake.stopped
    assert clip_unit(3.0, -4.0) == (pytest.approx(0.6), pytest.approx(-0.8), 1.0)
