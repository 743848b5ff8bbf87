"""`loader2d-v1`: the 2D loading crane of thesis §7.1 (fig. 7.1) in pymunk.

A gantry moves logs from one log store to another. Seen from the side, in the world
x–z plane (pymunk's y is world z, world y = 0):

    rail (static) ══ trolley ═════════════════════════  z = RAIL_Z
                       ║ hoist mast (prismatic, vertical)
                       ● hook = tip, rotator hinge
                     ┌─┴─┐ grapple head, two claws on hinges, one claw cylinder
                    /     \\
     |  ▄▄▄▄▄▄▄▄  |           |              |
     |  ▀▀▀▀▀▀▀▀  |           |              |       poles bound each store,
     |_▄_______▄__|___________|______________|       logs lie on two skids
        store_a                    store_b

Joints (spec order), each with an extension/angle sensor and a speed sensor (§5.2.4):

* ``trolley`` prismatic, q = world x of the hook (tip), driven by a linear motor (eq. 5.6)
  pushing the trolley against the rail;
* ``hoist`` prismatic, q = world z of the hook, linear motor between mast and trolley;
* ``rotator`` hinge between hook and grapple head, q = head angle counter-clockwise in
  the usual x-right/z-up picture (a rotation about world −y), hinge motor (eq. 5.5);
* ``claw`` prismatic claw cylinder in the head, q = its stroke from the closed stop
  (positive = open), linear motor between cylinder rod and head. Two links turn the rod
  into the two claws' rotation about their hinges, as in a real grapple (§7.1).

So ``Observation.tip == (q_trolley, 0, q_hoist)`` exactly (GantryKinematics relies on it).

Grasping is contact and friction only. A real grapple's claws pass in front of and
behind a log (out of the plane) and meet under it; in 2D the claw fingers therefore do
not touch logs, and the claw tips (pads) take a contact with a log only when they first
meet it from below or above (the contact normal in the head frame is mostly vertical).
A tip that first meets a log edge-on is passing beside it and ignores it until they
separate. The log is held between the two tips below and the head plate above; if it is
gripped far from its centre of mass, its weight overcomes the claw force and it tilts.

Joint damping (rail and mast friction, the rotator's leakage, the claw cylinder's flow
resistance) is a pymunk damped spring of zero stiffness on each joint, which pymunk
applies implicitly (stable at any rate) and at no Python cost per substep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk
from pymunk._chipmunk import lib as _lib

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
    PymunkEngine,
    Scene,
    SystemSpec,
)
from sims.motors import (
    HingeMotorParams,
    HydraulicDrive,
    HydraulicParams,
    LinearMotorParams,
    MotorDrive,
)

NAME = "loader2d-v1"

# ---------------------------------------------------------------------------------------
# Geometry (metres, world frame). One place; scene(), reset() and the tests read it.
# ---------------------------------------------------------------------------------------
GRAVITY = 9.81
RAIL_Z = 6.5  # trolley rail height
TROLLEY_RANGE = (0.8, 9.2)  # hook x limits (rail stops)
HOIST_RANGE = (0.7, 5.5)  # hook z limits (mast stops)
ROTATOR_RANGE = (-math.pi / 2, math.pi / 2)
STORE_CENTER = {"store_a": 2.5, "store_b": 7.5}
STORE_HALF_WIDTH = 2.0  # poles at centre ± this (inner faces ± this − POLE_HALF_WIDTH)
POLE_HALF_WIDTH = 0.06
POLE_HEIGHT = 1.8
SKID_OFFSET = 1.3  # skids at centre ± this, clear of the open claw tips
SKID_HALF = (0.12, 0.125)  # half width, half height: skid top at 0.25 m
SKID_TOP = 2 * SKID_HALF[1]

# Grapple head frame: origin at the rotator hinge (the hook), y up along the head axis.
HEAD_PLATE = (0.25, -0.30, -0.15)  # half width, bottom, top of the pressure plate
HEAD_BAR = (0.75, -0.15, -0.05)  # crossbar carrying the claw hinges
CLAW_HINGE = (0.70, -0.15)  # right claw hinge; the left one is mirrored
CLAW_LENGTH = 0.60  # hinge to tip centre
CLAW_TIP_RADIUS = 0.05
CLAW_LEVER = 0.16  # hinge to link pin
CLAW_LEVER_MID = math.radians(15.0)  # claw angle at which the lever is horizontal
CLAW_OPEN_ANGLE = math.radians(-20.0)  # claw angle (tip inward positive) at the open stop
ROD_OPEN_Y = 0.0  # cylinder crosshead height in the head frame at the open stop
CLAW_STROKE = 0.18  # crosshead travel from open to closed stop (it moves up to close)
CROSSHEAD_PIN = CLAW_HINGE[0] - CLAW_LEVER  # link pins on the crosshead at ± this
GRIP_Y = -0.44  # the grapple centre (a gripped log's axis) in the head frame

MASS = {"trolley": 600.0, "mast": 250.0, "head": 120.0, "claw": 35.0, "rod": 15.0}
LOG_DENSITY = 900.0  # kg/m³, fresh softwood
FRICTION = {"log": 0.5, "tip": 0.8, "ground": 0.7, "pole": 0.4, "head": 0.6}

# Joint damping (N·s/m, N·m·s/rad): terminal speed at full force ≈ 1.5× the speed limit.
DAMPING = {"trolley": 2600.0, "hoist": 20000.0, "rotator": 1500.0, "claw": 14000.0}

# collision types
_GROUND, _POLE, _LOG, _HEAD, _FINGER, _TIP = 1, 2, 3, 4, 5, 6
_GRAPPLE_GROUP = 1  # grapple parts never collide with each other
_CAT_LOG = 0b10
_CAT_OTHER = 0b01
_TIP_NORMAL_MIN = 0.7  # n·head_up above which a tip meets a log from below
_TIP_ENGAGE_ANGLE = math.radians(10.0)  # claws closed past this reach under a log


def _spec() -> SystemSpec:
    u_lin = 0.3  # control-signal units; u = 1 gives 96 % of full effort
    trolley = LinearMotorParams(f_max=4000.0, u_lin=u_lin)
    hoist = LinearMotorParams(f_max=18000.0, u_lin=u_lin)
    rotator = HingeMotorParams(tau_max=2000.0, omega_opt=0.0, omega_width=2.0, u_lin=u_lin)
    claw = LinearMotorParams(f_max=6000.0, u_lin=u_lin)

    def hyd(speed: float, effort: float, lag: float) -> HydraulicParams:
        return HydraulicParams(
            dead_time=0.06, valve_lag=lag, speed_limit=speed, effort_max=effort, u_max=1.0
        )

    return SystemSpec(
        name=NAME,
        structure=Gantry(),
        # the same hand positions as boom-tip control: a gantry's joints *are* the tip's x, z
        joint_sticks=JointSticks(tip=("right_x", "right_y"), rotator="left_x"),
        # the head turns in the x–z picture, about world −y; a gripped log lies along its x
        grapple=GrappleAxes(rotator_axis=(0.0, -1.0, 0.0), grip_axis=(1.0, 0.0, 0.0)),
        control_rate=100.0,
        physics_rate=1000.0,
        joints=(
            JointSpec(
                name="trolley",
                kind=JointKind.PRISMATIC,
                role=JointRole.TIP,
                lower=TROLLEY_RANGE[0],
                upper=TROLLEY_RANGE[1],
                speed_limit=1.0,
                u_limit=1.0,
                motor=trolley,
                gains=PidGains(kp=2.5, ki=8.0),
                hydraulic=hyd(1.2, 4000.0, 0.05),
            ),
            JointSpec(
                name="hoist",
                kind=JointKind.PRISMATIC,
                role=JointRole.TIP,
                lower=HOIST_RANGE[0],
                upper=HOIST_RANGE[1],
                speed_limit=0.6,
                u_limit=1.0,
                motor=hoist,
                gains=PidGains(kp=0.6, ki=12.0),
                hydraulic=hyd(0.8, 18000.0, 0.05),
            ),
            JointSpec(
                name="rotator",
                kind=JointKind.HINGE,
                role=JointRole.ROTATOR,
                lower=ROTATOR_RANGE[0],
                upper=ROTATOR_RANGE[1],
                speed_limit=0.8,
                u_limit=1.0,
                motor=rotator,
                gains=PidGains(kp=0.5, ki=10.0),
                hydraulic=hyd(1.0, 2000.0, 0.04),
            ),
            JointSpec(
                name="claw",
                kind=JointKind.PRISMATIC,
                role=JointRole.CLAW,
                lower=0.0,
                upper=CLAW_STROKE,
                speed_limit=0.15,
                u_limit=1.0,
                motor=claw,
                gains=PidGains(kp=1.0, ki=40.0),
                hydraulic=hyd(0.2, 6000.0, 0.03),
            ),
        ),
    )


@dataclass(frozen=True, kw_only=True)
class LoaderScenario:
    """What a trial starts from: logs stacked in the start store, the crane above it.

    Log lengths and radii are drawn uniformly from the given ranges; ``jitter`` (m) is the
    largest horizontal offset of a log from the store centre. The grapple starts open at
    ``hook_height`` above the start store, ``hook_offset`` (m) off its centre.
    """

    n_logs: int = 3
    log_length: tuple[float, float] = (3.0, 3.5)
    log_radius: tuple[float, float] = (0.12, 0.16)
    jitter: float = 0.15
    start: str = "store_a"
    target: str = "store_b"
    hook_height: float = 3.0
    hook_offset: float = 0.0

    def __post_init__(self) -> None:
        for name in ("start", "target"):
            if getattr(self, name) not in STORE_CENTER:
                raise ValueError(
                    f"LoaderScenario.{name} must be one of {sorted(STORE_CENTER)}, "
                    f"got {getattr(self, name)!r}"
                )
        if self.start == self.target:
            raise ValueError("LoaderScenario.start and .target must be different stores")
        if not 0 <= self.n_logs <= 6:
            raise ValueError(f"LoaderScenario.n_logs must be 0..6, got {self.n_logs}")
        lo, hi = self.log_length
        if not 0.5 <= lo <= hi <= 2 * (STORE_HALF_WIDTH - POLE_HALF_WIDTH) - 0.1:
            raise ValueError(f"LoaderScenario.log_length must fit the store, got {lo, hi}")
        lo, hi = self.log_radius
        if not 0.05 <= lo <= hi <= 0.2:
            raise ValueError(f"LoaderScenario.log_radius must be in 0.05..0.2 m, got {lo, hi}")
        if not HOIST_RANGE[0] <= self.hook_height <= HOIST_RANGE[1]:
            raise ValueError(f"LoaderScenario.hook_height must be within {HOIST_RANGE}")


def _y_quat(angle: float) -> np.ndarray:
    """(w, x, y, z) for a counter-clockwise angle in the x–z picture (rotation about −y)."""
    return np.array([math.cos(0.5 * angle), 0.0, -math.sin(0.5 * angle), 0.0])


def _rot(v: tuple[float, float], angle: float) -> tuple[float, float]:
    c, s = math.cos(angle), math.sin(angle)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


class Loader2D:
    """The loading system behind `sims.base.System`. ``hydraulic=True`` swaps the thesis's
    direct motor models for the valve-controlled `HydraulicDrive` (each joint's
    ``JointSpec.hydraulic`` parameters)."""

    def __init__(self, *, hydraulic: bool = False, iterations: int = 10) -> None:
        self.spec = _spec()
        self.hydraulic = hydraulic
        self.iterations = iterations
        self._scenario = LoaderScenario()
        self._u = [0.0, 0.0, 0.0, 0.0]
        self.reset()

    # -- System interface --------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._t

    def reset(self, scenario: object | None = None, seed: int = 0) -> Observation:
        """Rebuild the world from scratch, so a reset equals a fresh object bit for bit."""
        if scenario is not None:
            if not isinstance(scenario, LoaderScenario):
                raise TypeError(f"scenario must be a LoaderScenario, got {type(scenario)}")
            self._scenario = scenario
        sc = self._scenario
        rng = np.random.default_rng(seed)
        self._t = 0.0
        self._contacts: list[Contact] = []
        self._pending: list[tuple[pymunk.Shape, pymunk.Shape]] = []
        self._tip_holds: set[tuple[int, int]] = set()  # (tip 0/1, log index) from below
        self._build_machine(STORE_CENTER[sc.start] + sc.hook_offset, sc.hook_height)
        self._build_logs(sc, rng)
        self._install_handlers()
        dt = 1.0 / self.spec.physics_rate
        if self.hydraulic:
            self._drive: MotorDrive | HydraulicDrive = HydraulicDrive(
                [j.hydraulic for j in self.spec.joints], dt
            )
        else:
            self._drive = MotorDrive([j.motor for j in self.spec.joints], dt)
            d = self._drive
            self._effort_max = d.effort_max.tolist()
            self._u_lin = d.u_lin.tolist()
            self._w_opt = float(d.omega_opt[2])
            self._inv_w2 = float(d.inv_width_sq[2])
        self._drive.reset()
        self.actuate(np.zeros(4))
        return self.read()

    def actuate(self, u: np.ndarray) -> None:
        """Hold the control signals until the next call.

        For the direct motors eqs. 5.5/5.6 factor into a part that depends on ``u`` only
        (computed here, once per period) and the hinge motor's speed term (evaluated on
        every substep in `step`); the product equals `MotorDrive.effort` exactly.
        """
        self._u = [float(x) for x in u]
        if len(self._u) != 4:
            raise ValueError(f"u must have 4 entries, got {len(self._u)}")
        if self.hydraulic:
            self._u_array = np.array(self._u)
            return
        # per-joint constants as floats (set in reset): no numpy scalars in this path
        self._gain = [
            math.copysign(m, x) * (1.0 - math.exp(-abs(x) / c)) if x != 0.0 else 0.0
            for x, m, c in zip(self._u, self._effort_max, self._u_lin, strict=True)
        ]

    def step(self, period: float, substeps: int) -> None:
        """One control period in ``substeps`` equal substeps, control signals held.

        The substep loop calls Chipmunk through pymunk's cffi ``lib`` directly: pymunk's
        property setters and ``Space.step`` cost about as much Python as the physics of
        this small world (the bookkeeping ``Space.step`` adds — deferred adds/removes,
        post-step callbacks — is never used here).
        """
        dt = period / substeps
        if self.hydraulic:
            self._step_hydraulic(dt, substeps)
            return
        space_step, space_p = _lib.cpSpaceStep, self._p_space
        set_force, set_torque = _lib.cpBodySetForce, _lib.cpBodySetTorque
        get_w, get_angle = _lib.cpBodyGetAngularVelocity, _lib.cpBodyGetAngle
        apply_local = _lib.cpBodyApplyForceAtLocalPoint
        trolley_p, mast_p, head_p, rod_p = self._p_trolley, self._p_mast, self._p_head, self._p_rod
        pending = self._pending
        f_trolley, f_hoist, g_rot, f_claw = self._gain
        w_opt, inv_w2 = self._w_opt, self._inv_w2
        # eq. 5.6 on the prismatic joints, equal and opposite on both bodies (the
        # trolley's reaction acts on the static rail and is dropped). Chipmunk clears
        # forces after every step, so they are set again on each substep.
        trolley_force, mast_force = (f_trolley, -f_hoist), (0.0, f_hoist)
        # claw cylinder: positive u pushes the rod down the head axis (opens); the
        # reaction acts on the head along that axis through its origin
        claw_local, origin = (0.0, f_claw), (0.0, 0.0)
        exp, cos, sin = math.exp, math.cos, math.sin
        t = self._t
        for _ in range(substeps):
            set_force(trolley_p, trolley_force)
            set_force(mast_p, mast_force)
            if g_rot != 0.0:
                # eq. 5.5 from the rotator's current speed. The mast cannot turn (infinite
                # inertia), so the reaction torque on it would do nothing and is dropped.
                w = get_w(head_p)
                set_torque(head_p, g_rot * exp(-((abs(w) - w_opt) ** 2) * inv_w2))
            if f_claw != 0.0:
                a = get_angle(head_p)
                set_force(rod_p, (f_claw * sin(a), -f_claw * cos(a)))
                apply_local(head_p, claw_local, origin)
            space_step(space_p, dt)
            t += dt
            if pending:
                self._t = t
                self._resolve_contacts()
        self._t = t

    def _step_hydraulic(self, dt: float, substeps: int) -> None:
        drive = self._drive
        assert isinstance(drive, HydraulicDrive)
        if abs(dt - drive.dt) > 1e-12:
            # A protocol chose another physics rate: the dead-time line is counted in
            # substeps, so the drive is rebuilt for it (its state restarts).
            drive = self._drive = HydraulicDrive([j.hydraulic for j in self.spec.joints], dt)
        # The valve line and spool run ahead for the whole period (they do not depend on
        # the joint speeds); per substep only the velocity-source law is evaluated, on
        # plain floats — the same IEEE operations as `HydraulicDrive.effort_toward`.
        targets = drive.advance(self._u_array, substeps).tolist()
        band = drive._band.tolist()
        e_max = drive.effort_max.tolist()
        space_step, space_p = _lib.cpSpaceStep, self._p_space
        set_force, set_torque = _lib.cpBodySetForce, _lib.cpBodySetTorque
        get_angle, apply_local = _lib.cpBodyGetAngle, _lib.cpBodyApplyForceAtLocalPoint
        trolley_p, mast_p, head_p, rod_p = self._p_trolley, self._p_mast, self._p_head, self._p_rod
        pending = self._pending
        cos, sin = math.cos, math.sin
        t = self._t
        for target in targets:
            e = [
                m * min(1.0, max(-1.0, (x - w) / c))
                for x, w, c, m in zip(target, self._speed_values(), band, e_max, strict=True)
            ]
            f_trolley, f_hoist, tau, f_claw = e
            set_force(trolley_p, (f_trolley, -f_hoist))
            set_force(mast_p, (0.0, f_hoist))
            set_torque(head_p, tau)
            a = get_angle(head_p)
            set_force(rod_p, (f_claw * sin(a), -f_claw * cos(a)))
            apply_local(head_p, (0.0, f_claw), (0.0, 0.0))
            space_step(space_p, dt)
            t += dt
            if pending:
                self._t = t
                self._resolve_contacts()
        self._t = t

    def read(self) -> Observation:
        """Sensor values now (a copy), and the contacts that began since the last read."""
        get_pos, get_angle = _lib.cpBodyGetPosition, _lib.cpBodyGetAngle
        head_p = self._p_head
        m = get_pos(self._p_mast)
        a = get_angle(head_p)
        claw_q = self._claw_q()
        g = _lib.cpBodyLocalToWorld(head_p, (0.0, GRIP_Y))
        h = 0.5 * a
        cos, sin = math.cos, math.sin
        # One flat list, one array, views for the fields: a single allocation per read.
        # The views share a fresh buffer nobody else holds, so each is still the
        # observation's own copy (sims.base contract).
        flat = [m.x, m.y, a, claw_q, *self._speed_values(), m.x, 0.0, m.y, g.x, 0.0, g.y]
        flat += (cos(h), 0.0, -sin(h), 0.0)
        for p in self._p_logs:
            pos = get_pos(p)
            flat += (pos.x, 0.0, pos.y)
        for p in self._p_logs:
            h = 0.5 * get_angle(p)
            flat += (cos(h), 0.0, -sin(h), 0.0)
        arr = np.array(flat)
        n = len(self._p_logs)
        contacts = tuple(self._contacts) if self._contacts else ()
        self._contacts = []
        return Observation(
            t=self._t,
            q=arr[0:4],
            qd=arr[4:8],
            tip=arr[8:11],
            grapple_pos=arr[11:14],
            grapple_quat=arr[14:18],
            claw_opening=min(1.0, max(0.0, claw_q / CLAW_STROKE)),
            log_pos=arr[18 : 18 + 3 * n].reshape(n, 3),
            log_quat=arr[18 + 3 * n :].reshape(n, 4),
            held=self._held(claw_q) if self._tip_holds else (),
            contacts=contacts,
        )

    def scene(self) -> Scene:
        regions = []
        obstacles = []
        inner = STORE_HALF_WIDTH - POLE_HALF_WIDTH
        for name, c in STORE_CENTER.items():
            regions.append(
                Box(
                    name=name,
                    center=(c, 0.0, 0.5 * POLE_HEIGHT),
                    half_size=(inner, 0.5, 0.5 * POLE_HEIGHT),
                )
            )
            for side, x in (("left", c - STORE_HALF_WIDTH), ("right", c + STORE_HALF_WIDTH)):
                obstacles.append(
                    Box(
                        name=f"pole_{name[-1]}_{side}",
                        center=(x, 0.0, 0.5 * POLE_HEIGHT),
                        half_size=(POLE_HALF_WIDTH, 0.1, 0.5 * POLE_HEIGHT),
                    )
                )
        lo, hi = TROLLEY_RANGE
        zlo, zhi = HOIST_RANGE
        workspace = Box(
            name="workspace",
            center=(0.5 * (lo + hi), 0.0, 0.5 * (zlo + zhi)),
            half_size=(0.5 * (hi - lo), 0.0, 0.5 * (zhi - zlo)),
        )
        return Scene(
            regions=tuple(regions),
            obstacles=tuple(obstacles),
            workspace=workspace,
            log_length=tuple(self._log_length),
            log_radius=tuple(self._log_radius),
        )

    @property
    def scenario(self) -> LoaderScenario:
        return self._scenario

    def base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The gantry's kinematics are written in the world frame."""
        return np.zeros(3), np.eye(3)

    def engine(self) -> PymunkEngine:
        return PymunkEngine(space=self.space)

    # -- what tasks and metrics need beyond the interface ------------------------------

    def held(self) -> tuple[int, ...]:
        """Logs the grapple holds: met from below by at least one claw tip, and clear of
        the ground (a tip under a log still lying in its store does not lift it yet)."""
        return self._held(self._claw_q()) if self._tip_holds else ()

    def logs_in(self, region: str) -> tuple[int, ...]:
        """Indices of the logs whose centre lies in ``region`` and that are not held."""
        box = self.scene().region(region)
        held = set(self.held())
        return tuple(
            i
            for i, b in enumerate(self._logs)
            if i not in held and box.contains(np.array([b.position.x, 0.0, b.position.y]))
        )

    def claw_angles(self) -> tuple[float, float]:
        """The two claws' hinge angles (rad, tip inward positive): the internal sensors."""
        a = self._head.angle
        return (-(self._claws[0].angle - a), self._claws[1].angle - a)

    def efforts(self) -> np.ndarray:
        """Torques/forces the drive produces now, from the held signals and current speeds.

        For the hydraulic drive this is the effort toward the spool's current target; it
        does not advance the valve line (a diagnostic must not change the state).
        """
        if isinstance(self._drive, HydraulicDrive):
            d = self._drive
            return d.effort_toward(d.spool * d.speed_limit, self._speeds())
        w = _lib.cpBodyGetAngularVelocity(self._p_head)
        g = self._gain
        return np.array(
            [g[0], g[1], g[2] * math.exp(-((abs(w) - self._w_opt) ** 2) * self._inv_w2), g[3]]
        )

    # -- internals -----------------------------------------------------------------------
    def _claw_q(self) -> float:
        rod = _lib.cpBodyGetPosition(self._p_rod)
        return (ROD_OPEN_Y + CLAW_STROKE) - _lib.cpBodyWorldToLocal(self._p_head, rod).y

    def _speed_values(self) -> tuple[float, float, float, float]:
        """Joint speeds (spec order) as floats, straight from Chipmunk."""
        lib = _lib
        mast_p, head_p, rod_p = self._p_mast, self._p_head, self._p_rod
        v = lib.cpBodyGetVelocity(mast_p)
        rod_v = lib.cpBodyGetVelocity(rod_p)
        head_v = lib.cpBodyGetVelocityAtWorldPoint(head_p, lib.cpBodyGetPosition(rod_p))
        a = lib.cpBodyGetAngle(head_p)
        y_dot = -math.sin(a) * (rod_v.x - head_v.x) + math.cos(a) * (rod_v.y - head_v.y)
        w = lib.cpBodyGetAngularVelocity(head_p) - lib.cpBodyGetAngularVelocity(mast_p)
        return (v.x, v.y, w, -y_dot)

    def _speeds(self) -> np.ndarray:
        return np.array(self._speed_values())

    def _held(self, claw_q: float) -> tuple[int, ...]:
        closing = self._u[3] <= 0.0 or claw_q < CLAW_STROKE * 0.95
        if not closing:
            return ()
        holds = {i for _, i in self._tip_holds}
        return tuple(
            i
            for i in sorted(holds)
            if not any(s.collision_type == _GROUND for s in self._touching(self._logs[i]))
        )

    def _touching(self, body: pymunk.Body) -> list[pymunk.Shape]:
        out: list[pymunk.Shape] = []

        def visit(arb: pymunk.Arbiter) -> None:
            a, b = arb.shapes
            out.append(b if a.body is body else a)

        body.each_arbiter(visit)
        return out

    def _build_machine(self, hook_x: float, hook_z: float) -> None:
        space = pymunk.Space()
        space.gravity = (0.0, -GRAVITY)
        space.iterations = self.iterations
        self.space = space
        self._p_space = space._space  # Chipmunk pointers for the cffi fast paths
        static = space.static_body
        self._names: dict[pymunk.Shape, str] = {}
        other = pymunk.ShapeFilter(categories=_CAT_OTHER)

        def static_shape(shape: pymunk.Shape, name: str, ctype: int, friction: float) -> None:
            shape.collision_type = ctype
            shape.friction = friction
            shape.filter = other
            self._names[shape] = name
            space.add(shape)

        ground = pymunk.Segment(static, (-5.0, -0.5), (15.0, -0.5), 0.5)
        static_shape(ground, "ground", _GROUND, FRICTION["ground"])
        for store, c in STORE_CENTER.items():
            tag = store[-1]
            for side, sx in (("left", -1.0), ("right", 1.0)):
                x = c + sx * SKID_OFFSET
                skid = pymunk.Poly(static, _box(x, SKID_HALF[1], *SKID_HALF), radius=0.0)
                static_shape(skid, "ground", _GROUND, FRICTION["ground"])
                px = c + sx * STORE_HALF_WIDTH
                pole = pymunk.Poly(
                    static, _box(px, 0.5 * POLE_HEIGHT, POLE_HALF_WIDTH, 0.5 * POLE_HEIGHT)
                )
                static_shape(pole, f"pole_{tag}_{side}", _POLE, FRICTION["pole"])

        # trolley on the rail: prismatic = groove (with stops at its ends) + no rotation
        trolley = pymunk.Body(MASS["trolley"], math.inf)
        trolley.position = (hook_x, RAIL_Z)
        rail = pymunk.GrooveJoint(
            static, trolley, (TROLLEY_RANGE[0], RAIL_Z), (TROLLEY_RANGE[1], RAIL_Z), (0, 0)
        )
        rail_damp = pymunk.DampedSpring(
            static, trolley, (-1000.0, RAIL_Z), (0, 0), 0.0, 0.0, DAMPING["trolley"]
        )
        # hoist mast: vertical groove in the trolley frame; its lower end is the hook (tip)
        mast = pymunk.Body(MASS["mast"], math.inf)
        mast.position = (hook_x, hook_z)
        mast_joint = pymunk.GrooveJoint(
            trolley, mast, (0.0, HOIST_RANGE[0] - RAIL_Z), (0.0, HOIST_RANGE[1] - RAIL_Z), (0, 0)
        )
        mast_damp = pymunk.DampedSpring(
            trolley, mast, (0.0, 1000.0), (0, 0), 0.0, 0.0, DAMPING["hoist"]
        )
        space.add(trolley, mast, rail, rail_damp, mast_joint, mast_damp)
        self._trolley, self._mast = trolley, mast
        self._p_trolley, self._p_mast = trolley._body, mast._body

        # grapple head on the rotator hinge at the hook
        group = pymunk.ShapeFilter(group=_GRAPPLE_GROUP, categories=_CAT_OTHER)
        hw, hb, ht = HEAD_PLATE
        bw, bb, bt = HEAD_BAR
        head_verts = [(-hw, hb), (hw, hb), (hw, ht), (-hw, ht)]
        bar_verts = [(-bw, bb), (bw, bb), (bw, bt), (-bw, bt)]
        moment = pymunk.moment_for_box(MASS["head"], (2 * bw, bt - hb))
        head = pymunk.Body(MASS["head"], moment)
        head.position = (hook_x, hook_z)
        plate = pymunk.Poly(head, head_verts, radius=0.01)
        bar = pymunk.Poly(head, bar_verts, radius=0.0)
        for s in (plate, bar):
            s.collision_type = _HEAD
            s.friction = FRICTION["head"]
            s.filter = group
            self._names[s] = "grapple"
        pivot = pymunk.PivotJoint(mast, head, (hook_x, hook_z))
        limit = pymunk.RotaryLimitJoint(mast, head, *ROTATOR_RANGE)
        rot_damp = pymunk.DampedRotarySpring(mast, head, 0.0, 0.0, DAMPING["rotator"])
        space.add(head, plate, bar, pivot, limit, rot_damp)
        self._head = head
        self._p_head = head._body

        # claw cylinder rod with a crosshead: slides on the head axis between its stops
        rod = pymunk.Body(MASS["rod"], MASS["rod"] * (2 * CROSSHEAD_PIN) ** 2 / 12.0)
        rod.position = (hook_x, hook_z + ROD_OPEN_Y)
        rod_joint = pymunk.GrooveJoint(
            head, rod, (0.0, ROD_OPEN_Y), (0.0, ROD_OPEN_Y + CLAW_STROKE), (0, 0)
        )
        rod_damp = pymunk.DampedSpring(head, rod, (0.0, 1000.0), (0, 0), 0.0, 0.0, DAMPING["claw"])
        rod_guide = pymunk.GearJoint(head, rod, 0.0, 1.0)  # the crosshead turns with the head
        space.add(rod, rod_joint, rod_damp, rod_guide)
        self._rod = rod
        self._p_rod = rod._body

        # two claws on hinges, each linked to the rod; built in the open position
        tip_filter = pymunk.ShapeFilter(group=_GRAPPLE_GROUP, categories=_CAT_OTHER)
        finger_filter = pymunk.ShapeFilter(
            group=_GRAPPLE_GROUP, categories=_CAT_OTHER, mask=_CAT_OTHER
        )
        self._claws: list[pymunk.Body] = []
        self._tips: list[pymunk.Shape] = []
        for side in (1.0, -1.0):  # right, left
            hinge = (side * CLAW_HINGE[0] + hook_x, CLAW_HINGE[1] + hook_z)
            claw_moment = MASS["claw"] * CLAW_LENGTH**2 / 3.0
            claw = pymunk.Body(MASS["claw"], claw_moment)
            claw.position = hinge
            # right claw closes clockwise (negative pymunk angle), the left one mirrored
            claw.angle = -side * CLAW_OPEN_ANGLE
            finger = pymunk.Segment(claw, (0.0, 0.0), (0.0, -CLAW_LENGTH), 0.04)
            finger.filter = finger_filter  # passes beside logs (out of the plane)
            tip = pymunk.Circle(claw, CLAW_TIP_RADIUS, (0.0, -CLAW_LENGTH))
            tip.filter = tip_filter
            finger.collision_type = _FINGER
            tip.collision_type = _TIP
            for s in (finger, tip):
                s.friction = FRICTION["tip"]
                self._names[s] = "grapple"
            # lever pin: inward, horizontal at CLAW_LEVER_MID
            lever_local = _rot((-side * CLAW_LEVER, 0.0), side * CLAW_LEVER_MID)
            hinge_joint = pymunk.PivotJoint(head, claw, hinge)
            link = pymunk.PinJoint(rod, claw, (side * CROSSHEAD_PIN, 0.0), lever_local)
            space.add(claw, finger, tip, hinge_joint, link)
            self._claws.append(claw)
            self._tips.append(tip)
        self._tip_index = {self._tips[0]: 0, self._tips[1]: 1}

    def _build_logs(self, sc: LoaderScenario, rng: np.random.Generator) -> None:
        c = STORE_CENTER[sc.start]
        log_filter = pymunk.ShapeFilter(categories=_CAT_LOG)
        self._logs: list[pymunk.Body] = []
        self._p_logs: list[object] = []
        self._log_length: list[float] = []
        self._log_radius: list[float] = []
        self._log_index: dict[pymunk.Body, int] = {}
        z = SKID_TOP
        for i in range(sc.n_logs):
            length = float(rng.uniform(*sc.log_length))
            r = float(rng.uniform(*sc.log_radius))
            x = c + float(rng.uniform(-sc.jitter, sc.jitter))
            # a cylinder of radius r seen from the side; mass and inertia of the cylinder
            mass = LOG_DENSITY * math.pi * r * r * length
            moment = mass * (length * length / 12.0 + r * r / 4.0)
            body = pymunk.Body(mass, moment)
            body.position = (x, z + r + 0.002)
            shape = pymunk.Poly(body, _box(0.0, 0.0, 0.5 * length - 0.02, r - 0.02), radius=0.02)
            shape.collision_type = _LOG
            shape.friction = FRICTION["log"]
            shape.filter = log_filter
            self._names[shape] = f"log{i}"
            self.space.add(body, shape)
            self._logs.append(body)
            self._p_logs.append(body._body)
            self._log_length.append(length)
            self._log_radius.append(r)
            self._log_index[body] = i
            z += 2 * r + 0.002

    def _install_handlers(self) -> None:
        space = self.space
        space.on_collision(_TIP, _LOG, begin=self._tip_begin, separate=self._tip_separate)
        for a in (_LOG, _HEAD, _FINGER, _TIP):
            for b in (_POLE, _GROUND):
                space.on_collision(a, b, begin=self._contact_begin)

    def _tip_begin(self, arb: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        # Accept a tip–log contact only if the tip meets the log from below in the head
        # frame and the claw has closed past _TIP_ENGAGE_ANGLE. Otherwise the tip is passing
        # beside the log (out of the plane: from above, edge-on, or with the claws spread
        # wider than the log) and ignores it until they separate.
        tip, log = arb.shapes
        n = arb.normal  # from tip to log
        a = self._head.angle
        up = -math.sin(a) * n.x + math.cos(a) * n.y
        claw = tip.body
        index = self._tip_index[tip]
        # claw angle, tip inward positive (the right claw closes clockwise)
        angle = (self._head.angle - claw.angle) if index == 0 else (claw.angle - self._head.angle)
        if up < _TIP_NORMAL_MIN or angle < _TIP_ENGAGE_ANGLE:
            arb.process_collision = False
        else:
            self._tip_holds.add((index, self._log_index[log.body]))

    def _tip_separate(self, arb: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        tip, log = arb.shapes
        # also called while the space is torn down, when shapes have lost their bodies
        key = (self._tip_index.get(tip), self._log_index.get(log.body))
        self._tip_holds.discard(key)

    def _contact_begin(self, arb: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        # The impulse is known only after the solver: note the pair, resolve after the step.
        self._pending.append(arb.shapes)

    def _resolve_contacts(self) -> None:
        for a, b in self._pending:
            found = [0.0]

            def visit(arb: pymunk.Arbiter, a=a, b=b, found=found) -> None:
                sa, sb = arb.shapes
                if (sa is a and sb is b) or (sa is b and sb is a):
                    found[0] = arb.total_impulse.length

            a.body.each_arbiter(visit)
            self._contacts.append(
                Contact(t=self._t, a=self._names[a], b=self._names[b], impulse=found[0])
            )
        self._pending.clear()


def _box(cx: float, cy: float, hx: float, hy: float) -> list[tuple[float, float]]:
    return [(cx - hx, cy - hy), (cx + hx, cy - hy), (cx + hx, cy + hy), (cx - hx, cy + hy)]
