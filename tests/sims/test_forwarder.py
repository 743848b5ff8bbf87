"""forwarder830-v1 (and v2, its lean contact model): the model, the System contract,
motors, tip control and a full cycle.

Issue 21's condition for v2 is that the crane and log physics do not change for a study:
the tip-control (IK), grasp-and-bunk-placement and roll-stop tests run unchanged on both.

Everything runs in simulated time through the real PIDs (`velocity_controller`) and
motor models; nothing here reads a wall clock.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import sims
from atvs_study.control.tip import make_kinematics
from atvs_study.loop import velocity_controller
from sims.base import System
from sims.forwarder import Forwarder830, ForwarderGeometry, ForwarderScenario
from sims.forwarder.machine_mjcf import WHEELS
from sims.forwarder.model import DEFAULT_LOGS, MACHINE_FILE, MODEL_DIR, SCENE_FILE, build
from sims.motors import MotorDrive
from tests.sims.checker import (
    check_system,
    random_control,
)

# Both drives: the direct motor models of eqs. 5.5/5.6 and the valve drive, which a
# protocol selects with [system] actuators (the forwarder's default is hydraulic).
ACTUATORS = ["direct", "hydraulic"]
# What a protocol builds the forwarder with today besides (the held sensor, the hydraulic
# PI tuning); the constructor's defaults are what the trials recorded without them ran.
TODAY = sims.current_options("forwarder830-v1")
# The forwarder on its two contact models (`sims.forwarder.model`: v2 is the lean one).
SYSTEMS = ["forwarder830-v1", "forwarder830-v2"]


def make() -> System:
    return sims.make("forwarder830-v1")


# --- the model ---------------------------------------------------------------------------


def test_model_files_are_generated_from_the_geometry() -> None:
    _, machine, scene = build(ForwarderGeometry(), DEFAULT_LOGS)
    assert (MODEL_DIR / MACHINE_FILE).read_text() == machine
    assert (MODEL_DIR / SCENE_FILE).read_text() == scene
    assert (MODEL_DIR / "README.md").exists()


def test_model_names_and_size() -> None:
    s = Forwarder830()
    m = s.model
    for name in ("slew", "boom", "arm", "telescope", "rotator", "claw_l", "claw_r", "steer"):
        m.joint(name)
    for name in ("crane_base", "rear_frame", "front_frame", "grapple"):
        m.body(name)
    m.site("tip")
    assert m.keyframe("home").name == "home"
    machine_bodies = m.nbody - 1 - len(s.scenario.logs)
    assert 22 <= machine_bodies <= 28  # "about 25" (thesis §5.2.3)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # Motor actuators only: gear 1, no position/velocity servo terms.
    assert np.all(m.actuator_gainprm[:, 0] == 1.0)
    assert np.all(m.actuator_biasprm == 0.0)
    assert np.all(m.actuator_gear[:, 0] == 1.0)
    assert tuple(m.actuator(i).name for i in range(m.nu)) == s.spec.joint_names
    assert s.spec.joint_names[:7] == (
        "slew",
        "boom",
        "arm",
        "telescope",
        "rotator",
        "claw",
        "steer",
    )
    g = s.geometry
    assert 8.0 <= g.gross_reach <= 10.0


@pytest.mark.slow  # 60 s of random control
def test_random_control_60_s_no_warnings_nans_or_blowup() -> None:
    s = Forwarder830()
    s.reset(seed=4)
    m, d = s.model, s.data
    worst_energy = 0.0
    mass_v = np.zeros(m.nv)
    for k, _ in enumerate(random_control(s, 60.0, seed=21)):
        assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
        if k % 50 == 0:
            mujoco.mj_mulM(m, d, mass_v, d.qvel)
            worst_energy = max(worst_energy, 0.5 * float(d.qvel @ mass_v))
    assert [w.number for w in d.warning] == [0] * len(d.warning)
    # 13 t driving at a few m/s and a swinging crane: tens of kJ, never MJ.
    assert worst_energy < 5e5
    assert s.time == pytest.approx(60.0)


@pytest.mark.slow  # the checker's 60 s random-control run
@pytest.mark.parametrize("actuators", ACTUATORS)
def test_system_checker(actuators) -> None:
    check_system(lambda: sims.make("forwarder830-v1", actuators=actuators, **TODAY))


def test_v2_is_v1_with_other_contacts_and_the_same_crane_and_logs() -> None:
    # issue 21: the cheaper contact model may not change the crane or the logs. Compiled
    # side by side, every body, joint and actuator is the same; of the geoms only the
    # wheels' contact bits (the treads take the ground) and the machine's supports'
    # rolling friction differ, and the treads are the only new ones.
    a, b = sims.make("forwarder830-v1").model, sims.make("forwarder830-v2").model
    for field in ("body_mass", "body_inertia", "body_pos", "body_quat", "body_ipos",
                  "jnt_type", "jnt_range", "jnt_axis", "dof_damping", "dof_armature",
                  "dof_frictionloss", "actuator_gear", "tendon_num"):  # fmt: skip
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    names_a = [a.geom(i).name for i in range(a.ngeom)]
    names_b = [b.geom(i).name for i in range(b.ngeom)]
    kept = [j for j, n in enumerate(names_b) if not n.startswith("tread_")]
    assert {n for n in names_b if n.startswith("tread_")} == {f"tread_{w[6:]}" for w in WHEELS}
    assert [names_b[j] for j in kept] == names_a  # the rest in the same order
    fields = ("geom_type", "geom_size", "geom_pos", "geom_quat", "geom_contype",
              "geom_conaffinity", "geom_condim", "geom_friction", "geom_solref",
              "geom_solimp", "geom_priority", "geom_bodyid")  # fmt: skip
    changed = {}
    for i, (name, j) in enumerate(zip(names_a, kept, strict=True)):
        diff = {f for f in fields if not np.array_equal(getattr(a, f)[i], getattr(b, f)[j])}
        if diff:
            changed[name or f"#{i}"] = diff
    machine = {n for n, d in changed.items() if d == {"geom_condim", "geom_friction"}}
    assert {n for n, d in changed.items() if d == {"geom_contype", "geom_conaffinity"}} == set(
        WHEELS
    )
    assert set(changed) == set(WHEELS) | machine
    # nothing of the crane, the grapple or the logs is among them
    bodies = {a.body(a.geom_bodyid[names_a.index(n)]).name for n in machine}
    assert bodies == {"rear_frame", "front_frame"}, bodies
    assert not a.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP
    assert b.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP


# --- motors -------------------------------------------------------------------------------


def test_substep_efforts_equal_the_motor_model() -> None:
    s = Forwarder830()
    drive = MotorDrive([j.motor for j in s.spec.joints], s.model.opt.timestep)
    u = np.linspace(-1.0, 1.0, len(s.spec.joints))
    s.actuate(u)
    for _ in range(3):
        speed = s.data.qvel[s._dof].copy()
        s.step(s.model.opt.timestep, 1)
        np.testing.assert_allclose(s.data.ctrl, drive.effort(u, speed), rtol=1e-12, atol=1e-9)


def test_hydraulic_variant_tracks_speed() -> None:
    s = Forwarder830(actuators="hydraulic", **TODAY)
    assert all(j.hydraulic is not None for j in s.spec.joints)
    boom = s.spec.index("boom")
    speeds = _run_joint(s, boom, 0.2, 3.5)  # from 0.6 rad: clear of the 1.35 rad limit
    assert np.mean(speeds[-100:, boom]) == pytest.approx(0.2, rel=0.05)


def _run_joint(s: Forwarder830, joint: int, speed: float, seconds: float):
    pid = velocity_controller(s.spec, 1 / s.spec.control_rate)
    ref = np.zeros(len(s.spec.joints))
    ref[joint] = speed
    speeds = []
    for _ in range(round(seconds * s.spec.control_rate)):
        obs = s.read()
        speeds.append(obs.qd)
        s.actuate(pid.update(ref, obs.qd))
        s.step(1 / s.spec.control_rate, round(s.spec.physics_rate / s.spec.control_rate))
    return np.array(speeds)


def _free_claw_speeds(s: Forwarder830) -> np.ndarray:
    """Both claws' mean speed (rad/s; rows close, open; columns left, right) under a full
    valve, the grapple hanging at home clear of the logs and every other valve shut."""
    s.reset(seed=0)
    m, claw = s.model, s.spec.index("claw")
    dofs = [m.joint(n).dofadr[0] for n in ("claw_l", "claw_r")]
    per = round(s.spec.physics_rate / s.spec.control_rate)
    rows = []
    # from the home opening 0.8 rad closing, then from near the closed end opening: the
    # window (0.4–1.0 s after the valve opens) is past the dead time and spool lag and
    # clear of the range ends at either stroke's speed
    for sign, seconds in ((-1.0, 1.2), (1.0, 1.0)):
        u = np.zeros(len(s.spec.joints))
        u[claw] = sign * s.spec.joints[claw].u_limit
        speeds = []
        for _ in range(round(seconds * s.spec.control_rate)):
            s.actuate(u)
            s.step(1 / s.spec.control_rate, per)
            speeds.append(s.data.qvel[dofs] * sign)
        rows.append(np.mean(speeds[40:100], axis=0))
    return np.array(rows)


def test_free_hydraulic_claws_move_at_their_flow_limit() -> None:
    # The valve drive's law is the flow losses, so no joint the grapple cylinder moves
    # keeps its viscous damping: the free claws open and close at the flow limit, both
    # of them (the right claw follows the actuated left one through the coupling)
    s = Forwarder830(actuators="hydraulic", **TODAY)
    limit = s.spec.joints[s.spec.index("claw")].hydraulic.speed_limit
    np.testing.assert_allclose(_free_claw_speeds(s), limit, rtol=0.02)


def test_the_recorded_hydraulic_claws_keep_the_right_claws_damping() -> None:
    # Every trial before the option ran with the right claw's damping d kept: one effort
    # F·(v − ω)/(band·v) turns each claw, their sum balances d·ω, so the free claws run
    # at v / (1 + band·v·d/(2F)), 0.83 of the flow limit (and re-simulate on it)
    s = Forwarder830(actuators="hydraulic", **{**TODAY, "coupled_claw_damping": "kept"})
    h = s.spec.joints[s.spec.index("claw")].hydraulic
    d = s.geometry.claw_damping
    assert s.model.dof_damping[s.model.joint("claw_r").dofadr[0]] == d
    expected = h.speed_limit / (1 + h.stiffness_band * h.speed_limit * d / (2 * h.effort_max))
    np.testing.assert_allclose(_free_claw_speeds(s), expected, rtol=0.02)
    assert Forwarder830.__init__.__kwdefaults__["coupled_claw_damping"] == "kept"


def test_the_direct_motors_keep_both_claws_damping() -> None:
    # Under the direct motors the joint damping is part of the motor model (the joint
    # losses of `ForwarderGeometry`), the same on both claws: the option leaves it
    s = Forwarder830(actuators="direct", **{**TODAY, "coupled_claw_damping": "zeroed"})
    damping = [s.model.dof_damping[s.model.joint(n).dofadr[0]] for n in ("claw_l", "claw_r")]
    assert damping == [s.geometry.claw_damping] * 2


# --- observation, scene, scenario -----------------------------------------------------------


def test_observation_scene_and_contacts() -> None:
    s = Forwarder830()
    obs = s.reset(seed=2)
    assert obs.claw_opening == pytest.approx((0.8 - (-0.45)) / 1.75)
    np.testing.assert_array_equal(obs.tip, s.data.site("tip").xpos)
    scene = s.scene()
    assert {r.name for r in scene.regions} == {"bunk", "ground"}
    assert {"stake_0", "gate", "cab"} <= {o.name for o in scene.obstacles}
    assert scene.workspace.contains(obs.tip)
    assert scene.log_radius == tuple(x.radius for x in s.scenario.logs)
    # Logs start just above the ground: their touch-down is reported once, per log.
    events = []
    for _ in range(30):
        s.step(0.01, 5)
        events += s.read().contacts
    landed = {(c.a, c.b) for c in events}
    assert {(f"log{i}", "ground") for i in range(len(s.scenario.logs))} <= landed
    assert len(events) == len(landed)
    assert all(c.impulse > 0 for c in events)


def test_scenario_is_seeded_and_clear_of_the_machine() -> None:
    sc = ForwarderScenario()
    a, qa = sc.place(5)
    b, qb = sc.place(5)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(qa, qb)
    assert not np.array_equal(a, sc.place(6)[0])
    for seed in range(20):
        pos, _ = sc.place(seed)
        assert np.all(np.abs(pos[:, 1]) > sc.clear_y)
        rho = np.hypot(pos[:, 0], pos[:, 1])
        assert np.all((rho >= sc.reach[0]) & (rho <= sc.reach[1]))
    with pytest.raises(ValueError, match="reach"):
        ForwarderScenario(reach=(5.0, 4.0))


@pytest.mark.parametrize("actuators", ACTUATORS)
def test_determinism_through_the_control_loop(actuators) -> None:
    def run() -> tuple[np.ndarray, np.ndarray]:
        s = Forwarder830(actuators=actuators, **TODAY)
        s.reset(seed=9)
        kin = make_kinematics(s)
        pid = velocity_controller(s.spec, 0.01)
        for k in range(200):
            obs = s.read()
            ref = np.zeros(len(s.spec.joints))
            ref[kin.joints] = kin.joint_velocities(obs.q[kin.joints], [0.3, -0.2, 0.1])
            ref[s.spec.index("rotator")] = math.sin(0.05 * k)
            s.actuate(pid.update(ref, obs.qd))
            s.step(0.01, 5)
        return s.data.qpos.copy(), s.data.qvel.copy()

    qa, va = run()
    qb, vb = run()
    np.testing.assert_array_equal(qa, qb)
    np.testing.assert_array_equal(va, vb)


# --- boom-tip control --------------------------------------------------------------------------


class Driver:
    """Boom-tip P-control through IK, PIDs and motors; rotator by yaw; claws by speed."""

    def __init__(self, system: Forwarder830) -> None:
        self.s = system
        self.kin = make_kinematics(system)
        self.pid = velocity_controller(system.spec, 1 / system.spec.control_rate)
        self.rot = system.spec.index("rotator")
        self.claw = system.spec.index("claw")
        self.period = 1 / system.spec.control_rate
        self.sub = round(system.spec.physics_rate / system.spec.control_rate)
        self.held_seen: set[int] = set()
        self.grasps = self.releases = 0  # held on→off transitions over all reads
        self._held = set(system.read().held)

    def run(self, seconds, *, target=None, velocity=None, yaw=None, claw=0.0, vmax=0.6):
        obs = self.s.read()
        for _ in range(round(seconds / self.period)):
            ref = np.zeros(len(self.s.spec.joints))
            v = None
            if target is not None:
                v = 1.2 * (np.asarray(target) - obs.tip)
                v *= min(1.0, vmax / max(np.linalg.norm(v), 1e-12))
            elif velocity is not None:
                v = np.asarray(velocity, dtype=float)
            if v is not None:
                ref[self.kin.joints] = self.kin.joint_velocities(obs.q[self.kin.joints], v)
            if yaw is not None:
                err = _half_turn(yaw - _yaw(obs.grapple_quat))
                ref[self.rot] = np.clip(3.0 * err, -1.5, 1.5)
            ref[self.claw] = claw
            self.s.actuate(self.pid.update(ref, obs.qd))
            self.s.step(self.period, self.sub)
            obs = self.s.read()
            self.held_seen.update(obs.held)
            held = set(obs.held)
            self.grasps += len(held - self._held)
            self.releases += len(self._held - held)
            self._held = held
        return obs

    def goto(self, target, *, settle=2.0, vmax=0.7, **kw):
        """Along an arc about the slewing axis (a straight chord may pass the column)."""
        p0 = self.s.read().tip
        r0, a0 = math.hypot(p0[0], p0[1]), math.atan2(p0[1], p0[0])
        r1, a1 = math.hypot(target[0], target[1]), math.atan2(target[1], target[0])
        da = (a1 - a0 + math.pi) % (2 * math.pi) - math.pi
        if abs(a0 + da) > math.radians(185):
            da -= math.copysign(2 * math.pi, da)  # go round the other way, inside the limit
        length = math.hypot(abs(da) * max(r0, r1), r1 - r0, target[2] - p0[2])
        n = max(int(length / vmax / 0.1), 1)
        for k in range(1, n + 1):
            f = k / n
            a, r, z = a0 + da * f, r0 + (r1 - r0) * f, p0[2] + (target[2] - p0[2]) * f
            self.run(length / vmax / n, target=[r * math.cos(a), r * math.sin(a), z], **kw)
        return self.run(settle, target=target, vmax=vmax, **kw)


def _yaw(quat: np.ndarray) -> float:
    w, x, y, z = quat
    return math.atan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z))


def _half_turn(a: float) -> float:
    """The grapple and a log are symmetric under a half turn: wrap to (−π/2, π/2]."""
    return (a + math.pi / 2) % math.pi - math.pi / 2


@pytest.mark.parametrize("name", SYSTEMS)
@pytest.mark.parametrize("actuators", ACTUATORS)
@pytest.mark.parametrize("direction", [(1.0, 0.0, 0.0), (0.6, 0.6, -0.3), (0.0, 0.0, 1.0)])
def test_straight_line_tip_motion(direction, actuators, name) -> None:
    s = sims.make(name, actuators=actuators, **TODAY)
    s.reset(seed=0)
    drv = Driver(s)
    drv.run(1.0)  # hold still first: the PIDs take the load
    u = np.asarray(direction) / np.linalg.norm(direction)
    swing = s.model.joint("swing").dofadr[0]
    sway = s.model.joint("sway").dofadr[0]
    tips, swings = [], []
    for _ in range(400):  # 4 s at 0.5 m/s
        obs = drv.run(0.01, velocity=0.5 * u)
        tips.append(obs.tip)
        swings.append(math.hypot(s.data.qvel[swing], s.data.qvel[sway]))
    tips = np.array(tips)
    rel = tips - tips[0]
    along = rel @ u
    deviation = np.linalg.norm(rel - np.outer(along, u), axis=1)
    speed = np.diff(tips, axis=0) @ u / 0.01
    steady = speed[100:]  # after the first second
    assert np.max(np.abs(steady - 0.5)) <= 0.05 * 0.5
    assert deviation.max() <= 0.05
    assert max(swings) > 0.02  # the grapple swings freely on its hinges


def test_grapple_sway_frequency() -> None:
    s = Forwarder830()
    s.reset(seed=0)
    drv = Driver(s)
    drv.run(1.0)
    s.data.qvel[s.model.joint("swing").dofadr[0]] = 0.3  # a push
    adr = s.model.joint("swing").qposadr[0]
    angle = []
    for _ in range(300):
        drv.run(0.01)
        angle.append(s.data.qpos[adr])
    a = np.array(angle) - np.mean(angle[-100:])
    ups = np.flatnonzero((a[:-1] < 0) & (a[1:] >= 0))
    omega = 2 * math.pi / (np.mean(np.diff(ups)) * 0.01)
    assert 2.5 <= omega <= 3.0


@pytest.mark.parametrize(
    ("name", "actuators", "options"),
    [
        ("forwarder830-v1", "direct", TODAY),
        ("forwarder830-v2", "direct", TODAY),
        ("forwarder830-v1", "hydraulic", TODAY),
        ("forwarder830-v2", "hydraulic", TODAY),
        pytest.param(
            "forwarder830-v2",
            "hydraulic",
            {},
            # What every trial before the current options recorded (and re-simulates on):
            # the "instant" held sensor. With the lean contact model the hydraulic claws
            # scooping the log touch it only between the once-a-period samples for 50 ms,
            # and the log falling out of the opening claws brushes both at once — 3
            # grasps, 3 releases for one carry.
            marks=pytest.mark.xfail(strict=True, reason="the recorded sensor flickers"),
        ),
    ],
    ids=["v1-direct", "v2-direct", "v1-hydraulic", "v2-hydraulic", "recorded"],
)
def test_grasp_lift_slew_release_puts_a_log_on_the_bunk(name, actuators, options) -> None:
    s = sims.make(name, actuators=actuators, **options)
    obs = s.reset(seed=0)
    drv = Driver(s)
    i = int(np.argmin(np.hypot(obs.log_pos[:, 0], obs.log_pos[:, 1])))
    log, log_yaw = obs.log_pos[i].copy(), _yaw(obs.log_quat[i])
    drop = obs.tip[2] - obs.grapple_pos[2]  # tip to grasp centre, hanging plumb
    drv.goto(log + np.array([0, 0, drop + 1.0]), yaw=log_yaw, claw=0.8)  # above it, claws open
    drv.run(4.0, target=log + np.array([0, 0, drop + 0.17]), yaw=log_yaw, claw=0.8, vmax=0.3)
    drv.run(3.0, target=log + np.array([0, 0, drop + 0.17]), claw=-0.8)  # close
    obs = drv.run(
        4.0, target=log + np.array([0, 0, 5.2]), yaw=0.0, claw=-0.3
    )  # lift, keep squeezing
    assert obs.held == (i,) and obs.log_pos[i][2] > 2.0
    bunk = s.scene().region("bunk")
    above = np.array([bunk.center[0], bunk.center[1], 5.2])
    obs = drv.goto(above, yaw=0.0, claw=-0.3, settle=3.0)  # slew round, log along the bunk
    assert obs.held == (i,)
    hang = obs.tip[2] - obs.log_pos[i][2]
    floor = bunk.center[2] - bunk.half_size[2] + s.scenario.logs[i].radius
    obs = drv.run(4.0, target=[above[0], above[1], floor + 0.25 + hang], yaw=0.0, claw=-0.3)
    obs = drv.run(2.5, target=obs.tip, claw=0.8)  # release
    obs = drv.run(3.0, target=obs.tip + np.array([0, 0, 1.0]))
    assert obs.held == ()
    assert bunk.contains(obs.log_pos[i])
    assert np.linalg.norm(s.data.qvel[-6 * len(s.scenario.logs) :]) < 0.05  # at rest
    assert [w.number for w in s.data.warning] == [0] * len(s.data.warning)
    # the held sensor does not flicker while the claws squeeze the log: one carry is
    # one grasp and one release (the monitor's grasp counts rest on it)
    assert (drv.grasps, drv.releases) == (1, 1)


@pytest.mark.parametrize("name", SYSTEMS)
def test_a_log_set_rolling_on_the_ground_comes_to_rest(name) -> None:
    # From the dry runs: a log the grapple nudged on the ground rolled on at constant speed
    # (30–114 m, far out of reach) — without rolling friction nothing slows a rolling log.
    # Pushed across its axis at 1 m/s it must stop within a metre or so, as on forest soil.
    system = sims.make(name)
    system.reset(seed=0)
    m, d = system.model, system.data
    for _ in range(250):  # settle on the ground
        mujoco.mj_step(m, d)
    adr, body = system._log_vdof[0], system._logs[0]
    axis = d.xmat[body].reshape(3, 3)[:, 0]
    across = np.cross([0.0, 0.0, 1.0], axis)
    across /= np.linalg.norm(across)
    d.qvel[adr : adr + 3] = across  # 1 m/s, sideways
    start = d.xpos[body].copy()
    for _ in range(round(5.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    travelled = float(np.linalg.norm((d.xpos[body] - start)[:2]))
    assert 0.05 < travelled < 1.0, travelled
    assert np.linalg.norm(d.qvel[adr : adr + 3]) < 0.01


def test_the_claw_sweep_is_the_lowest_reach_of_the_closing_claws():
    # the model itself: every claw geom's lowest corner below the grasp-centre site, with
    # both claws set through their range (forward kinematics of the MuJoCo model)
    system = sims.make("forwarder830-v1")
    m, d = system.model, system.data
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "grapple")
    joints = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in ("claw_l", "claw_r")]
    geoms = [
        g
        for g in range(m.ngeom)
        if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith("claw_")
    ]
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    lo, hi = m.jnt_range[joints[0]]
    lowest = 0.0
    for a in np.linspace(lo, hi, 60):
        for j in joints:
            d.qpos[m.jnt_qposadr[j]] = a
        mujoco.mj_kinematics(m, d)
        for g in geoms:
            corners = d.geom_xpos[g] + (signs * m.geom_size[g]) @ d.geom_xmat[g].reshape(3, 3).T
            lowest = max(lowest, float(d.site_xpos[site][2] - corners[:, 2].min()))
    # the declared sweep is the claw's arc swung straight down: within the boxes' corners
    assert system.spec.grapple.claw_sweep == pytest.approx(lowest, abs=0.01)
    assert lowest > 0.3  # well below the 0.13–0.16 m radius of a log's axis


def test_the_base_pose_is_mujocos_after_every_step_and_reset() -> None:
    # `base_pose` is made once between two steps and shared: it must be MuJoCo's pose of
    # crane_base now, after each step and each reset, never one from before
    fw = Forwarder830()
    body = fw.model.body("crane_base").id
    rng = np.random.default_rng(35)

    def mujocos() -> tuple[bytes, bytes]:
        return fw.data.xpos[body].tobytes(), fw.data.xmat[body].reshape(3, 3).tobytes()

    for k in range(40):
        if k % 13 == 0:
            fw.reset(seed=k)
        pos, rot = fw.base_pose()
        assert (pos.tobytes(), rot.tobytes()) == mujocos()
        assert fw.base_pose()[0] is pos  # shared until the next step
        fw.actuate(rng.uniform(-1.0, 1.0, len(fw.spec.joints)))
        fw.step(0.01, 5)
    moved = fw.base_pose()
    assert (moved[0].tobytes(), moved[1].tobytes()) == mujocos()
