"""Watching a trial step by step: events for ``events.jsonl`` and the trial's outcome.

The monitor sees every `StepRecord` (the observation at the start of the step and the
command the mode gave) and turns changes into events:

    grasp / release   a log enters / leaves ``obs.held``
    delivered         a log rests inside the target region, released, for settle_time
                      (`atvs_study.delivery`: the one rule, and this the one writer)
    collision         a load or the grapple touching a scene obstacle (poles, stakes, cab,
                      frames): contacts of one pair closer than COLLISION_GAP apart are one
                      collision, written when it ends, at its first contact's time, with
                      the burst's peak impulse (``a|b``, N·s). Resting on the ground, a
                      store's skids or the bunk is not a collision.
    limit_hit         a joint reaches a position limit (edge-triggered, with hysteresis)
    path              the mode's planned path changed (JSON list of points)
    (mode events)     whatever the mode reports in ``Command.events`` (takeover, task_state…)

A trial succeeds when ``goal.logs`` logs are delivered; the runner adds the time-out.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from atvs_study.delivery import DeliveryWatch, TargetBox
from atvs_study.loop import StepRecord
from atvs_study.protocol import TaskSpec
from sims.base import Observation, Scene, SystemSpec

# Contacts of one pair this close in time are one collision: a log scraping along a pole
# makes and breaks contact every few substeps, and a study counts that as one event.
COLLISION_GAP = 0.25  # s


class EventSink(Protocol):
    def write(self, t: float, kind: str, detail: str = "", value: float | None = None) -> None: ...


@dataclass(frozen=True, kw_only=True)
class Counts:
    """What the monitor counted, for ``trial.json``'s metrics."""

    logs_delivered: int
    completion_time: float | None  # simulated s from trial start to success
    grasps: int
    releases: int
    collisions: int
    collision_impulse: float  # N·s, sum of each collision's peak
    limit_hits: int
    # s: the sum of the work cycle's ``lower_bound`` events, the time-optimal move of
    # each state it finished; None when it finished none (a manual trial)
    lower_bound: float | None = None


class TrialMonitor:
    def __init__(
        self,
        *,
        spec: SystemSpec,
        scene: Scene,
        task: TaskSpec,
        period: float,
        events: EventSink,
        first: Observation,
    ) -> None:
        self.task, self.period, self.events = task, period, events
        self.target = scene.region(task.goal.target)
        self._deliveries = DeliveryWatch(
            target=TargetBox.of(self.target),
            period=period,
            rest_speed=task.rest_speed,
            settle_time=task.settle_time,
            first_pos=first.log_pos,
        )
        self._held = frozenset(first.held)
        lower = np.array([j.lower for j in spec.joints])
        upper = np.array([j.upper for j in spec.joints])
        span = np.where(np.isfinite(upper - lower), upper - lower, 0.0)
        tol = np.maximum(1e-4, 0.002 * span)
        # Each joint's four thresholds as plain floats (`_limits` runs every period on a
        # few joints): enter at the limit, leave only 2 tolerances inside it.
        self._enter = list(zip((lower + tol).tolist(), (upper - tol).tolist(), strict=True))
        self._leave = list(zip((lower + 2 * tol).tolist(), (upper - 2 * tol).tolist(), strict=True))
        self._names = spec.joint_names
        # A joint resting at a limit when the trial starts has not "hit" it.
        self._at_limit = [
            q <= low or q >= high
            for q, (low, high) in zip(first.q.tolist(), self._enter, strict=True)
        ]
        self._path: np.ndarray | None = None
        self.t0 = first.t
        self.success_time: float | None = None
        self.grasps = self.releases = self.collisions = self.limit_hits = 0
        self.collision_impulse = 0.0
        self._bounds: list[float] = []
        self._obstacles = frozenset(o.name for o in scene.obstacles)
        self._bursts: dict[tuple[str, str], list[float]] = {}  # pair → [start, last, peak]

    @property
    def delivered(self) -> int:
        return self._deliveries.count

    @property
    def success(self) -> bool:
        return self.success_time is not None

    def update(self, rec: StepRecord) -> None:
        obs, cmd, t = rec.obs, rec.cmd, rec.t
        write = self.events.write
        for ev in cmd.events:
            write(ev.t, ev.kind, ev.detail, ev.value)
            if ev.kind == "lower_bound":
                self._bounds.append(float(ev.value))
        if cmd.path is not None and (
            self._path is None
            or (cmd.path is not self._path and not np.array_equal(cmd.path, self._path))
        ):
            points = np.round(np.asarray(cmd.path, dtype=float), 4).tolist()
            write(t, "path", json.dumps(points))
        self._path = cmd.path
        held = frozenset(obs.held)
        if held != self._held:
            for i in sorted(held - self._held):
                write(t, "grasp", f"log{i}")
                self.grasps += 1
                self._deliveries.picked_up(i)  # it must be delivered again
            for i in sorted(self._held - held):
                write(t, "release", f"log{i}")
                self.releases += 1
            self._held = held
        self._contacts(obs, t)
        self._limits(obs, t)
        if obs.log_pos.shape[0]:  # a scene without logs never succeeds
            for i in self._deliveries.update(obs.log_pos, held):
                write(t, "delivered", f"log{i}")
            if self.success_time is None and self.delivered >= self.task.goal.logs:
                self.success_time = round(t - self.t0, 9)

    def _contacts(self, obs: Observation, t: float) -> None:
        bursts = self._bursts
        for c in obs.contacts:
            if c.a not in self._obstacles and c.b not in self._obstacles:
                continue
            pair = (c.a, c.b)
            burst = bursts.get(pair)
            if burst is not None and c.t - burst[1] < COLLISION_GAP:
                burst[1] = c.t
                burst[2] = max(burst[2], float(c.impulse))
                continue
            if burst is not None:
                self._emit(pair, burst)
            bursts[pair] = [c.t, c.t, float(c.impulse)]
        for pair in [p for p, b in bursts.items() if t - b[1] >= COLLISION_GAP]:
            self._emit(pair, bursts.pop(pair))

    def _emit(self, pair: tuple[str, str], burst: list[float]) -> None:
        self.events.write(burst[0], "collision", f"{pair[0]}|{pair[1]}", burst[2])
        self.collisions += 1
        self.collision_impulse += burst[2]

    def finish(self) -> None:
        """Write the collisions still in progress; call before the trial's end event."""
        for pair, burst in sorted(self._bursts.items(), key=lambda item: item[1][0]):
            self._emit(pair, burst)
        self._bursts.clear()

    def _limits(self, obs: Observation, t: float) -> None:
        # Enter at the limit, leave only 2 tolerances inside it: no chatter at the stop.
        at_limit = self._at_limit
        for k, (q, (low, high), (clear_low, clear_high)) in enumerate(
            zip(obs.q.tolist(), self._enter, self._leave, strict=True)
        ):
            if q <= low or q >= high:
                if not at_limit[k]:
                    self.events.write(t, "limit_hit", self._names[k], q)
                    self.limit_hits += 1
                    at_limit[k] = True
            elif clear_low < q < clear_high:
                at_limit[k] = False

    def counts(self) -> Counts:
        return Counts(
            logs_delivered=self.delivered,
            completion_time=self.success_time,
            grasps=self.grasps,
            releases=self.releases,
            collisions=self.collisions,
            collision_impulse=self.collision_impulse,
            limit_hits=self.limit_hits,
            lower_bound=float(sum(self._bounds)) if self._bounds else None,
        )
