"""`Loader2D`: the loading crane behind `sims.base.System` (see `sims.loader2d`)."""

from __future__ import annotations

import math
import platform
import sys

import numpy as np
import pymunk
import pymunk._chipmunk as _chipmunk
from pymunk._chipmunk import ffi as _ffi
from pymunk._chipmunk import lib as _lib

from sims import jit
from sims.actuation import RECORDED_DEFAULT, JointOverrides, check_actuators, with_overrides
from sims.base import Box, Contact, Observation, PymunkEngine, Scene
from sims.loader2d.build import add_logs, build_machine
from sims.loader2d.dimensions import (
    CLAW_STROKE,
    FINGER,
    GRIP_Y,
    GROUND,
    HEAD,
    HOIST_RANGE,
    LOG,
    POLE,
    POLE_HALF_WIDTH,
    POLE_HEIGHT,
    ROD_OPEN_Y,
    STORE_CENTER,
    STORE_HALF_WIDTH,
    TIP,
    TROLLEY_RANGE,
    make_spec,
)
from sims.loader2d.scenario import LoaderScenario
from sims.motors import HydraulicDrive, MotorDrive

_TIP_NORMAL_MIN = 0.7  # n·head_up above which a tip meets a log from below
_TIP_ENGAGE_ANGLE = math.radians(10.0)  # claws closed past this reach under a log
# What claws opened back past _TIP_ENGAGE_ANGLE do with a log resting on their tips
# (`Loader2D`'s ``open_claws``). "hold": nothing, the contact lasts until the two
# separate, so a log lifted off its support stayed on the tips of claws opened to the
# stop and rose with the grapple (a grapple opened in the air carried its log 2 m up:
# the dry run's "release jam", issue 15). "drop": the claws have spread wider than the
# log, which passes between them as from a real grapple; the contact is ignored until
# they separate. Records without the option ran "hold".
OPEN_CLAWS = ("hold", "drop")
RECORDED_OPEN_CLAWS = "hold"


# The direct motors' substeps as one kernel calling Chipmunk's C functions, as pymunk's
# cffi layer does from Python (`Loader2D.step`): ≈ 10 Python calls a substep cost about
# a quarter of the physics. Bodies and the space are passed as addresses. A `cpVect`
# (two doubles) by value is declared as two doubles: on x86-64 (System V) and AArch64
# such a struct travels in two floating-point registers exactly as two doubles do;
# elsewhere (Windows x64 passes it by reference, 32-bit addresses) the substeps stay
# in Python.
DIRECT_CALLS = (
    sys.platform != "win32"
    and sys.maxsize > 2**32
    and platform.machine().lower() in ("x86_64", "amd64", "aarch64", "arm64")
)
_CHIPMUNK = _chipmunk.__file__
_cp_space_step = jit.c_function(__name__, "cpSpaceStep", "void(int64, float64)", _CHIPMUNK)
_cp_set_force = jit.c_function(__name__, "cpBodySetForce", "void(int64, f8, f8)", _CHIPMUNK)
_cp_set_torque = jit.c_function(__name__, "cpBodySetTorque", "void(int64, f8)", _CHIPMUNK)
_cp_angle = jit.c_function(__name__, "cpBodyGetAngle", "f8(int64)", _CHIPMUNK)
_cp_angular_velocity = jit.c_function(__name__, "cpBodyGetAngularVelocity", "f8(int64)", _CHIPMUNK)
_cp_apply_local = jit.c_function(
    __name__, "cpBodyApplyForceAtLocalPoint", "void(int64, f8, f8, f8, f8)", _CHIPMUNK
)


@jit.jitable
def _speed_term(w, w_opt, inv_w2, two):
    """Eq. 5.5's speed factor ``exp(−(|ω| − ω_opt)²/ω_width²)`` as the Python substeps
    compute it, squaring with C ``pow``. ``two`` is 2.0, passed in: with a constant
    exponent of 2 LLVM turns the kernel's ``pow`` into a product, which rounds
    differently for about one value in 1200."""
    return math.exp(-math.pow(abs(w) - w_opt, two) * inv_w2)


