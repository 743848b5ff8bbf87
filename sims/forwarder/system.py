"""`Forwarder830`: the Valmet 830-class forwarder behind `sims.base.System`.

Data flow of one control period (DESIGN.md, one step)::

    actuate(u)          u held; for the direct motors the u-part of eqs. 5.5/5.6 is
                        evaluated once here (it does not change within the period)
    step(period, n)     n × [ joint speeds → motor model → data.ctrl (motor actuators,
                        gear 1, ctrl = torque/force) → mj_step ]
    read()              joint sensors, tip/grapple poses, logs, held logs, new contacts

No MuJoCo position or velocity servo is used anywhere (thesis §3.3): every effort comes
from `sims.motors`, driven by the caller's velocity PIDs.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from sims import motors
from sims.actuation import RECORDED_DEFAULT, JointOverrides, check_actuators, with_overrides
from sims.base import (
    Box,
    Contact,
    MujocoEngine,
    Observation,
    Scene,
    SlewColumn,
)
from sims.forwarder.geometry import ForwarderGeometry
from sims.forwarder.machine_mjcf import ACTUATED
from sims.forwarder.model import build
from sims.forwarder.scenario import ForwarderScenario
from sims.forwarder.spec import RECORDED_TUNING, make_spec, system_name
from sims.motors import (
    HydraulicDrive,
    MotorDrive,
    stable_band,
)

# Geoms whose contacts with a log or the grapple are reported (the rest are internal).
_REPORTED_PREFIXES = ("ground", "bunk", "stake", "gate", "cab", "engine", "pedestal", "wheel")
_REPORTED_NAMES = ("rear_frame", "front_frame")

# Held-log sensor (`Forwarder830._held`), with hysteresis: the claw contacts of a
# squeezed log come and go every few physics steps, so raw "touches both claws" flickers.
# A log is *secured* now if it touches both claws, or one claw while moving with the
# grapple (its speed relative to the grapple's rigid motion below HELD_KEEP_SPEED). It
# becomes held when it touches both claws and moves with the grapple (below
# HELD_GRASP_SPEED: a log the opening claws brush in passing is not grasped); it stays
# held until it has not been secured for HELD_GRACE seconds.
HELD_GRASP_SPEED = 0.1  # m/s
HELD_KEEP_SPEED = 0.3  # m/s
HELD_GRACE = 0.05  # s
# How the held sensor looks at the claw contacts (`Forwarder830`'s ``held_sensor``).
# "instant" — what every trial recorded before the option ran, so a record without it
# re-simulates on it — reads them at the read() instant only, once per control period:
# a log the closing claws scoop off the ground or squeeze touched them only between the
# samples for HELD_GRACE (five in a row) and was "released"; a log falling out of the
# opening claws brushed both at once and was "grasped" again (tests/sims/
# test_forwarder.py, the lean contact model with hydraulic claws); and a log just set down
# on the bunk, lying between the open claws, was "grasped" by them and "held" until the
# grapple had risen clear (for seconds, a second grasp and release in a dry run's events).
# "period" also counts a claw contact made at any physics substep since the last read,
# and takes a log into the grip only while the claws push closed with at least
# HELD_SQUEEZE of their peak effort (the claw valve's direction).
HELD_SENSORS = ("instant", "period")
RECORDED_HELD_SENSOR = "instant"
HELD_SQUEEZE = 0.05  # fraction of the claw's peak effort, closing
# The hydraulic claws' velocity-source band (see `Forwarder830._claw_armature`).
CLAW_BAND = 0.5
# Whether the right claw keeps its joint damping under the hydraulic drive
# (`Forwarder830`'s ``coupled_claw_damping``). The drive's law already is the flow losses,
# so the joints it moves lose their damping; the grapple cylinder moves both claws, but
# only the left one carries the actuator's joint. "kept" — what every trial recorded
# before the option ran, so a record without it re-simulates on it — zeroes the actuated
# joints only: the right claw's damping then held the free claws at 0.80 rad/s of their
# 0.96 rad/s flow limit (`v / (1 + band·v·d/(2F))`, the one effort turning both claws).
# "zeroed" zeroes every joint the drive moves, the right claw too.
COUPLED_CLAW_DAMPINGS = ("kept", "zeroed")
RECORDED_COUPLED_CLAW_DAMPING = "kept"


class Forwarder830:
    """The forwarder system. ``actuators="hydraulic"`` selects the valve/flow-limited
    drive (``joints`` overriding single joints' values, `sims.actuation.with_overrides`),
    ``"direct"`` (the constructor's default, what every trial recorded before the option
    ran) the motor models of eqs. 5.5/5.6; ``lean=True`` the cheaper contact model
    (sphere treads, sleeping logs; see model.py), the system ``forwarder830-v2``;
    ``held_sensor`` how the held-log sensor reads the claw contacts (`HELD_SENSORS`),
    ``hydraulic_tuning`` the hydraulic drive's PI gains (`sims.forwarder.spec.TUNINGS`)
    and ``coupled_claw_damping`` whether the right claw keeps its joint damping under the
    hydraulic drive (`COUPLED_CLAW_DAMPINGS`). For each the constructor's default is what the trials
    recorded without the option ran, a protocol's the current one
    (`sims.current_options`)."""

    def __init__(
        self,
        *,
        geometry: ForwarderGeometry | None = None,
        scenario: ForwarderScenario | None = None,
        actuators: str = RECORDED_DEFAULT,
        joints: JointOverrides | None = None,
        lean: bool = False,
        held_sensor: str = RECORDED_HELD_SENSOR,
        hydraulic_tuning: str = RECORDED_TUNING,
        coupled_claw_damping: str = RECORDED_COUPLED_CLAW_DAMPING,
    ) -> None:
        if held_sensor not in HELD_SENSORS:
            raise ValueError(f"held_sensor must be one of {HELD_SENSORS}, got {held_sensor!r}")
        if coupled_claw_damping not in COUPLED_CLAW_DAMPINGS:
            raise ValueError(
                f"coupled_claw_damping must be one of {COUPLED_CLAW_DAMPINGS}, "
                f"got {coupled_claw_damping!r}"
            )
        self.coupled_claw_damping = coupled_claw_damping
        self.held_sensor = held_sensor
        self._watch_period = held_sensor == "period"
        self.geometry = geometry or ForwarderGeometry()
        self.hydraulic = check_actuators(actuators) == "hydraulic"
        # the cheaper contact model of `sims.forwarder.model`, the system forwarder830-v2:
        # the spec carries the name the trials record
        self.lean = lean
        self.hydraulic_tuning = hydraulic_tuning
        spec = make_spec(
            self.geometry,
            hydraulic=self.hydraulic,
            tuning=hydraulic_tuning,
            name=system_name(lean=lean),
        )
        self.spec = with_overrides(spec, joints)
        self.scenario = scenario or ForwarderScenario()
        self._build()
        self.reset(seed=0)

    # --- construction ------------------------------------------------------------------
    def _build(self) -> None:
        model, self.machine_xml, self.scene_xml = build(
            self.geometry,
            self.scenario.logs,
            timestep=1.0 / self.spec.physics_rate,
            lean=self.lean,
        )
        self.model = model
        self.data = mujoco.MjData(model)
        m = model
        self._home = m.keyframe("home").id
        # The claw's sensor is the left claw; the right one follows through the coupling.
        joint_of = {n: ("claw_l" if n == "claw" else n) for n in ACTUATED}
        ids = [m.joint(joint_of[j.name]).id for j in self.spec.joints]
        self._qadr = np.array([m.jnt_qposadr[i] for i in ids])
        self._dof = np.array([m.jnt_dofadr[i] for i in ids], dtype=np.int64)
        assert [m.actuator(i).name for i in range(m.nu)] == list(self.spec.joint_names)
        self._tip = m.site("tip").id
        self._grapple_site = m.site("grapple").id
        self._grapple = m.body("grapple").id
        self._crane_base = m.body("crane_base").id
        self._rear = m.body("rear_frame").id
        self._logs = np.array([m.body(f"log{i}").id for i in range(len(self.scenario.logs))])
        self._log_qadr = np.array(
            [m.jnt_qposadr[m.joint(f"log{i}").id] for i in range(len(self.scenario.logs))],
            dtype=int,
        )
        self._log_tree = np.array([m.body_treeid[b] for b in self._logs], dtype=int)
        # linear-velocity dofs of each log's free joint (world frame, at the body origin)
        dof0 = [m.jnt_dofadr[m.joint(f"log{i}").id] for i in range(len(self.scenario.logs))]
        self._log_vdof = [int(a) for a in dof0]
        self._sites = np.array([self._tip, self._grapple_site])
        self._quat_bodies = np.append(self._logs, self._grapple)
        self._claw = self.spec.index("claw")
        lo, hi = self.geometry.claw_range
        self._claw_lo, self._claw_span = lo, hi - lo
        self._u_limit = np.array([j.u_limit for j in self.spec.joints])
        self._classify_geoms()
        if self.hydraulic:
            # The claws must squeeze at the relief effort when stalled on a log; a band
            # wider than 1 would cap that squeeze at effort_max/band. Their light
            # effective inertia (≈ 5 kg·m²) would need a band near 3 at 500 Hz, so they
            # get the armature (oil and cylinder inertia, reflected) that keeps it at
            # CLAW_BAND: they still reach full speed within a few milliseconds.
            self._claw_armature(1.0 / self.spec.physics_rate)
            # The joints' viscous damping stands for the hydraulic flow losses under the
            # direct motors (model README); the valve drive's velocity-source law is those
            # losses (effort falls with speed across its band), so counting both would
            # hold every joint below its flow-limited speed (the telescope at 68 %).
            m.dof_damping[self._dof] = 0.0
            if self.coupled_claw_damping == "zeroed":
                m.dof_damping[self._driven_dofs()] = 0.0
        self._make_drive()
        # MjData's arrays never move, so their numpy views are taken once, not per read.
        d = self.data
        self._qpos, self._qvel, self._ctrl = d.qpos, d.qvel, d.ctrl
        self._site_xpos, self._xpos, self._xquat = d.site_xpos, d.xpos, d.xquat
        self._tree_asleep = d.tree_asleep

    def _driven_dofs(self) -> np.ndarray:
        """Every dof an actuator moves: its joint's, or each joint of its tendon (the
        grapple cylinder's tendon turns both claws, `machine_mjcf`)."""
        m = self.model
        dofs = []
        for a in range(m.nu):
            kind, target = int(m.actuator_trntype[a]), int(m.actuator_trnid[a, 0])
            if kind == mujoco.mjtTrn.mjTRN_JOINT:
                dofs.append(int(m.jnt_dofadr[target]))
            elif kind == mujoco.mjtTrn.mjTRN_TENDON:
                start, count = int(m.tendon_adr[target]), int(m.tendon_num[target])
                for w in range(start, start + count):
                    assert m.wrap_type[w] == mujoco.mjtWrap.mjWRAP_JOINT
                    dofs.append(int(m.jnt_dofadr[m.wrap_objid[w]]))
            else:
                raise AssertionError(f"actuator {m.actuator(a).name} has no joint transmission")
        return np.array(dofs, dtype=int)

    def _classify_geoms(self) -> None:
        """Pair tables over geoms, so `read` classifies all contacts in one lookup.

        ``_pair_claw[a, b]``: 1 + log index for a log touching the left claw, −(1 + log)
        for the right claw, 0 otherwise. ``_pair_key[a, b]``: an id of the (mover, other)
        entity pair for a log or the grapple touching the machine or ground, −1 otherwise.
        """
        m = self.model
        names = [m.geom(i).name for i in range(m.ngeom)]
        entity = []
        for n in names:
            if n.startswith("bunk"):
                entity.append("bunk")
            elif n.startswith(("claw", "grapple", "link", "rotator")):
                entity.append("grapple")
            else:
                entity.append(n)
        self._entities = sorted(set(entity))
        k = len(self._entities)
        ent = [self._entities.index(e) for e in entity]
        # entity index of each log, so contacts of a sleeping log can be kept (see read)
        self._log_entity = np.array(
            [self._entities.index(f"log{i}") for i in range(len(self.scenario.logs))], dtype=int
        )
        log = [int(n[3:]) if n.startswith("log") and n[3:].isdigit() else -1 for n in names]
        mover = [e == "grapple" or log[i] >= 0 for i, e in enumerate(entity)]
        reported = [n.startswith(_REPORTED_PREFIXES) or n in _REPORTED_NAMES for n in names]
        side = [1 if n.startswith("claw_l") else -1 if n.startswith("claw_r") else 0 for n in names]
        claw = np.zeros((m.ngeom, m.ngeom), dtype=np.int32)
        key = np.full((m.ngeom, m.ngeom), -1, dtype=np.int32)
        for a in range(m.ngeom):
            for b in range(m.ngeom):
                if log[a] >= 0 and side[b]:
                    claw[a, b] = claw[b, a] = side[b] * (1 + log[a])
                if mover[a] and reported[b]:
                    key[a, b] = key[b, a] = ent[a] * k + ent[b]
        self._pair_claw, self._pair_key = claw, key

    def _make_drive(self) -> None:
        dt = float(self.model.opt.timestep)
        if self.hydraulic:
            self._stabilise_bands(dt)
            self.drive: MotorDrive | HydraulicDrive = HydraulicDrive(
                [j.hydraulic for j in self.spec.joints], dt
            )
        else:
            self.drive = MotorDrive([j.motor for j in self.spec.joints], dt)
            # Eq. 5.5 split as u-part × speed-part: the u-part is fixed for the period.
            self._neg_inv_w2 = -self.drive.inv_width_sq
            self._omega_opt = self.drive.omega_opt
            self._shifted = bool(np.any(self._omega_opt != 0.0))
        self._gain = np.zeros(len(self.spec.joints))
        self._buf = np.zeros(len(self.spec.joints))

    def _effective_inertia(self) -> np.ndarray:
        """Each spec joint's effective inertia in the home pose: 1 / diag(M⁻¹)."""
        m = self.model
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, self._home)
        mujoco.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        return 1.0 / np.diag(np.linalg.inv(full))[self._dof]

    def _claw_armature(self, dt: float) -> None:
        i = self._claw
        h = self.spec.joints[i].hydraulic
        assert h is not None
        needed = h.effort_max * dt / (CLAW_BAND * h.speed_limit)  # stable_band = CLAW_BAND
        extra = needed - float(self._effective_inertia()[i])
        if extra > 0:
            for name in ("claw_l", "claw_r"):
                self.model.dof_armature[self.model.joint(name).dofadr[0]] += extra

    def _stabilise_bands(self, dt: float) -> None:
        """Widen each joint's velocity-source band to `sims.motors.stable_band` for its
        effective inertia in the home pose at substep ``dt`` (the spec then says what
        runs). The home pose is the folded crane, where the booms' inertia is least."""
        joints = []
        for j, inertia in zip(self.spec.joints, self._effective_inertia(), strict=True):
            h = j.hydraulic
            assert h is not None
            band = max(h.stiffness_band, stable_band(h, float(inertia), dt))
            joints.append(
                dataclasses.replace(j, hydraulic=dataclasses.replace(h, stiffness_band=band))
            )
        self.spec = dataclasses.replace(self.spec, joints=tuple(joints))

    # --- System interface ----------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self, scenario: object | None = None, seed: int = 0) -> Observation:
        if scenario is not None:
            if not isinstance(scenario, ForwarderScenario):
                raise TypeError(f"Forwarder830 needs a ForwarderScenario, got {scenario!r}")
            rebuild = scenario.logs != self.scenario.logs
            self.scenario = scenario
            if rebuild:
                self._build()
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self._home)
        pos, quat = self.scenario.place(seed)
        # Logs are placed in the machine frame; the machine starts at the world origin.
        for k, adr in enumerate(self._log_qadr):
            d.qpos[adr : adr + 3] = pos[k]
            d.qpos[adr + 3 : adr + 7] = quat[k]
        mujoco.mj_forward(m, d)
        self._pose_now: tuple[np.ndarray, np.ndarray] | None = None  # `base_pose`'s
        self.drive.reset()
        self._u = np.zeros(len(self.spec.joints))
        self._gain[:] = 0.0
        self._period = 1.0 / self.spec.control_rate
        self._touching: set[int] = set()
        n_logs = len(self._logs)
        self._held_on: set[int] = set()  # the held-log sensor's state: logs held
        self._claw_seen: set[int] = set()  # claw contacts (`_pair_claw` codes) this period
        self._watch = False  # look at claw contacts every substep ("period" sensor)
        self._secured_t = [-math.inf] * n_logs  # last time each log was secured
        self._grapple_vel = np.zeros(6)
        return self.read()

    def actuate(self, u: np.ndarray) -> None:
        u = np.asarray(u, dtype=float)
        if u.shape != self._u.shape:
            raise ValueError(f"u must have shape {self._u.shape}, got {u.shape}")
        # np.minimum/np.maximum: np.clip's Python wrapper costs more than the arithmetic
        u = np.maximum(np.minimum(u, self._u_limit), -self._u_limit)
        self._u = u
        if not self.hydraulic:
            drive = self.drive
            # sign(u)·f_max·(1 − e^(−|u|/u_lin)), with copysign in place of sign(u)·f_max
            # (equal bit for bit; at u = 0 the bracket is exactly 0)
            decay = np.abs(u)
            np.negative(decay, out=decay)
            decay /= drive.u_lin
            np.exp(decay, out=decay)
            np.subtract(1.0, decay, out=decay)
            self._gain = np.copysign(drive.effort_max, u)
            self._gain *= decay

    def step(self, period: float, substeps: int) -> None:
        m, d = self.model, self.data
        self._pose_now = None  # the crane base moves with the machine
        dt = period / substeps
        if abs(dt - m.opt.timestep) > 1e-12:
            # A protocol chose another physics rate: follow it (the dead-time line is
            # counted in substeps, so the drive is rebuilt; its state restarts).
            m.opt.timestep = dt
            self._make_drive()
            self.actuate(self._u)
        self._period = period
        qvel, ctrl, dof, buf = self._qvel, self._ctrl, self._dof, self._buf
        watch = self._watch  # only while a log is held or touches a claw ("period")
        if self.hydraulic:
            drive = self.drive
            assert isinstance(drive, HydraulicDrive)
            # The valve line and spool run ahead for the period (they do not depend on
            # the joint speeds); per substep only the velocity-source law remains,
            # written into ctrl in place by the drive's kernel (read from its module
            # here: once compiled, that name is the compiled function, `sims.jit`).
            band, e_max, law = drive._band, drive.effort_max, motors.velocity_source
            for target in drive.advance(self._u, substeps):
                law(target, qvel, dof, band, e_max, ctrl)
                mujoco.mj_step(m, d)
                if watch:
                    self._see_claws()
            return
        gain, k = self._gain, self._neg_inv_w2
        if self._shifted:
            w_opt = self._omega_opt
            for _ in range(substeps):
                # gain · exp(−(|ω| − ω_opt)² / ω_width²): eq. 5.5 (5.6 where k = 0)
                np.take(qvel, dof, out=buf)
                np.abs(buf, out=buf)
                buf -= w_opt
                np.square(buf, out=buf)
                buf *= k
                np.exp(buf, out=buf)
                buf *= gain
                ctrl[:] = buf
                mujoco.mj_step(m, d)
                if watch:
                    self._see_claws()
            return
        for _ in range(substeps):
            # The same with ω_opt = 0 (this model's motors), written straight into ctrl:
            # the fewest numpy calls per substep, since they cost as much as a small step.
            np.take(qvel, dof, out=ctrl)
            np.square(ctrl, out=ctrl)
            np.multiply(ctrl, k, out=ctrl)
            np.exp(ctrl, out=ctrl)
            np.multiply(ctrl, gain, out=ctrl)
            mujoco.mj_step(m, d)
            if watch:
                self._see_claws()

    def read(self) -> Observation:
        d = self.data
        q = self._qpos[self._qadr]
        n = d.ncon
        if n:
            geom = d.contact.geom
            a, b = geom[:, 0], geom[:, 1]
            held = self._held(self._pair_claw[a, b])
            contacts = self._new_contacts(self._pair_key[a, b])
        else:
            held, contacts = self._held(None), self._new_contacts(None)
        opening = (float(q[self._claw]) - self._claw_lo) / self._claw_span
        # one gather each for the two sites and for the logs' + grapple's quaternions
        sites = self._site_xpos[self._sites]
        quats = self._xquat[self._quat_bodies]
        return Observation(
            t=float(d.time),
            q=q,
            qd=self._qvel[self._dof],
            tip=sites[0],
            grapple_pos=sites[1],
            grapple_quat=quats[-1],
            claw_opening=min(max(opening, 0.0), 1.0),
            log_pos=self._xpos[self._logs],
            log_quat=quats[:-1],
            held=held,
            contacts=contacts,
        )

    def scene(self) -> Scene:
        g, d, m = self.geometry, self.data, self.model
        rear_pos, rear_rot = d.xpos[self._rear], d.xmat[self._rear].reshape(3, 3)
        bt = g.bunk_top_z
        lo = np.array([g.bunk_x[-1] - 0.3, -(g.bunk_half_width - 0.12), bt])
        hi = np.array([g.gate_x - 0.06, g.bunk_half_width - 0.12, bt + g.stake_height])
        bunk = _aabb("bunk", rear_pos + rear_rot @ ((lo + hi) / 2), rear_rot, (hi - lo) / 2)
        base = d.xpos[self._crane_base]
        reach = g.gross_reach + g.D2 + 0.5
        ground = Box(name="ground", center=(base[0], base[1], 0.5), half_size=(reach, reach, 0.5))
        obstacles = []
        for k in range(m.ngeom):
            name = m.geom(k).name
            if m.geom_type[k] == mujoco.mjtGeom.mjGEOM_BOX and name.startswith(
                ("stake", "gate", "cab", "engine", "pedestal", "rear_frame", "front_frame")
            ):
                obstacles.append(
                    _aabb(name, d.geom_xpos[k], d.geom_xmat[k].reshape(3, 3), m.geom_size[k])
                )
        top = base[2] + g.L1 + g.L2 + g.D1 + 1.0
        workspace = Box(
            name="workspace",
            center=(base[0], base[1], top / 2),
            half_size=(reach, reach, top / 2),
        )
        base_rot = d.xmat[self._crane_base].reshape(3, 3)
        slew = SlewColumn(
            center=(float(base[0]), float(base[1])),
            radius=g.swing_radius,
            joint="slew",
            lower=g.slew_range[0],
            upper=g.slew_range[1],
            heading=math.atan2(base_rot[1, 0], base_rot[0, 0]),
        )
        return Scene(
            regions=(bunk, ground),
            obstacles=tuple(obstacles),
            workspace=workspace,
            log_length=tuple(s.length for s in self.scenario.logs),
            log_radius=tuple(s.radius for s in self.scenario.logs),
            slew=slew,
        )

    def base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation matrix of the fig. 4.4 frame (``crane_base``):
        copies of MuJoCo's, made once between two steps and shared by every call until
        the next (the crane's IK asks two or three times a control period), so not to
        be written."""
        pose = self._pose_now
        if pose is None:
            d = self.data
            i = self._crane_base
            pose = self._pose_now = (d.xpos[i].copy(), d.xmat[i].reshape(3, 3).copy())
        return pose

    def engine(self) -> MujocoEngine:
        return MujocoEngine(model=self.model, data=self.data)

    # --- internals ---------------------------------------------------------------------

    def _held(self, claw: np.ndarray | None) -> tuple[int, ...]:
        """Logs the grapple holds (``claw`` from `_pair_claw`, None without contacts).

        The rule with hysteresis of `HELD_GRASP_SPEED` etc.: only the logs touching a
        claw now are looked at (one velocity each); the state (``_held_on``,
        ``_secured_t``) is reset by `reset`.
        """
        on = self._held_on
        touched: set[int] = set()
        left: set[int] = set()
        right: set[int] = set()
        if claw is not None:
            left = set(claw[claw > 0].tolist())
            if left or on:
                right = set((-claw[claw < 0]).tolist())
                touched = left | right
        seen = self._claw_seen
        if self._watch_period:
            # claw contacts made between the reads count toward keeping a log secured
            touched |= {abs(k) for k in seen}
            seen.clear()
            self._watch = bool(touched or on)  # look at the substeps of the next period
        if not touched and not on:
            return ()
        t = float(self.data.time)
        if touched:
            secured_t, both = self._secured_t, left & right
            # only squeezing claws take a log into the grip ("period" sensor; closing is
            # the claw's negative direction)
            claw_i = self._claw
            grasping = not self._watch_period or (
                float(self._ctrl[claw_i]) <= -HELD_SQUEEZE * float(self.drive.effort_max[claw_i])
            )
            for k in touched:
                i = k - 1
                rel = self._speed_to_grapple(i)
                if k in both or rel < HELD_KEEP_SPEED:
                    secured_t[i] = t
                if grasping and k in both and rel < HELD_GRASP_SPEED:
                    on.add(i)
        if on:
            # released once not secured for the grace time (half a physics step's slack)
            limit = t - HELD_GRACE + 0.5 * float(self.model.opt.timestep)
            on.difference_update([i for i in on if self._secured_t[i] <= limit])
        return tuple(sorted(on))

    def _see_claws(self) -> None:
        """Note this substep's log–claw contacts for the next `read` ("period" sensor)."""
        d = self.data
        if d.ncon:
            geom = d.contact.geom
            codes = self._pair_claw[geom[:, 0], geom[:, 1]]
            if codes.any():
                self._claw_seen.update(codes[codes != 0].tolist())

    def _speed_to_grapple(self, log: int) -> float:
        """A log's speed (m/s) relative to the grapple's rigid motion at its centre."""
        vel = self._grapple_vel
        mujoco.mj_objectVelocity(
            self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, self._grapple, vel, 0
        )
        wx, wy, wz, vx, vy, vz = vel.tolist()
        gx, gy, gz = self._xpos[self._grapple].tolist()
        px, py, pz = self._xpos[self._logs[log]].tolist()
        a = self._log_vdof[log]
        lx, ly, lz = self._qvel[a : a + 3].tolist()
        rx, ry, rz = px - gx, py - gy, pz - gz
        # log velocity − (v + ω × r)
        dx = lx - vx - (wy * rz - wz * ry)
        dy = ly - vy - (wz * rx - wx * rz)
        dz = lz - vz - (wx * ry - wy * rx)
        return math.sqrt(dx * dx + dy * dy + dz * dz)

    def _new_contacts(self, keys: np.ndarray | None) -> tuple[Contact, ...]:
        """Contacts of a log or the grapple with the machine or ground, new since last read.

        The impulse is estimated as the pair's summed normal force now × the control
        period: the push the contact delivers if sustained over the period. Forces are
        only computed for new pairs (a log lying on the ground is not news).
        """
        touching = set() if keys is None else set(keys.tolist())
        touching.discard(-1)
        gone = self._touching - touching
        if gone:
            # A sleeping log's contacts leave d.contact while it lies still; it is still
            # touching, and waking it must not report the ground contact as news.
            asleep = self._log_entity[self._tree_asleep[self._log_tree] >= 0]
            if asleep.size:
                k = len(self._entities)
                keep = set(asleep.tolist())
                touching |= {key for key in gone if key // k in keep}
        new = touching - self._touching
        self._touching = touching
        if not new:
            return ()
        d, m = self.data, self.model
        force = np.zeros(6)
        total: dict[int, float] = {}
        for i, key in enumerate(keys.tolist()):
            if key in new:
                mujoco.mj_contactForce(m, d, i, force)
                total[key] = total.get(key, 0.0) + abs(force[0])
        k = len(self._entities)
        return tuple(
            Contact(
                t=float(d.time),
                a=self._entities[key // k],
                b=self._entities[key % k],
                impulse=f * self._period,
            )
            for key, f in sorted(total.items())
        )


def _aabb(name: str, centre: np.ndarray, rot: np.ndarray, half: np.ndarray) -> Box:
    """Axis-aligned box around an oriented box."""
    ext = np.abs(rot) @ np.asarray(half, dtype=float)
    return Box(
        name=name,
        center=tuple(float(x) for x in centre),
        half_size=tuple(float(x) for x in ext),
    )
