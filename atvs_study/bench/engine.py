"""Raw engine stepping replayed from the closed loop's own states, against the loop itself
(`engine_vs_loop`); also used by ``benchmarks/*_engine_vs_loop.py``."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from atvs_study.bench.measure import positive
from atvs_study.loop import Arbiter, Loop, LoopConfig, Recorder
from atvs_study.operators.base import Operator
from sims.base import MujocoEngine, PymunkEngine, System


class _MujocoTap:
    """Wraps ``system.step`` to keep each period's start state and applied efforts."""

    def __init__(self, system: System) -> None:
        import mujoco

        self.mujoco = mujoco
        self.state_kind = mujoco.mjtState.mjSTATE_INTEGRATION
        engine = system.engine()
        assert isinstance(engine, MujocoEngine)
        self.m, self.d = engine.model, engine.data
        self.states: list[np.ndarray] = []
        self.ctrls: list[np.ndarray] = []
        self.asleep: list[np.ndarray | None] = []
        self._step = system.step
        self._size = mujoco.mj_stateSize(self.m, self.state_kind)
        self.substeps = 1

    def __call__(self, period: float, substeps: int) -> None:
        state = np.empty(self._size)
        self.mujoco.mj_getState(self.m, self.d, state, self.state_kind)
        asleep = getattr(self.d, "tree_asleep", None)  # not part of mjSTATE_INTEGRATION
        self.asleep.append(None if asleep is None else asleep.copy())
        self._step(period / substeps, 1)  # sets ctrl to this period's first efforts
        self.ctrls.append(self.d.ctrl.copy())
        if substeps > 1:
            self._step(period - period / substeps, substeps - 1)
        self.states.append(state)
        self.substeps = substeps

    def replay(self) -> float:
        """Wall seconds of ``mj_step(nstep=substeps)`` from every recorded state."""
        mj, m, d, kind = self.mujoco, self.m, self.d, self.state_kind
        clock, elapsed, n = time.perf_counter, 0.0, self.substeps
        for state, ctrl, asleep in zip(self.states, self.ctrls, self.asleep, strict=True):
            mj.mj_setState(m, d, state, kind)
            if asleep is not None:
                d.tree_asleep[:] = asleep
            d.ctrl[:] = ctrl
            t0 = clock()
            mj.mj_step(m, d, nstep=n)
            elapsed += clock() - t0
        return elapsed


class _PymunkTap:
    """Wraps ``system.step`` to keep the bodies' state at the start of each period."""

    def __init__(self, system: System) -> None:
        import pymunk

        engine = system.engine()
        assert isinstance(engine, PymunkEngine)
        self.space = engine.space
        self.bodies = [b for b in self.space.bodies if b.body_type != pymunk.Body.STATIC]
        self.states: list[list[tuple[Any, float, Any, float]]] = []
        self._step = system.step
        self.substeps, self.dt = 1, 0.0

    def __call__(self, period: float, substeps: int) -> None:
        self.states.append(
            [(b.position, b.angle, b.velocity, b.angular_velocity) for b in self.bodies]
        )
        self._step(period, substeps)
        self.substeps, self.dt = substeps, period / substeps

    def replay(self) -> float:
        """Wall seconds of ``space.step`` substeps from every recorded state (no forces)."""
        space, bodies, n, dt = self.space, self.bodies, self.substeps, self.dt
        step, clock, elapsed = space.step, time.perf_counter, 0.0
        for state in self.states:
            for b, (p, a, v, w) in zip(bodies, state, strict=True):
                b.position, b.angle, b.velocity, b.angular_velocity = p, a, v, w
            t0 = clock()
            for _ in range(n):
                step(dt)
            elapsed += clock() - t0
        return elapsed


def engine_tap(system: System) -> _MujocoTap | _PymunkTap:
    """The raw-engine recorder for a system, by the engine it declares (`System.engine`)."""
    engine = system.engine()
    if isinstance(engine, MujocoEngine):
        return _MujocoTap(system)
    if isinstance(engine, PymunkEngine):
        return _PymunkTap(system)
    raise TypeError(f"{system.spec.name}: neither a MuJoCo model nor a pymunk space to step")


@dataclass(frozen=True, kw_only=True)
class TrialParts:
    """What one closed-loop run needs, built fresh for each repetition."""

    operator: Operator
    arbiter: Arbiter
    recorder: Recorder | None = None
    close: Callable[[], object] | None = None  # e.g. Recorder.close, run after the timing


Build = Callable[[System, int], TrialParts]  # (system after reset, repetition) → parts


