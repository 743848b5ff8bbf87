"""When the participant window gets a frame during a trial, and how well real time held.

A frame is drawn only in the slack before a control step is due, and only when a typical
frame (the median of the last few) fits in it; a view starved for `FramePacing.STARVED_S`
gets a frame in any slack, but never while behind. When a frame overruns anyway (a slow
machine, other processes) the steps that follow run back to back without drawing until
the simulation is on time again; simulated control periods never change
(`WallClockStats` counts how far the wall clock fell behind, for ``trial.json``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from atvs_study.clock import Clock
from atvs_study.command import Command
from atvs_study.display import Display, Hud
from atvs_study.trial_record import TrialTiming
from sims.base import Observation


class FramePacing:
    """When a frame fits before the next control step."""

    STARVED_S = 0.25  # simulated seconds without a frame before one is drawn regardless
    KEEP = 5  # frame durations remembered

    def __init__(self, clock: Clock) -> None:
        self.clock = clock
        self.durations: list[float] = []
        self.last_t = -math.inf

    def fits(self, t: float) -> bool:
        """Step ``t`` is not due yet and the slack holds a typical frame (or the view has
        waited ``STARVED_S``)."""
        slack = -self.clock.lag(t)
        if slack < 0:
            return False
        need = sorted(self.durations)[len(self.durations) // 2] if self.durations else 0.0
        return slack >= need or t - self.last_t >= self.STARVED_S

    def draw(self, display: Display, t: float, obs: Observation, cmd: Command, hud: Hud) -> None:
        before = self.clock.lag(t)
        display.frame(obs, cmd, hud)
        self.durations = [*self.durations[1 - self.KEEP :], self.clock.lag(t) - before]
        self.last_t = t


class WallClockStats:
    """Wall-clock facts of one trial (how well real time was kept)."""

    def __init__(self) -> None:
        self.late_steps = 0
        self.max_lag = 0.0
        self.frames = 0
        self.skipped_frames = 0
        self.pauses = 0

    def step_lag(self, lag: float, period: float) -> None:
        """A control step started ``lag`` s after it was due."""
        if lag > period:
            self.late_steps += 1
            self.max_lag = max(self.max_lag, lag)

    def timing(self, phase_seconds: Mapping[str, float]) -> TrialTiming:
        return TrialTiming(
            late_steps=self.late_steps,
            max_lag=self.max_lag,
            frames=self.frames,
            skipped_frames=self.skipped_frames,
            pauses=self.pauses,
            phase_seconds=phase_seconds,
        )
