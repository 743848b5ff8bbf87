"""The `System` interface: what every simulated machine offers the study runner.

A system is the thesis's atvsVE side: bodies, joints, sensors (§5.2.4) and actuators
(§5.2.5). It knows nothing of studies, operators or modes. The runner talks to it
through this module only:

    spec                  joints, limits, motors and tuned velocity-PID gains (data)
    reset(scenario, seed) places the machine and the logs; returns the first Observation
    read()                sensor values now (joint angles/extensions and speeds, poses)
    actuate(u)            control signals, held until the next call
    step(period, substeps) physics for one control period in ``substeps`` equal substeps;
                          the motor model is evaluated on every substep from the current
                          joint speed, with the control signal held
    scene()               static layout a task or planner needs (stores, bunk, obstacles)

World frame everywhere: metres, radians, right-handed, z up. The 2D loader lives in the
x–z plane (y = 0) so tasks and metrics read both systems the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol, runtime_checkable

import numpy as np

from sims.motors import HydraulicParams, MotorParams


class JointKind(StrEnum):
    HINGE = "hinge"
    PRISMATIC = "prismatic"


class JointRole(StrEnum):
    """What a joint is for, so modes can treat groups of joints without knowing names."""

    TIP = "tip"  # positions the boom tip / grapple hanging point (IK acts on these)
    ROTATOR = "rotator"  # turns the grapple about its vertical axis
    CLAW = "claw"  # opens (+) and closes (−) the grapple
    STEER = "steer"  # machine articulation
    WHEEL = "wheel"  # machine drive


@dataclass(frozen=True, kw_only=True)
class PidGains:
    """Tuned gains of one joint's velocity loop (thesis §5.2.1 form, see atvs_study.control)."""

    kp: float
    ki: float
    kd: float = 0.0
    n_filter: float = 10.0


@dataclass(frozen=True, kw_only=True)
class JointSpec:
    """One actuated joint: its sensor, its motor, and the tuned velocity controller.

    ``lower``/``upper`` are position limits (rad or m; ±inf for none), ``speed_limit``
    the nominal top speed an operator's full deflection asks for, ``u_limit`` the
    symmetric control-signal range ±u_limit the PID output is clamped to.
    """

    name: str
    kind: JointKind
    role: JointRole
    lower: float
    upper: float
    speed_limit: float
    u_limit: float
    motor: MotorParams
    gains: PidGains
    hydraulic: HydraulicParams | None = None


@dataclass(frozen=True, kw_only=True)
class SystemSpec:
    """Everything static about a versioned system.

    ``kinematics`` names the kinematic structure of the TIP joints (``"gantry"`` for
    the loader, ``"forwarder-crane"`` for the forwarder); the control package maps that
    name to tip-position/Jacobian functions. ``control_rate`` and ``physics_rate`` are
    defaults a protocol may override.
    """

    name: str
    joints: tuple[JointSpec, ...]
    kinematics: str
    control_rate: float = 100.0
    physics_rate: float = 1000.0

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def indices(self, role: JointRole) -> np.ndarray:
        return np.array([i for i, j in enumerate(self.joints) if j.role is role], dtype=int)

    def index(self, name: str) -> int:
        return self.joint_names.index(name)


@dataclass(frozen=True, kw_only=True)
class Box:
    """An axis-aligned box in the world frame (a store, the bunk, a pole, the cab)."""

    name: str
    center: tuple[float, float, float]
    half_size: tuple[float, float, float]

    def contains(self, point: np.ndarray, margin: float = 0.0) -> bool:
        d = np.abs(np.asarray(point, dtype=float) - np.asarray(self.center))
        return bool(np.all(d <= np.asarray(self.half_size) + margin))


@dataclass(frozen=True, kw_only=True)
class SlewColumn:
    """A slewing crane's column, for planners: the tip swings around it, and the slew
    joint ``joint`` turns within ``lower``..``upper`` (rad) from ``heading``, the world
    angle of slew 0. ``radius`` is the smallest horizontal distance from the axis at
    which a move should pass (the folded crane cannot reach much nearer)."""

    center: tuple[float, float]
    radius: float
    joint: str
    lower: float
    upper: float
    heading: float = 0.0


@dataclass(frozen=True, kw_only=True)
class Scene:
    """Static layout for tasks, planners, metrics and drawing.

    ``regions``: named places logs are taken from or delivered to (``"store_a"``,
    ``"store_b"`` for the loader; ``"bunk"`` and ``"ground"`` for the forwarder).
    ``obstacles``: solids the load must keep clear of (poles, stakes, cab, frames).
    ``workspace``: the box the tip can reach (for planners and the HUD).
    ``slew``: the column a slewing crane's tip swings around (None for a gantry).
    """

    regions: tuple[Box, ...]
    obstacles: tuple[Box, ...]
    workspace: Box
    log_length: tuple[float, ...] = ()
    log_radius: tuple[float, ...] = ()
    slew: SlewColumn | None = None

    def region(self, name: str) -> Box:
        for r in self.regions:
            if r.name == name:
                return r
        raise KeyError(f"no region {name!r}; have {[r.name for r in self.regions]}")


@dataclass(frozen=True, kw_only=True)
class Contact:
    """A new contact between a load/grapple and something else, since the last read."""

    t: float
    a: str  # e.g. "log3", "grapple"
    b: str  # e.g. "pole_a_left", "ground", "stake_2"
    impulse: float  # N·s, magnitude


@dataclass(frozen=True, kw_only=True, slots=True)
class Observation:
    """Sensor values at one instant (thesis §3.3, §5.2.4) plus what tasks need to see.

    Arrays are copies owned by the observation: the system never mutates them later.
    Quaternions are (w, x, y, z).
    """

    t: float
    q: np.ndarray  # joint positions, spec order
    qd: np.ndarray  # joint speeds, spec order
    tip: np.ndarray  # (3,) boom tip / hoist hanging point
    grapple_pos: np.ndarray  # (3,) grapple centre
    grapple_quat: np.ndarray  # (4,)
    claw_opening: float  # 0 closed … 1 fully open
    log_pos: np.ndarray  # (n_logs, 3)
    log_quat: np.ndarray  # (n_logs, 4)
    held: tuple[int, ...] = ()  # indices of logs the grapple holds
    contacts: tuple[Contact, ...] = field(default_factory=tuple)


@runtime_checkable
class System(Protocol):
    """A simulated machine behind the one interface the study runner knows."""

    spec: SystemSpec

    @property
    def time(self) -> float: ...

    def reset(self, scenario: object | None = None, seed: int = 0) -> Observation: ...

    def read(self) -> Observation: ...

    def actuate(self, u: np.ndarray) -> None: ...

    def step(self, period: float, substeps: int) -> None: ...

    def scene(self) -> Scene: ...
