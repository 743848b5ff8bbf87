"""Raw pymunk cost of the loader scene against the closed loop's cost, side by side.

    .venv/bin/python benchmarks/loader_engine_vs_loop.py [--seconds 20] [--rate 1000]

*loop*: `atvs_study.loop.Loop` with the tuned velocity PIDs, the motor model on every
substep and the system's sensors, driven by a scripted arbiter that sweeps the trolley
and hoist and works the rotator and claws. *raw*: ``space.step`` alone, the same number
of substeps, replayed from the bodies' state at every control period of the loop run
(restored untimed) — the same motion and contacts without the loop's Python. Both are
reported per simulated second; their ratio is the loop's overhead factor. The
measurement is `atvs_study.bench.engine.engine_vs_loop`, which ``atvs bench`` runs per
mode.
"""

from __future__ import annotations

import argparse

import numpy as np

import sims
from atvs_study.bench.engine import TrialParts, engine_vs_loop
from atvs_study.command import Command
from atvs_study.loop import LoopConfig
from atvs_study.operators.base import NullOperator, OperatorInput
from sims.base import Observation, System


class Sweep:
    """Smooth joint-velocity references within the joints' speed limits."""

    def __init__(self, speed_limit: np.ndarray) -> None:
        self.v = 0.6 * speed_limit
        self.phase = np.array([0.0, 1.0, 2.0, 3.0])
        self.omega = np.array([0.4, 0.7, 0.9, 1.3])

    def command(self, inp: OperatorInput, obs: Observation, t: float) -> Command:
        return Command.direct(self.v * np.sin(self.omega * t + self.phase))


def sweep_trial(system: System, rep: int) -> TrialParts:
    speed = np.array([j.speed_limit for j in system.spec.joints])
    return TrialParts(operator=NullOperator(), arbiter=Sweep(speed))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds")
    parser.add_argument("--rate", type=float, default=None, help="physics rate (Hz)")
    parser.add_argument("--repeat", type=int, default=3, help="best of N runs")
    args = parser.parse_args()

    system = sims.make("loader2d-v1")
    rate = args.rate or system.spec.physics_rate
    config = LoopConfig(control_rate=system.spec.control_rate, physics_rate=rate)
    r = engine_vs_loop(system, sweep_trial, seconds=args.seconds, repeat=args.repeat, config=config)
    print(
        f"loader2d-v1, physics {rate:g} Hz, control {config.control_rate:g} Hz, "
        f"{r.seconds:g} simulated s, best of {r.repeat}"
    )
    print(r.summary("raw pymunk"))


if __name__ == "__main__":
    main()
