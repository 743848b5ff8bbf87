"""The automated-task interface (thesis §5.1.3): start, stop, state, done.

A task is what the automation is trying to do: where the tip should go next (a planned,
time-independent path), how the grapple should be turned, whether the claws should
close. It does not decide how the operator and the automation share the machine — that
is the shared-control mode's job, which reads the task's current `Leg`.

The runner's `SharedControl` calls, each control period and in this order:
``start``/``stop``/``resume`` on button edges, then ``update(obs, t)`` (state machine,
progress along the path; returns the events that happened), then the mode reads
``leg`` and ``automation_extra(obs)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from atvs_study.command import Event
from atvs_study.control.planner import Carried, Plan
from atvs_study.control.timing import PathTiming
from atvs_study.control.trajectory import Segments
from sims.base import Observation


@dataclass(kw_only=True)
class Leg:
    """One transport leg the automation is running: a planned path and its progress.

    Mutable on purpose: it is the task's state, replaced (``version`` + 1) whenever the
    path is re-planned so that trackers know to start over.
    """

    name: str  # "to_pick" or "to_place"
    target: np.ndarray  # (3,) where the tip should end
    plan: Plan
    body: Carried
    version: int = 0
    s: float = 0.0  # progress: arc length, following the point closest to the tip
    # continuously (`WorkCycle._progress`: toward it at most the tip's speed + a slack)
    # arc length covered on the leg's earlier paths: a re-plan continues the speed ramp
    # instead of starting again from rest (re-planned every period, it would crawl)
    travelled: float = 0.0
    phase: str = "up"  # "up", "move", "down" (thesis §7.1.1)
    stalled_for: float = 0.0
    history: list[np.ndarray] = field(default_factory=list)
    # the path timed to the machine's limits (`atvs_study.control.timing`); None for a
    # task built without the machine's kinematics (trackers then use the mode's profile)
    timing: PathTiming | None = None
    speed: float = 0.0  # the timing's tip speed for this control period (m/s)
    accel: float = 0.0  # … and its acceleration (m/s²), the generator's state
    # the tip speed to command this period: the generator's speed the actuators' lag
    # ahead (`PathTiming.step_lead`), ``speed`` itself where they answer at once
    command: float = 0.0

    @property
    def path(self) -> np.ndarray:
        return self.plan.points

    @property
    def cum(self) -> np.ndarray:
        """Arc length at each way point of ``path`` (kept with the plan)."""
        return self.plan.cum

    @property
    def segments(self) -> Segments:
        """``path``'s segment geometry for `closest_point` (kept with the plan)."""
        return self.plan.segments


class Task(Protocol):
    """An automated task with start/stop/state/done (thesis §5.1.3)."""

    @property
    def state(self) -> str: ...

    @property
    def done(self) -> bool: ...

    @property
    def running(self) -> bool:
        """A transport leg is active and not interrupted: the automation may drive."""
        ...

    @property
    def leg(self) -> Leg | None: ...

    def start(self, obs: Observation, t: float) -> tuple[Event, ...]: ...

    def stop(self, obs: Observation, t: float) -> tuple[Event, ...]: ...

    def update(self, obs: Observation, t: float) -> tuple[Event, ...]: ...

    def automation_extra(self, obs: Observation) -> np.ndarray:
        """Joint references for the non-TIP joints the automation drives now (rotator;
        claws when the task automates gripping), spec order, zeros elsewhere."""
        ...

    def tip_extra(self, obs: Observation) -> np.ndarray | None:
        """The tip velocity (m/s, (3,)) inside ``automation_extra`` (a swing damping),
        None when it adds none: a mode that drives the tip open loop counts it as its
        own motion (`atvs_study.modes.blending`)."""
        ...

    def replan(
        self, obs: Observation, t: float, *, via: np.ndarray | None = None
    ) -> tuple[Event, ...]: ...

    def walled_in(self, p: np.ndarray) -> bool:
        """Whether the running leg's load, with the tip at ``p``, lies within the
        obstacles' margins, where a path only leaves it vertically (replanning's way
        points, `atvs_study.modes.replanning`)."""
        ...