@dataclass(frozen=True, kw_only=True)
class EngineVsLoop:
    seconds: float  # simulated seconds per run
    repeat: int
    substeps: int  # physics steps per run
    raw_s: float  # best wall seconds of the raw engine
    loop_s: float  # best wall seconds of the closed loop
    phases_s: dict[str, float]  # loop phases of the best run
    warnings: int = 0  # MuJoCo warnings after the runs (0 for pymunk)

    @property
    def raw_ms_per_sim_s(self) -> float:
        return 1e3 * self.raw_s / self.seconds

    @property
    def loop_ms_per_sim_s(self) -> float:
        return 1e3 * self.loop_s / self.seconds

    @property
    def ratio(self) -> float:
        return self.loop_s / self.raw_s if self.raw_s > 0 else math.nan

    def summary(self, engine: str) -> str:
        """Four indented lines: raw ``engine`` vs closed loop, their ratio, the phases."""
        total = sum(self.phases_s.values())
        phases = ", ".join(f"{k} {v / total:.0%}" for k, v in self.phases_s.items() if v > 0)
        return "\n".join(
            (
                f"  {engine:<12} {self.substeps / self.raw_s:10.0f} steps/s     "
                f"{self.raw_ms_per_sim_s:7.2f} ms per sim s  "
                f"({self.seconds / self.raw_s:6.0f}x real time)",
                f"  closed loop  {self.substeps / self.loop_s:10.0f} substeps/s  "
                f"{self.loop_ms_per_sim_s:7.2f} ms per sim s  "
                f"({self.seconds / self.loop_s:6.0f}x real time)",
                f"  ratio loop / raw = {self.ratio:.2f}",
                f"  loop phases: {phases}",
            )
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "seconds": self.seconds,
            "repeat": self.repeat,
            "substeps": self.substeps,
            "raw_ms_per_sim_s": self.raw_ms_per_sim_s,
            "raw_realtime_factor": positive(self.seconds / self.raw_s),
            "loop_ms_per_sim_s": self.loop_ms_per_sim_s,
            "loop_realtime_factor": positive(self.seconds / self.loop_s),
            "loop_over_raw": self.ratio,
            "phases_ms_per_sim_s": {k: 1e3 * v / self.seconds for k, v in self.phases_s.items()},
            "mujoco_warnings": self.warnings,
        }


def engine_vs_loop(
    system: System,
    build: Build,
    *,
    seconds: float,
    repeat: int = 3,
    config: LoopConfig | None = None,
    scenario: object | None = None,
    seed: int = 0,
) -> EngineVsLoop:
    """Raw engine stepping and the closed loop on the same trial, best of ``repeat``.

    Seven parameters on purpose: the system and its parts' builder, then keyword-only
    what a benchmark script varies (duration, repetitions, rates, scenario, seed).

    One untimed run with the engine tapped records the state at every control period;
    the raw engine is then timed from those states, and the closed loop from a fresh
    reset with fresh parts from ``build`` each repetition (the runs are deterministic).
    """
    config = config or LoopConfig(
        control_rate=system.spec.control_rate, physics_rate=system.spec.physics_rate
    )
    system.reset(scenario=scenario, seed=seed)
    tap = engine_tap(system)
    parts = build(system, -1)
    system.step = tap  # type: ignore[method-assign]
    try:
        Loop(system, parts.operator, parts.arbiter, config=config, recorder=parts.recorder).run(
            seconds
        )
    finally:
        del system.step
    if parts.close is not None:
        parts.close()
    # All raw replays first: a reset may rebuild the world (pymunk), leaving the tap's
    # space behind.
    raw_best = min(tap.replay() for _ in range(repeat))
    loop_best = math.inf
    phases: dict[str, float] = {}
    for rep in range(repeat):
        system.reset(scenario=scenario, seed=seed)
        parts = build(system, rep)
        loop = Loop(system, parts.operator, parts.arbiter, config=config, recorder=parts.recorder)
        t0 = time.perf_counter()
        loop.run(seconds)
        elapsed = time.perf_counter() - t0
        if parts.close is not None:
            parts.close()
        if elapsed < loop_best:
            loop_best, phases = elapsed, loop.phase_seconds()
    engine = system.engine()
    warnings = (
        int(sum(w.number for w in engine.data.warning)) if isinstance(engine, MujocoEngine) else 0
    )
    n_periods = round(seconds * config.control_rate)
    return EngineVsLoop(
        seconds=n_periods * config.period,
        repeat=repeat,
        substeps=n_periods * config.substeps,
        raw_s=raw_best,
        loop_s=loop_best,
        phases_s=phases,
        warnings=warnings,
    )
