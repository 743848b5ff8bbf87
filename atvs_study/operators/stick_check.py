"""The stick check at the start of a session: do the participant's sticks rest in the
middle and reach their limits? (`check_calibration`, shown in the participant window.)

`CalibrationCheck` is the pure part (feed samples, ask for the result); the protocol's
``[input]`` mapping holds the tolerances (`atvs_study.operators.joystick.JoystickMapping`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from atvs_study.operators.base import AXES

if TYPE_CHECKING:
    from atvs_study.operators.joystick import JoystickOperator


@dataclass(frozen=True, kw_only=True)
class AxisCheck:
    """One axis's calibration: mean resting value and the extremes reached."""

    name: str
    centre: float
    low: float
    high: float
    centre_ok: bool
    range_ok: bool

    @property
    def ok(self) -> bool:
        return self.centre_ok and self.range_ok


@dataclass(frozen=True, kw_only=True)
class CalibrationResult:
    """What the calibration check found; ``lines()`` is what the runner shows."""

    ok: bool
    axes: tuple[AxisCheck, ...]
    centre_tolerance: float
    range_required: float

    def lines(self) -> list[str]:
        out = []
        for a in self.axes:
            problems = []
            if not a.centre_ok:
                problems.append(f"rests at {a.centre:+.2f} (allowed ±{self.centre_tolerance:.2f})")
            if not a.range_ok:
                problems.append(
                    f"reached {a.low:+.2f}..{a.high:+.2f} (needs ±{self.range_required:.2f})"
                )
            out.append(f"{a.name}: " + ("ok" if not problems else "; ".join(problems)))
        return out

    def summary(self) -> str:
        head = "Calibration ok." if self.ok else "Calibration FAILED — check the sticks."
        return "\n".join([head, *self.lines()])


class CalibrationCheck:
    """Pure accumulator for the calibration check: feed resting samples, then motion
    samples (mapped, inverted, no dead-zone), then ask for the result."""

    def __init__(self, names: Sequence[str], *, centre_tolerance: float, range_required: float):
        self.names = tuple(names)
        self.centre_tolerance = centre_tolerance
        self.range_required = range_required
        n = len(self.names)
        self._centre_sum = np.zeros(n)
        self._centre_n = 0
        self._low = np.zeros(n)
        self._high = np.zeros(n)

    def add_rest(self, raw: Sequence[float]) -> None:
        self._centre_sum += np.asarray(raw, dtype=float)
        self._centre_n += 1

    def add_motion(self, raw: Sequence[float]) -> None:
        r = np.asarray(raw, dtype=float)
        self._low = np.minimum(self._low, r)
        self._high = np.maximum(self._high, r)

    def range_reached(self) -> bool:
        need = self.range_required
        return bool(np.all(self._low <= -need) and np.all(self._high >= need))

    def result(self) -> CalibrationResult:
        centre = self._centre_sum / max(self._centre_n, 1)
        checks = tuple(
            AxisCheck(
                name=name,
                centre=float(c),
                low=float(lo),
                high=float(hi),
                centre_ok=self._centre_n > 0 and abs(c) <= self.centre_tolerance,
                range_ok=lo <= -self.range_required and hi >= self.range_required,
            )
            for name, c, lo, hi in zip(self.names, centre, self._low, self._high, strict=True)
        )
        return CalibrationResult(
            ok=all(a.ok for a in checks),
            axes=checks,
            centre_tolerance=self.centre_tolerance,
            range_required=self.range_required,
        )


def check_calibration(
    operator: JoystickOperator,
    display: Any,
    poll: Callable[[], list[str]] | None = None,
    *,
    rest_seconds: float = 1.0,
    move_seconds: float = 30.0,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
    period: float = 0.01,
) -> CalibrationResult:
    """The session-start calibration check, shown in ``display`` (a `Display`).

    (Eight parameters: the stick, the window, its events; keyword-only timings and seams.)

    1. "Let go of the sticks" — resting values are averaged for ``rest_seconds`` after
       the participant confirms; each must be within ``mapping.centre_tolerance``.
    2. "Move each stick to all its limits" — extremes are tracked until every mapped axis
       has reached ±``mapping.range_required``, ``move_seconds`` pass, or confirm.

    Returns the result; show ``result.summary()`` and repeat or stop if not ``ok``.
    ``poll`` defaults to the window's events plus the operator's menu events.
    """
    m = operator.mapping
    mapped = [k for k, b in enumerate(m.axis_bindings()) if b is not None]
    names = [AXES[k] for k in mapped]
    check = CalibrationCheck(
        names, centre_tolerance=m.centre_tolerance, range_required=m.range_required
    )

    def events() -> list[str]:
        return poll() if poll is not None else display.poll() + operator.menu_events()

    display.message(
        "Stick check",
        "Let go of both sticks so they rest in the middle,\n"
        "then press confirm (Enter or the confirm button).",
    )
    while "confirm" not in events():
        sleep(period)
    t0 = clock()
    while clock() - t0 < rest_seconds:
        operator.refresh()
        check.add_rest(operator.raw_axes()[mapped])
        sleep(period)
    display.message(
        "Stick check",
        "Now move each stick slowly to all its limits:\n"
        "left, right, forward, back (and twist, if it twists).",
    )
    t0 = clock()
    while clock() - t0 < move_seconds:
        if "confirm" in events() and check.range_reached():
            break
        operator.refresh()
        check.add_motion(operator.raw_axes()[mapped])
        if check.range_reached():
            break
        sleep(period)
    return check.result()
