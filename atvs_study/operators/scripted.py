"""A scripted operator: a fixed schedule of stick and button input, for tests and demos."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from atvs_study.operators.base import AXES, BUTTONS, N_AXES, N_BUTTONS, Operator, OperatorInput
from sims.base import Observation


@dataclass(frozen=True, kw_only=True)
class Segment:
    """Hold ``axes`` (name → −1..1) and ``buttons`` over ``start <= t < end`` (s)."""

    start: float
    end: float
    axes: Mapping[str, float] = field(default_factory=dict)
    buttons: frozenset[str] | tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not self.end > self.start:
            raise ValueError(f"Segment: end ({self.end}) must be after start ({self.start})")
        for name, value in self.axes.items():
            if name not in AXES:
                raise ValueError(f"Segment: unknown axis {name!r}; axes are {', '.join(AXES)}")
            if not -1.0 <= value <= 1.0:
                raise ValueError(f"Segment: axis {name} = {value} is outside −1..1")
        for name in self.buttons:
            if name not in BUTTONS:
                raise ValueError(f"Segment: unknown button {name!r}; buttons are {BUTTONS}")


class ScriptedOperator(Operator):
    """Plays ``segments`` by simulated time; overlapping segments add (axes clipped to ±1)
    and OR their buttons. Outside every segment the sticks are neutral.

    ``guidance_seen`` keeps the guidance force handed to each call, so a test can check
    what a mode asked the sticks to render.
    """

    def __init__(self, segments: Sequence[Segment]) -> None:
        self.segments = tuple(segments)
        self._axes = [np.array([s.axes.get(a, 0.0) for a in AXES]) for s in self.segments]
        self._buttons = [np.array([b in s.buttons for b in BUTTONS]) for s in self.segments]
        self.guidance_seen: list[np.ndarray] = []

    def act(self, view: Observation, guidance: np.ndarray, t: float) -> OperatorInput:
        self.guidance_seen.append(np.array(guidance, dtype=float))
        axes = np.zeros(N_AXES)
        buttons = np.zeros(N_BUTTONS, dtype=bool)
        for seg, a, b in zip(self.segments, self._axes, self._buttons, strict=True):
            if seg.start <= t < seg.end:
                axes += a
                buttons |= b
        return OperatorInput(np.clip(axes, -1.0, 1.0), buttons)
