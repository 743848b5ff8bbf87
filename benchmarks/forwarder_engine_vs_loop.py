"""Raw MuJoCo cost of the forwarder scene against the closed loop's cost, side by side.

    .venv/bin/python benchmarks/forwarder_engine_vs_loop.py [--seconds 20] [--repeat 3]
        [--hydraulic] [--lean]

*loop*: `atvs_study.loop.Loop` on ``forwarder830-v1`` with the tuned velocity PIDs, the
motor model on every substep, the system's sensors (tip, grapple, logs, held logs,
contact events), boom-tip IK every control period (the tip circles at 0.5 m/s while the
rotator and claws work) and a recorder hook that keeps every step's tip.
*raw*: ``mj_step(m, d, nstep=substeps)`` on the same model, timed per control period
from the very state the loop was in at that period (restored with ``mj_setState``,
untimed) with the efforts the loop applied — the same motion, contacts and solver load,
without any Python per substep. Both are reported per simulated second; their ratio is
the loop's overhead factor. ``--lean`` runs both on forwarder830-v2, the cheaper contact
model (sphere treads, sleeping logs; the sleep state is restored with the rest of the state).
The measurement is `atvs_study.bench.engine.engine_vs_loop`, which ``atvs bench`` runs per mode.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import sims
from atvs_study.bench.engine import TrialParts, engine_vs_loop
from atvs_study.command import Command
from atvs_study.control.tip import make_kinematics
from atvs_study.loop import StepRecord
from atvs_study.operators.base import NullOperator, OperatorInput
from sims.base import JointRole, Observation, System


class TipCircle:
    """Boom tip on a horizontal circle at 0.5 m/s; rotator and claws sweep."""

    def __init__(self, system: System) -> None:
        self.kin = make_kinematics(system)
        self.n = len(system.spec.joints)
        self.rot = system.spec.indices(JointRole.ROTATOR)
        self.claw = system.spec.indices(JointRole.CLAW)

    def command(self, inp: OperatorInput, obs: Observation, t: float) -> Command:
        qd = np.zeros(self.n)
        w = 0.5 / 1.5  # 0.5 m/s on a 1.5 m radius
        v = 0.5 * np.array([-math.sin(w * t), math.cos(w * t), 0.0])
        qd[self.kin.joints] = self.kin.joint_velocities(obs.q[self.kin.joints], v)
        qd[self.rot] = 1.0 * math.sin(0.8 * t)
        qd[self.claw] = 0.5 * math.sin(0.5 * t)
        return Command.direct(qd)


class TipRecorder:
    """The recorder hook: keeps what a recorder would need to touch each step."""

    def __init__(self) -> None:
        self.rows: list[np.ndarray] = []

    def record(self, step: StepRecord) -> None:
        self.rows.append(np.concatenate([step.obs.q, step.obs.tip, step.u]))


def circle_trial(system: System, rep: int) -> TrialParts:
    return TrialParts(operator=NullOperator(), arbiter=TipCircle(system), recorder=TipRecorder())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds")
    parser.add_argument("--repeat", type=int, default=3, help="best of N runs")
    parser.add_argument("--hydraulic", action="store_true", help="the valve/flow drive")
    parser.add_argument(
        "--lean", action="store_true", help="the cheaper contact model, forwarder830-v2"
    )
    args = parser.parse_args()

    system = sims.make(
        "forwarder830-v2" if args.lean else "forwarder830-v1",
        actuators="hydraulic" if args.hydraulic else "direct",
    )
    m = system.model  # type: ignore[attr-defined]
    r = engine_vs_loop(system, circle_trial, seconds=args.seconds, repeat=args.repeat)
    spec = system.spec
    print(
        f"{spec.name}{' (hydraulic)' if args.hydraulic else ''}"
        f"{' (lean contacts)' if args.lean else ''}: nbody {m.nbody}, "
        f"nv {m.nv}, physics {spec.physics_rate:g} Hz, control {spec.control_rate:g} Hz, "
        f"{r.seconds:g} simulated s, best of {r.repeat}, MuJoCo warnings {r.warnings}"
    )
    print(r.summary("raw mj_step"))


if __name__ == "__main__":
    main()