@jit.kernel(
    "int64(int64[::1], float64, float64, float64, float64, float64, float64, float64,"
    " float64, int64, int64[::1])"
)
def _motor_substeps(bodies, f_trolley, f_hoist, g_rot, f_claw, w_opt, inv_w2, two, dt, n, began):
    """Up to ``n`` substeps of ``dt`` with the direct motors' held efforts (`Loader2D.step`
    for what each call does); ``bodies`` holds the space's, trolley's, mast's, head's and
    rod's addresses, ``two`` is 2.0 (`_speed_term`). Returns the substeps done: it
    stops after one in which a contact began (``began[0]`` set by a begin callback),
    whose impulse Python reads next."""
    space, trolley, mast, head, rod = bodies[0], bodies[1], bodies[2], bodies[3], bodies[4]
    for k in range(n):
        _cp_set_force(trolley, f_trolley, -f_hoist)
        _cp_set_force(mast, 0.0, f_hoist)
        if g_rot != 0.0:
            w = _cp_angular_velocity(head)
            _cp_set_torque(head, g_rot * _speed_term(w, w_opt, inv_w2, two))
        if f_claw != 0.0:
            a = _cp_angle(head)
            _cp_set_force(rod, f_claw * math.sin(a), -f_claw * math.cos(a))
            _cp_apply_local(head, 0.0, f_claw, 0.0, 0.0)
        _cp_space_step(space, dt)
        if began[0] != 0:
            return k + 1
    return n


def _y_quat(angle: float) -> np.ndarray:
    """(w, x, y, z) for a counter-clockwise angle in the x–z picture (rotation about −y)."""
    return np.array([math.cos(0.5 * angle), 0.0, -math.sin(0.5 * angle), 0.0])


