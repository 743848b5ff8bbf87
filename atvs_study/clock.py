"""Pacing a trial against the wall: real time for participants, as fast as possible otherwise.

The loop keeps simulated time; a `Clock` maps it to the wall. The runner asks
``wait_until(t)`` before each control step and ``lag(t)`` before drawing a frame:

    real time   control step k is due at anchor + k·period. If the machine is ahead the
                clock sleeps; if it is behind (a slow frame), steps run back to back and
                no frame is drawn until it has caught up, so a frame can delay a control
                step by at most its own duration and never changes the simulated period.
    as fast     never waits, never behind: dry runs and tests.

``rebase(t)`` re-anchors after a pause so paused wall time is not "caught up" later.
``idle(s)`` is the wait between polls on screens between trials.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol


class Clock(Protocol):
    # Whether wall time matters: a real-time trial runs with the garbage collector's old
    # objects frozen, so a full collection does not stall a control period.
    realtime: bool

    def start(self, sim_t: float) -> None: ...

    def wait_until(self, sim_t: float) -> None: ...

    def lag(self, sim_t: float) -> float:
        """Wall seconds by which simulated time ``sim_t`` is overdue (≤ 0: not yet due)."""
        ...

    def rebase(self, sim_t: float) -> None: ...

    def idle(self, seconds: float) -> None: ...


class RealTimeClock:
    """Simulated time runs at ``speed`` × wall time (1.0 for participants)."""

    realtime = True

    def __init__(
        self,
        *,
        speed: float = 1.0,
        now: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not speed > 0:
            raise ValueError(f"speed must be > 0, got {speed}")
        self.speed = speed
        self._now, self._sleep = now, sleep
        self._anchor = now()
        self._t0 = 0.0

    def start(self, sim_t: float) -> None:
        self._anchor, self._t0 = self._now(), sim_t

    rebase = start

    def due(self, sim_t: float) -> float:
        return self._anchor + (sim_t - self._t0) / self.speed

    def wait_until(self, sim_t: float) -> None:
        delay = self.due(sim_t) - self._now()
        if delay > 0:
            self._sleep(delay)

    def lag(self, sim_t: float) -> float:
        return self._now() - self.due(sim_t)

    def idle(self, seconds: float) -> None:
        self._sleep(seconds)


class AsFastClock:
    """No waiting at all; the simulation is never behind."""

    realtime = False

    def start(self, sim_t: float) -> None:
        pass

    def wait_until(self, sim_t: float) -> None:
        pass

    def lag(self, sim_t: float) -> float:
        return 0.0

    def rebase(self, sim_t: float) -> None:
        pass

    def idle(self, seconds: float) -> None:
        pass
