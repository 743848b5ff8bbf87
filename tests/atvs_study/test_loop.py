"""The fixed-step loop on a tiny 1-DOF system that implements `sims.base.System`."""

import numpy as np
import pytest

from atvs_study.command import Command
from atvs_study.loop import PHASES, Loop, LoopConfig, StepRecord
from atvs_study.operators.base import NullOperator, OperatorInput
from sims.base import (
    Box,
    Gantry,
    GrappleAxes,
    JointKind,
    JointRole,
    JointSpec,
    JointSticks,
    Observation,
    PidGains,
    Scene,
    System,
    SystemSpec,
)
from sims.motors import LinearMotorParams, MotorDrive

MOTOR = LinearMotorParams(f_max=200.0, u_lin=1.0)


class Slider:
    """A mass on a frictionless rail driven by the linear motor, integrated per substep."""

    def __init__(self, mass: float = 10.0) -> None:
        self.mass = mass
        self.spec = SystemSpec(
            name="slider-test",
            # a rail along world x; its tests script the automation, so no tip kinematics
            # are ever built from this description
            structure=Gantry(),
            joint_sticks=JointSticks(tip=("right_x",), rotator="left_x"),
            grapple=GrappleAxes(rotator_axis=(0.0, 0.0, 1.0), grip_axis=(1.0, 0.0, 0.0)),
            joints=(
                JointSpec(
                    name="x",
                    kind=JointKind.PRISMATIC,
                    role=JointRole.TIP,
                    lower=-100.0,
                    upper=100.0,
                    speed_limit=1.0,
                    u_limit=5.0,
                    motor=MOTOR,
                    gains=PidGains(kp=2.0, ki=20.0),
                ),
            ),
        )
        self.drive = MotorDrive([MOTOR], dt=1e-3)
        self.substep_log: list[tuple[float, float, float]] = []  # (t, u, speed)
        self.reset()

    @property
    def time(self) -> float:
        return self.t

    def reset(self, scenario=None, seed: int = 0) -> Observation:
        self.t, self.x, self.v = 0.0, 0.0, 0.0
        self.u = np.zeros(1)
        return self.read()

    def read(self) -> Observation:
        z = np.zeros(3)
        return Observation(
            t=self.t,
            q=np.array([self.x]),
            qd=np.array([self.v]),
            tip=np.array([self.x, 0.0, 0.0]),
            grapple_pos=z,
            grapple_quat=np.array([1.0, 0, 0, 0]),
            claw_opening=0.0,
            log_pos=np.zeros((0, 3)),
            log_quat=np.zeros((0, 4)),
        )

    def actuate(self, u: np.ndarray) -> None:
        self.u = np.array(u, dtype=float)

    def step(self, period: float, substeps: int) -> None:
        h = period / substeps
        for _ in range(substeps):
            f = float(self.drive.effort(self.u, np.array([self.v]))[0])
            self.substep_log.append((self.t, float(self.u[0]), self.v))
            self.v += f / self.mass * h
            self.x += self.v * h
            self.t += h

    def scene(self) -> Scene:
        box = Box(name="all", center=(0, 0, 0), half_size=(100, 1, 1))
        return Scene(regions=(box,), obstacles=(), workspace=box)

    @property
    def scenario(self) -> None:
        return None

    def base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(3), np.eye(3)

    def engine(self) -> None:
        return None


class ConstantSpeed:
    def __init__(self, speed: float) -> None:
        self.speed = speed
        self.seen: list[float] = []

    def command(self, inp: OperatorInput, obs: Observation, t: float) -> Command:
        self.seen.append(t)
        return Command.direct(np.array([self.speed]))


class ListRecorder:
    def __init__(self) -> None:
        self.steps: list[StepRecord] = []

    def record(self, step: StepRecord) -> None:
        self.steps.append(step)


def test_tiny_system_satisfies_the_protocol():
    assert isinstance(Slider(), System)


def test_loop_tracks_a_velocity_reference_and_records_every_step():
    system, rec = Slider(), ListRecorder()
    loop = Loop(system, NullOperator(), ConstantSpeed(0.5), config=LoopConfig(), recorder=rec)
    loop.run(3.0)
    assert len(rec.steps) == 300
    assert [s.index for s in rec.steps] == list(range(300))
    np.testing.assert_allclose([s.t for s in rec.steps], np.arange(300) * 0.01, atol=1e-9)
    assert system.time == pytest.approx(3.0, abs=1e-9)
    assert rec.steps[-1].obs.qd[0] == pytest.approx(0.5, abs=5e-3)


def test_control_signal_is_held_and_motor_sees_every_substep():
    system = Slider()
    loop = Loop(system, NullOperator(), ConstantSpeed(0.5), config=LoopConfig())
    loop.run(0.5)
    log = np.array(system.substep_log)
    assert len(log) == 50 * 10  # 100 Hz control, 1 kHz physics
    u = log[:, 1].reshape(50, 10)
    np.testing.assert_array_equal(u, u[:, :1].repeat(10, axis=1))  # held over the period
    speeds = log[:, 2].reshape(50, 10)
    assert np.all(np.diff(speeds[5]) != 0)  # the motor saw the speed change inside a period


def test_sensor_read_precedes_the_command_each_period():
    system, arb = Slider(), ConstantSpeed(0.2)
    loop = Loop(system, NullOperator(), arb, config=LoopConfig(control_rate=50, physics_rate=500))
    loop.run(0.2)
    np.testing.assert_allclose(arb.seen, np.arange(10) * 0.02, atol=1e-9)


def test_phases_are_timed():
    loop = Loop(Slider(), NullOperator(), ConstantSpeed(0.1), config=LoopConfig())
    loop.run(0.2)
    seconds = loop.phase_seconds()
    assert tuple(seconds) == PHASES
    assert all(v > 0 for k, v in seconds.items() if k != "record")


def test_same_inputs_give_the_same_trajectory():
    runs = []
    for _ in range(2):
        rec = ListRecorder()
        Loop(Slider(), NullOperator(), ConstantSpeed(0.3), recorder=rec).run(1.0)
        runs.append(np.array([s.obs.q[0] for s in rec.steps]))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_config_rejects_physics_rate_that_is_not_a_multiple():
    with pytest.raises(ValueError, match="whole multiple"):
        LoopConfig(control_rate=100, physics_rate=250)