class Loader2D:
    """The loading system behind `sims.base.System`.

    ``actuators="direct"`` (the default) is the thesis's loader (§7.1: linear motors on
    the prismatic joints, a hinge motor on the rotator, eqs. 5.5/5.6);
    ``actuators="hydraulic"`` swaps them for the valve-controlled `HydraulicDrive` (each
    joint's ``JointSpec.hydraulic``, ``joints`` overriding single values, see
    `sims.actuation.with_overrides`). ``open_claws`` (`OPEN_CLAWS`): whether claws
    opened back past the engaging angle let a log on their tips go ("drop")."""

    def __init__(
        self,
        *,
        actuators: str = RECORDED_DEFAULT,
        joints: JointOverrides | None = None,
        iterations: int = 10,
        open_claws: str = RECORDED_OPEN_CLAWS,
    ) -> None:
        if open_claws not in OPEN_CLAWS:
            raise ValueError(f"open_claws must be one of {OPEN_CLAWS}, got {open_claws!r}")
        self.open_claws = open_claws
        self._drop_open = open_claws == "drop"
        self.hydraulic = check_actuators(actuators) == "hydraulic"
        self.spec = with_overrides(make_spec(hydraulic=self.hydraulic), joints)
        self.iterations = iterations
        self.direct_calls = DIRECT_CALLS  # False: `step` keeps its substeps in Python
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
        self._tip_passing: set[tuple[int, int]] = set()  # let go by open claws ("drop")
        self._build(sc, rng)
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
        if self._drop_open:
            self._watch_open_claws()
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

        The substeps call Chipmunk's functions directly, not pymunk's: its property
        setters and ``Space.step`` cost about as much Python as the physics of this
        small world (the bookkeeping ``Space.step`` adds — deferred adds/removes,
        post-step callbacks — is never used here). The direct motors' substeps run in
        one kernel (`_motor_substeps`), which hands back to Python after a substep in
        which a contact began, so its impulse is read at that substep as before; the
        hydraulic drive's, and the direct motors' where the kernel cannot call
        Chipmunk (`DIRECT_CALLS`), go through pymunk's cffi ``lib`` from Python.
        """
        dt = period / substeps
        if self.hydraulic:
            self._step_hydraulic(dt, substeps)
            return
        if not self.direct_calls:
            self._step_python(dt, substeps)
            return
        f_trolley, f_hoist, g_rot, f_claw = self._gain
        w_opt, inv_w2, bodies, began = self._w_opt, self._inv_w2, self._addresses, self._began
        t, done = self._t, 0
        while done < substeps:
            k = _motor_substeps(
                bodies, f_trolley, f_hoist, g_rot, f_claw, w_opt, inv_w2, 2.0, dt,
                substeps - done, began,
            )  # fmt: skip
            for _ in range(k):
                t += dt
            done += k
            if self._pending:
                self._t = t
                self._resolve_contacts()
        self._t = t

    def _step_python(self, dt: float, substeps: int) -> None:
        """`step`'s substeps in Python through pymunk's cffi ``lib``: where the kernel's
        direct calls are not made (`DIRECT_CALLS`), and the kernel's reference."""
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
        grounded = self._grounded
        return tuple(i for i in sorted(holds) if not grounded[i])

    def _build(self, sc: LoaderScenario, rng: np.random.Generator) -> None:
        """A fresh world for ``sc`` (`sims.loader2d.build`), and the handles the fast paths
        keep: the bodies and their Chipmunk pointers for the cffi calls."""
        m = build_machine(STORE_CENTER[sc.start] + sc.hook_offset, sc.hook_height, self.iterations)
        self.space = m.space
        self._p_space = m.space._space
        self._names = m.names
        self._trolley, self._mast, self._head, self._rod = m.trolley, m.mast, m.head, m.rod
        self._p_trolley, self._p_mast = m.trolley._body, m.mast._body
        self._p_head, self._p_rod = m.head._body, m.rod._body
        self._addresses = np.array(
            [int(_ffi.cast("uintptr_t", p)) for p in (self._p_space, self._p_trolley,
             self._p_mast, self._p_head, self._p_rod)],
            dtype=np.int64,
        )  # fmt: skip
        self._began = np.zeros(1, dtype=np.int64)  # set by a begin callback (`step`)
        self._claws, self._tips = list(m.claws), list(m.tips)
        self._tip_index = {m.tips[0]: 0, m.tips[1]: 1}
        logs = add_logs(self.space, self._names, sc, rng)
        self._logs = list(logs.bodies)
        self._p_logs = [b._body for b in logs.bodies]
        self._log_length, self._log_radius = list(logs.lengths), list(logs.radii)
        self._log_index = {b: i for i, b in enumerate(logs.bodies)}
        self._grounded = [0] * len(self._logs)  # open (log, ground) contacts per log

    def _install_handlers(self) -> None:
        space = self.space
        self._watching_open = False
        space.on_collision(TIP, LOG, begin=self._tip_begin, separate=self._tip_separate)
        for a in (LOG, HEAD, FINGER, TIP):
            for b in (POLE, GROUND):
                space.on_collision(a, b, begin=self._contact_begin)
        space.on_collision(LOG, GROUND, begin=self._ground_begin, separate=self._ground_separate)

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

    def _claw_angle(self, tip: pymunk.Shape) -> float:
        """The claw's hinge angle, tip inward positive (the right claw closes clockwise)."""
        claw = tip.body
        if self._tip_index[tip] == 0:
            return self._head.angle - claw.angle
        return claw.angle - self._head.angle

    def _watch_open_claws(self) -> None:
        """open_claws "drop": look at the tip contacts on every substep only while claws
        that hold a log are driven open, or a contact is being let go (`_tip_pre_solve`):
        a Python call per touching tip and substep (the open tips pass through logs as
        the grapple comes down) cost 40 % of the physics of a scripted transfer. Claws
        not driven open do not open past the engaging angle."""
        watch = (self._u[3] > 0.0 and bool(self._tip_holds)) or bool(self._tip_passing)
        if watch == self._watching_open:
            return
        self._watching_open = watch
        self.space.on_collision(
            TIP,
            LOG,
            begin=self._tip_begin,
            pre_solve=self._tip_pre_solve if watch else None,
            separate=self._tip_separate,
        )

    def _tip_pre_solve(self, arb: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        # open_claws "drop": a tip under a log whose claw has opened back past the
        # engaging angle has spread wider than the log, which passes between the claws
        # (out of the plane); the contact is ignored until they separate (`OPEN_CLAWS`)
        tip, log = arb.shapes
        key = (self._tip_index[tip], self._log_index[log.body])
        if key not in self._tip_holds and key not in self._tip_passing:
            return  # rejected as it began (passing beside the log): that lasts
        if key in self._tip_passing:
            arb.process_collision = False  # closing again before they part: still beside it
        elif self._claw_angle(tip) < _TIP_ENGAGE_ANGLE:
            arb.process_collision = False
            self._tip_holds.discard(key)
            self._tip_passing.add(key)

    def _tip_separate(self, arb: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        tip, log = arb.shapes
        # also called while the space is torn down, when shapes have lost their bodies
        key = (self._tip_index.get(tip), self._log_index.get(log.body))
        self._tip_holds.discard(key)
        self._tip_passing.discard(key)  # type: ignore[arg-type]

    def _contact_begin(self, arb: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        # The impulse is known only after the solver: note the pair, resolve after the step
        # (and tell the substep kernel to return to Python after it).
        self._pending.append(arb.shapes)
        self._began[0] = 1

    # A log lies on the ground while one of its contacts with a ground shape lasts:
    # Chipmunk calls begin on the first substep of a contact and separate on the first
    # without it, so the count of open (log, ground) contacts is what walking the log's
    # arbiters at a read found (`_held`: ≈ 8 µs of a read while a tip holds a log, for a
    # Python callback per arbiter). `tests/sims/test_loader2d.py` holds the two equal.

    def _ground_begin(self, arb: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self._contact_begin(arb, space, data)
        self._grounded[self._log_index[arb.shapes[0].body]] += 1

    def _ground_separate(self, arb: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        # also called while the space is torn down, when shapes have lost their bodies
        # (and for the bodies of a world a reset replaced, which this index never held)
        i = self._log_index.get(arb.shapes[0].body)
        if i is not None:
            self._grounded[i] -= 1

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
        self._began[0] = 0
