"""A tiny crane, a scripted automation and a scripted operator for the runner's tests.

``Shuttle`` (registered as ``shuttle-test-v1``): a grapple on a rail (joint ``x``) with a
claw (joint ``claw``), ideal velocity actuators, one or more logs on the rail. A log is
held while the claw is nearly closed around it and follows the grapple; released, it
stays. Regions: ``source`` around x = 0, ``target`` around x = 2; passing the pole at
x = 1 reports a contact. Deterministic for a seed (the seed jitters the log positions).

Run as ``python -m tests.atvs_study.runner_fakes [--speed S] [--progress FILE] run …`` it
is the ``atvs`` command with this system registered and `collaborators` in place of the
window and devices (scripted operator, scripted automation, no window, a real-time clock
``S`` times faster, progress lines appended to ``FILE``).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

import sims
from atvs_study.clock import AsFastClock, RealTimeClock
from atvs_study.command import Command, Event
from atvs_study.operators.base import N_AXES, N_BUTTONS, Operator, OperatorInput
from atvs_study.protocol import Protocol
from atvs_study.run_context import SessionCollaborators, TrialContext
from sims.base import (
    Box,
    Contact,
    Gantry,
    GrappleAxes,
    JointKind,
    JointRole,
    JointSpec,
    JointSticks,
    Observation,
    PidGains,
    Scene,
    SystemSpec,
)
from sims.motors import LinearMotorParams

NAME = "shuttle-test-v1"
TARGET_X = 2.0
POLE_X = 1.0
_MOTOR = LinearMotorParams(f_max=100.0, u_lin=1.0)


@dataclass(frozen=True, kw_only=True)
class ShuttleScenario:
    n_logs: int = 1
    start_x: float = 0.0

    def __post_init__(self) -> None:
        if not 0 <= self.n_logs <= 3:
            raise ValueError(f"ShuttleScenario.n_logs must be 0..3, got {self.n_logs}")


def _joint(name: str, role: JointRole, lower: float, upper: float) -> JointSpec:
    return JointSpec(
        name=name,
        kind=JointKind.PRISMATIC,
        role=role,
        lower=lower,
        upper=upper,
        speed_limit=1.0,
        u_limit=2.0,
        motor=_MOTOR,
        gains=PidGains(kp=0.5, ki=20.0),
    )


class Shuttle:
    def __init__(self) -> None:
        self.spec = SystemSpec(
            name=NAME,
            # a rail along world x; its tests script the automation, so no tip kinematics
            # are ever built from this description
            structure=Gantry(),
            joint_sticks=JointSticks(tip=("right_x",), rotator="left_x"),
            grapple=GrappleAxes(rotator_axis=(0.0, 0.0, 1.0), grip_axis=(1.0, 0.0, 0.0)),
            joints=(_joint("x", JointRole.TIP, -1.0, 4.0), _joint("claw", JointRole.CLAW, 0, 1)),
        )
        self._scenario = ShuttleScenario()
        self.reset()

    @property
    def scenario(self) -> ShuttleScenario:
        return self._scenario

    @property
    def time(self) -> float:
        return self.t

    def base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(3), np.eye(3)

    def engine(self) -> None:
        return None  # numpy only: no 3D view, nothing for the bench to step

    def reset(self, scenario: object | None = None, seed: int = 0) -> Observation:
        if scenario is not None:
            assert isinstance(scenario, ShuttleScenario)
            self._scenario = scenario
        rng = np.random.default_rng(seed)
        n = self._scenario.n_logs
        self.t = 0.0
        self.q = np.array([self._scenario.start_x, 1.0])
        self.qd = np.zeros(2)
        self.u = np.zeros(2)
        self.logs = rng.uniform(-0.2, 0.2, size=n)
        self.held: tuple[int, ...] = ()
        self._contacts: list[Contact] = []
        self._side = self.q[0] > POLE_X
        return self.read()

    def read(self) -> Observation:
        n = self.logs.size
        log_pos = np.zeros((n, 3))
        log_pos[:, 0] = self.logs
        log_quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        contacts, self._contacts = tuple(self._contacts), []
        x = float(self.q[0])
        return Observation(
            t=self.t,
            q=self.q.copy(),
            qd=self.qd.copy(),
            tip=np.array([x, 0.0, 1.0]),
            grapple_pos=np.array([x, 0.0, 0.0]),
            grapple_quat=np.array([1.0, 0, 0, 0]),
            claw_opening=float(self.q[1]),
            log_pos=log_pos,
            log_quat=log_quat,
            held=self.held,
            contacts=contacts,
        )

    def actuate(self, u: np.ndarray) -> None:
        self.u = np.clip(np.asarray(u, dtype=float), -2.0, 2.0)

    def step(self, period: float, substeps: int) -> None:
        h = period / substeps
        for _ in range(substeps):
            self.qd = self.u.copy()
            self.q = self.q + self.qd * h
            self.q[1] = min(1.0, max(0.0, self.q[1]))
            self.t += h
            near = np.abs(self.logs - self.q[0]) < 0.3
            if self.q[1] < 0.2:
                if not self.held and near.any():
                    self.held = (int(np.flatnonzero(near)[0]),)
            else:
                self.held = ()
            for i in self.held:
                self.logs[i] = self.q[0]
            side = self.q[0] > POLE_X
            if side != self._side:
                self._contacts.append(Contact(t=self.t, a="grapple", b="pole", impulse=1.5))
                self._side = side

    def scene(self) -> Scene:
        return Scene(
            regions=(
                Box(name="source", center=(0.0, 0.0, 0.0), half_size=(0.5, 1.0, 1.0)),
                Box(name="target", center=(TARGET_X, 0.0, 0.0), half_size=(0.5, 1.0, 1.0)),
            ),
            obstacles=(Box(name="pole", center=(POLE_X, 0, 1), half_size=(0.05, 1, 1)),),
            workspace=Box(name="rail", center=(1.5, 0, 0.5), half_size=(2.5, 1, 1)),
        )


def register() -> None:
    if NAME not in sims.names():
        sims.register(NAME, Shuttle)


class PickAndPlace:
    """Automation: open, go to the first log, close, carry it to the target, open."""

    def __init__(self, system: object, condition: object, goal: object, seed: int) -> None:
        self.phase = "approach"
        self.done = False
        self.state = self.phase
        self.gain = 2.0
        self.path: np.ndarray | None = None

    def command(self, inp: OperatorInput, obs: Observation, t: float) -> Command:
        x, claw = float(obs.q[0]), float(obs.q[1])
        events: tuple[Event, ...] = ()
        ref = np.zeros(2)
        phase = self.phase
        if obs.log_pos.shape[0] == 0:
            phase = "done"
        elif phase == "approach":
            goal = float(obs.log_pos[0, 0])
            ref[0] = np.clip(self.gain * (goal - x), -1, 1)
            ref[1] = 1.0 if claw < 0.95 else 0.0
            if abs(goal - x) < 0.02 and claw >= 0.95:
                phase = "close"
        elif phase == "close":
            ref[1] = -1.0
            if obs.held:
                phase = "carry"
                self.path = np.array([[x, 0.0, 0.0], [TARGET_X, 0.0, 0.0]])  # planned once
        elif phase == "carry":
            ref[0] = np.clip(self.gain * (TARGET_X - x), -1, 1)
            ref[1] = -0.2
            if abs(TARGET_X - x) < 0.02:
                phase = "release"
        elif phase == "release":
            ref[1] = 1.0
            if not obs.held and claw > 0.9:
                phase = "done"
        if phase != self.phase:
            events = (Event(t=t, kind="task_state", detail=phase),)
            self.phase = phase
        self.state = phase
        self.done = phase == "done"
        op = np.array([inp.axes[3], 0.0])
        path = self.path if phase == "carry" else None
        return Command(
            qd_ref=ref,
            operator_ref=op,
            automation_ref=ref,
            authority=0.25,
            guidance=np.array([[0.0, 0.1], [float(ref[0]), 0.0]]),
            state=phase,
            path=path,
            closest=np.array([x, 0.0, 0.0]) if path is not None else None,
            carrot=np.array([TARGET_X, 0.0, 0.0]) if path is not None else None,
            events=events,
        )


def arbiter_factory(system: object, condition: object, goal: object, seed: int) -> PickAndPlace:
    return PickAndPlace(system, condition, goal, seed)


class ScriptedOperator(Operator):
    """Deterministic stick motion; optionally appends ``"<tag> <t>"`` for each step to
    ``progress`` (so a kill test knows how far a trial got) and, from ``unplug_at``,
    reports ``connected`` False for ``unplug_polls`` polls."""

    label = "scripted"

    def __init__(
        self,
        *,
        progress: str | None = None,
        tag: str = "",
        unplug_at: float | None = None,
        unplug_polls: int = 0,
    ) -> None:
        self._fd = os.open(progress, os.O_WRONLY | os.O_CREAT | os.O_APPEND) if progress else None
        self.unplug_at, self.unplug_polls = unplug_at, unplug_polls
        self._t = 0.0
        self._tag = tag
        self.polls_unplugged = 0

    @property
    def connected(self) -> bool:
        if self.unplug_at is not None and self._t >= self.unplug_at and self.unplug_polls > 0:
            self.unplug_polls -= 1
            self.polls_unplugged += 1
            return False
        return True

    def act(self, view: Observation, guidance: np.ndarray, t: float) -> OperatorInput:
        self._t = t
        if self._fd is not None:
            # One write per line: a kill leaves whole lines (or a torn last one) behind.
            os.write(self._fd, f"{self._tag} {t:.4f}\n".encode())
        axes = 0.5 * np.sin(t + np.arange(N_AXES))
        buttons = np.zeros(N_BUTTONS, dtype=bool)
        buttons[int(t) % N_BUTTONS] = True
        return OperatorInput(axes, buttons)


class FixedTLX:
    def __init__(self) -> None:
        self.asked: list[tuple[int, str]] = []

    def ask(self, *, block: int, condition: str) -> dict[str, int]:
        self.asked.append((block, condition))
        return {
            "mental": 40,
            "physical": 10,
            "temporal": 30,
            "performance": 20,
            "effort": 50,
            "frustration": block * 5,
        }


def collaborators(
    *, speed: float = 0.0, progress: str | None = None
) -> Callable[[Protocol], SessionCollaborators]:
    """For ``atvs run`` (`atvs_study.cli.main`): scripted everything; a real-time clock
    ``speed`` times faster (0: as fast as possible), progress lines to ``progress``."""

    def operator_factory(ctx: TrialContext) -> ScriptedOperator:
        return ScriptedOperator(progress=progress, tag=f"{ctx.trial.index} {ctx.attempt}")

    def make(protocol: Protocol) -> SessionCollaborators:
        return SessionCollaborators(
            operator_factory=operator_factory,
            clock=RealTimeClock(speed=speed) if speed > 0 else AsFastClock(),
            arbiter_factory=arbiter_factory,
            questionnaire=FixedTLX(),
        )

    return make


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="runner_fakes")
    parser.add_argument("--speed", type=float, default=0.0)
    parser.add_argument("--progress")
    options, rest = parser.parse_known_args(argv)
    register()
    from atvs_study.cli import main as atvs_main

    return atvs_main(
        rest, run_collaborators=collaborators(speed=options.speed, progress=options.progress)
    )


register()

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
