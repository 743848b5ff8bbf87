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
    scenario              the scenario of the last reset (the system's default before one)
    base_pose()           world pose of the frame the TIP kinematics are written in
    engine()              the physics engine's own objects (3D view, bench), or None

What differs between machines is described once, as data in the `SystemSpec`: the
kinematic structure of the TIP joints (`Gantry`, `SlewingCrane`), which stick axis
drives which joint in joint control (`JointSticks`), and how the grapple turns and grips
(`GrappleAxes`). The study side turns that data into its own objects (tip kinematics,
stick layouts, grapple alignment); nothing there asks which machine it is. A new machine
is a new module here and one line in `sims._REGISTRY`.

World frame everywhere: metres, radians, right-handed, z up. The 2D loader lives in the
x–z plane (y = 0) so tasks and metrics read both systems the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, Protocol, runtime_checkable

import numpy as np

from sims.motors import HingeMotorParams, HydraulicParams, MotorParams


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

    @property
    def crane(self) -> bool:
        """A joint of the crane (TIP, ROTATOR, CLAW), not of the machine carrying it
        (STEER, WHEEL): the study works the crane while the machine stands, so the
        recorder keeps the machine's joints at a coarser resolution
        (`atvs_study.recording.sample_resolution`)."""
        return self in (JointRole.TIP, JointRole.ROTATOR, JointRole.CLAW)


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
    hydraulic: HydraulicParams | None = None  # set iff the joint is hydraulically actuated

    def limits(self) -> ActuationLimits:
        """What the actuator lets this joint do, for planners and trackers: under the
        direct motors the nominal speed, the peak effort and no lag; under the hydraulic
        drive the flow-limited speed, the relief effort, the dead time and the spool lag
        (a reference change shows in the joint speed only after about dead time + lag)."""
        h = self.hydraulic
        if h is None:
            m = self.motor
            effort = m.tau_max if isinstance(m, HingeMotorParams) else m.f_max
            return ActuationLimits(speed=self.speed_limit, effort=effort)
        return ActuationLimits(
            speed=min(self.speed_limit, h.speed_limit),
            effort=h.effort_max,
            dead_time=h.dead_time,
            valve_lag=h.valve_lag,
        )


@dataclass(frozen=True, kw_only=True)
class ActuationLimits:
    """One joint's actuation as the automation should respect it (`JointSpec.limits`):
    ``speed`` the largest speed to ask for (rad/s or m/s), ``effort`` the largest torque
    or force (N·m or N), ``dead_time`` and ``valve_lag`` (s) the delay and first-order
    lag between a control signal and the actuator's response (0 for the direct motors)."""

    speed: float
    effort: float
    dead_time: float = 0.0
    valve_lag: float = 0.0


@dataclass(frozen=True, kw_only=True)
class Gantry:
    """TIP joints (trolley, hoist) whose positions *are* the tip's world x and z:
    ``tip = (q[0], 0, q[1])``, in the world frame."""


@dataclass(frozen=True, kw_only=True)
class SlewingCrane:
    """TIP joints θ1 θ2 θ3 d (slew, boom, arm, telescope) of the crane of thesis fig. 4.4,
    in the frame of `System.base_pose` (z up the slewing axis, x along the boom at
    θ1 = 0). The link dimensions (m) are those of the figure; the machine's own geometry
    is their one source (the forwarder copies them from `ForwarderGeometry`)."""

    L1: float  # boom pivot above the foot of the slewing axis
    L2: float  # main boom, pivot to arm pivot
    L3: float  # outer boom, arm pivot to the telescope tip at d = 0
    D1: float  # arm pivot offset perpendicular to the main boom
    D2: float  # telescope axis offset perpendicular to the outer boom


TipStructure = Gantry | SlewingCrane


@dataclass(frozen=True, kw_only=True)
class JointSticks:
    """Which stick axis drives which crane joint in joint control, as the machine's own
    levers do: ``tip`` one axis per TIP joint in spec order, ``rotator`` the axis of the
    ROTATOR joint. Axis names are the logical stick axes ``left_x``, ``left_y``,
    ``left_twist``, ``right_x``, ``right_y``, ``right_twist`` (the checker holds every
    system to them); a study may still rebind single joints."""

    tip: tuple[str, ...]
    rotator: str


Vector3 = tuple[float, float, float]


@dataclass(frozen=True, kw_only=True)
class GrappleAxes:
    """How the grapple turns and what it holds, in the grapple's own frame.

    ``rotator_axis``: +q of the ROTATOR joint turns the grapple about this axis; it is
    also the world axis at rest (the grapple hangs with its frame aligned to the world's),
    which is how an operator thinks of it. ``grip_axis``: a gripped log lies along it.
    ``log_axis``: a log's long axis in the log's own frame. ``claw_sweep``: how far (m)
    below the grasp centre (the observed ``grapple_pos``) the claws reach while they
    close — hinged claws swing lower than they hang open, so a grab begins with the
    grasp centre at least this far above the log's support, or the claws dig in.
    ``hangs_free``: the grapple hangs from the tip free to swing, a pendulum of its hang
    (the forwarder's passive swing and sway hinges). False: a powered joint holds it in
    every plane the tip moves in (the loader's head, hinged on its rotator about the
    normal of the crane's plane): nothing swings, and a held log pitches only as far as
    the rotator lets it stray from the angle it turns it to.
    """

    rotator_axis: Vector3
    grip_axis: Vector3
    log_axis: Vector3 = (1.0, 0.0, 0.0)
    claw_sweep: float = 0.0
    hangs_free: bool = True


@dataclass(frozen=True, kw_only=True)
class SystemSpec:
    """Everything static about a versioned system: what this machine is.

    ``joints`` in the order of every joint vector; ``structure`` the kinematic structure
    of the TIP joints; ``joint_sticks`` the stick axes of joint control; ``grapple`` the
    grapple's axes. ``control_rate`` and ``physics_rate`` are defaults a protocol may
    override.
    """

    name: str
    joints: tuple[JointSpec, ...]
    structure: TipStructure
    joint_sticks: JointSticks
    grapple: GrappleAxes
    control_rate: float = 100.0
    physics_rate: float = 1000.0

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def actuators(self) -> str:
        """``"hydraulic"`` when the joints carry the valve drive, else ``"direct"``."""
        return "hydraulic" if any(j.hydraulic is not None for j in self.joints) else "direct"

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


@dataclass(frozen=True, kw_only=True)
class MujocoEngine:
    """A MuJoCo system's ``mujoco.MjModel`` and ``mujoco.MjData`` (typed loosely so that
    ``import sims`` does not import MuJoCo)."""

    model: Any
    data: Any


@dataclass(frozen=True, kw_only=True)
class PymunkEngine:
    """A pymunk system's ``pymunk.Space``."""

    space: Any


Engine = MujocoEngine | PymunkEngine


@runtime_checkable
class System(Protocol):
    """A simulated machine behind the one interface the study runner knows."""

    spec: SystemSpec

    @property
    def time(self) -> float: ...

    @property
    def scenario(self) -> object:
        """The scenario of the last reset (the system's default one before any)."""
        ...

    def base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and rotation matrix (3, 3), now, of the frame the TIP
        kinematics are written in (`SlewingCrane`: ``crane_base``; `Gantry`: the world)."""
        ...

    def engine(self) -> Engine | None:
        """The physics engine's own objects now (a reset may rebuild them), for the 3D view
        and the bench; None for a system without such an engine (a numpy stand-in)."""
        ...

    def reset(self, scenario: object | None = None, seed: int = 0) -> Observation: ...

    def read(self) -> Observation: ...

    def actuate(self, u: np.ndarray) -> None: ...

    def step(self, period: float, substeps: int) -> None: ...

    def scene(self) -> Scene: ...
