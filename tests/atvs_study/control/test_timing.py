"""Timing paths to the machine's limits, and the lower bound of a move.

References: the closed-form jerk-limited rest-to-rest time, a numerically integrated
pendulum, finite differences of the sampled trajectory, the actuators' own parameters.
"""

import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from atvs_study.control.braking import (
    _cube,
    _interp,
    _least_room,
    _maximum,
    brake_to,
    stop_distance,
)
from atvs_study.control.path_caps import _speed_cap, derivatives
from atvs_study.control.planner import Carried, Planner
from atvs_study.control.timing import (
    MotionLimits,
    PathTiming,
    actuator_lag,
    generator_time,
    joint_path,
    latest_stop_speed,
    lower_bound,
    motion_limits,
    path_lower_bound,
    rest_to_rest_time,
    smoothed,
    swing_period,
    time_path,
)
from atvs_study.control.tip import make_kinematics
from sims import jit as sims_jit
from sims.base import JointKind, JointRole, JointSpec, PidGains
from sims.motors import HydraulicParams, LinearMotorParams
from tests.atvs_study.modes_support import SYSTEMS, make_system

DT = 0.01


def limits(v, a, j):
    return MotionLimits(velocity=np.array(v), acceleration=np.array(a), jerk=np.array(j))


@pytest.mark.parametrize(
    ("d", "v", "a", "j"),
    [(4.3, 1.5, 0.8, 0.35), (4.3, 1.5, 0.8, 5.0), (0.1, 1.0, 1.0, 1.0), (10.0, 1.0, 0.5, 2.0)],
)
def test_lower_bound_of_one_joint_is_the_closed_form_rest_to_rest_time(d, v, a, j):
    got = lower_bound(np.zeros(1), np.array([d]), limits([v], [a], [j]))
    assert got == pytest.approx(rest_to_rest_time(d, v, a, j), rel=1e-9)


def test_lower_bound_of_several_joints_is_the_slowest_joints_time():
    q1 = np.array([2.0, -0.5, 0.3])
    lim = limits([0.76, 0.3, 0.5], [2.0, 1.0, 3.0], [8.0, 4.0, 20.0])
    each = [rest_to_rest_time(q1[i], *(x[i] for x in (lim.velocity, lim.acceleration, lim.jerk)))
            for i in range(3)]  # fmt: skip
    assert lower_bound(np.zeros(3), q1, lim) == pytest.approx(max(each), rel=1e-9)
    assert lower_bound(q1, q1, lim) == 0.0


def joint(gains=(2.0, 4.0), hydraulic=None):
    return JointSpec(
        name="j",
        kind=JointKind.PRISMATIC,
        role=JointRole.TIP,
        lower=0.0,
        upper=1.0,
        speed_limit=0.6,
        u_limit=1.0,
        motor=LinearMotorParams(f_max=1.0, u_lin=0.25),
        gains=PidGains(kp=gains[0], ki=gains[1]),
        hydraulic=hydraulic,
    )


def test_limits_come_from_the_actuator_the_joint_declares():
    direct = motion_limits([joint(gains=(0.6, 12.0))])  # τ = kp/ki = 0.05 s
    np.testing.assert_allclose(direct.velocity, [0.6])
    np.testing.assert_allclose(direct.acceleration, [0.6 / 0.05])
    np.testing.assert_allclose(direct.jerk, [0.6 / 0.05**2])
    h = HydraulicParams(dead_time=0.06, valve_lag=0.09, speed_limit=0.7, effort_max=1.0, u_max=1.0)
    hyd = motion_limits([joint(hydraulic=h)])  # τ = dead time + valve lag = 0.15 s
    np.testing.assert_allclose(hyd.acceleration, [0.6 / 0.15])
    np.testing.assert_allclose(hyd.jerk, [0.6 / 0.15**2])


def test_the_actuator_lag_is_the_hydraulic_drives_dead_time_and_spool_lag():
    assert actuator_lag(joint(gains=(0.6, 12.0))) == 0.0  # the direct motors: none
    h = HydraulicParams(dead_time=0.06, valve_lag=0.09, speed_limit=0.7, effort_max=1.0, u_max=1.0)
    assert actuator_lag(joint(hydraulic=h)) == pytest.approx(0.15)


def test_the_led_speed_is_the_same_plans_speed_that_much_later():
    """`PathTiming.step_lead`: the first three values are `step`'s, the fourth the speed
    the same ruckig plan has ``lead`` seconds after the period — what `step` gives for a
    period ``lead`` longer (the plan depends on the state, not on the period)."""
    s = np.linspace(0.0, 4.0, 21)
    timing = time_path(
        s, s[:, None], limits([5.0], [50.0], [1e4]), tip_speed=1.5, tip_accel=0.8,
        swing=2.0, tip=np.column_stack([s, 0 * s, 0 * s]),
    )  # fmt: skip
    state = (0.0, 0.0, 0.0)
    for _ in range(round(generator_time(timing, DT) / DT)):
        led = timing.step_lead(*state, DT, 0.15)
        assert led[:3] == timing.step(*state, DT)
        assert timing.step_lead(*state, DT, 0.0)[3] == led[1]  # no lead: the speed now
        assert led[3] == pytest.approx(timing.step(*state, DT + 0.15)[1], abs=1e-9)
        state = led[:3]


def test_swing_period_is_the_pendulums():
    hang = 1.3
    th, w, t, crossings = 0.02, 0.0, 0.0, []
    h = 1e-4
    while len(crossings) < 3:  # semi-implicit Euler on θ'' = −g/ℓ·sin θ
        w -= 9.81 / hang * math.sin(th) * h
        prev, th = th, th + w * h
        t += h
        if prev > 0 >= th or prev < 0 <= th:
            crossings.append(t)
    assert crossings[2] - crossings[0] == pytest.approx(swing_period(hang), rel=1e-3)


def run_generator(timing, dt=DT):
    """The generator on its own: progress, speed, acceleration every period."""
    out = [(0.0, 0.0, 0.0)]
    for _ in range(round(120 / dt)):
        out.append(timing.step(*out[-1], dt))
        if out[-1][0] >= timing.total - 1e-9 and abs(out[-1][1]) < 1e-9:
            break
    return np.array(out)


def planned_joint_path(name):
    """A carried-log move over the scene's obstacles, as the work cycle plans it."""
    system = make_system(name)
    obs = system.read()
    scene = system.scene()
    kin = make_kinematics(system)
    planner = Planner(scene)
    tip_idx = system.spec.indices(JointRole.TIP)
    body = Carried(below=1.3, radius=1.0)
    if scene.slew is None:
        start, goal = np.array([2.5, 0.0, 3.2]), np.array([7.5, 0.0, 3.0])
        slew = None
    else:
        start = obs.tip
        goal = np.array(scene.region("bunk").center) + np.array([0.0, 0.0, 3.0])
        slew = float(obs.q[system.spec.index(scene.slew.joint)])
    plan = planner.plan(start, goal, body, slew=slew)
    s, q, p = joint_path(kin, obs.q[tip_idx], plan.points)
    lim = motion_limits([system.spec.joints[i] for i in tip_idx])
    return s, q, p, lim


@pytest.mark.parametrize("one_period", [False, True])
@pytest.mark.parametrize("name", SYSTEMS)
def test_a_timed_path_never_exceeds_a_joint_limit(name, one_period):
    s, q, p, lim = planned_joint_path(name)
    # (one period: as the work cycle times it from version 10, braking for what is ahead
    # with the stop at the end in view; the generator's jerk is then the joints' own)
    timing = time_path(
        s, q, lim, tip_speed=1.5, tip_accel=0.8, swing=2.0, tip=p,
        end_aware=one_period, one_period=one_period,
    )  # fmt: skip
    traj = run_generator(timing)
    sp, v, a = traj.T
    assert sp[-1] == pytest.approx(timing.total) and v[-1] == 0.0  # ends at rest at the end
    # the path parameter within its own limits: acceleration and jerk are ruckig's
    # guarantee; the speed cap is met at its samples and overshot by at most 2 % between
    # them (the generator brakes for the samples, the cap is interpolated)
    assert np.all(v <= 1.02 * np.interp(sp, timing.s, timing.v_cap) + 1e-6)
    assert np.abs(a).max() <= timing.accel + 1e-9
    assert np.abs(np.diff(a) / DT).max() <= timing.jerk * (1 + 1e-6)
    # the joints, by finite differences of q(t) on the path the timing was computed for
    path = CubicSpline(s, smoothed(s, q, 0.3))
    qt = path(sp)
    qd = np.diff(qt, axis=0) / DT
    qdd = np.diff(qd, axis=0) / DT
    qddd = np.diff(qdd, axis=0) / DT
    assert np.all(np.abs(qd).max(axis=0) <= lim.velocity * 1.02)
    assert np.all(np.abs(qdd).max(axis=0) <= lim.acceleration * 1.05)
    assert np.all(np.abs(qddd).max(axis=0) <= lim.jerk * 1.1)


def residual_swing(timing, hang):
    """Amplitude (rad) a linear pendulum of length ``hang`` is left swinging with after the
    tip moves along a straight path as the generator times it (θ'' = −(g θ + ẍ)/ℓ)."""
    traj = run_generator(timing)
    acc = traj[:, 2]
    th = w = 0.0
    h = DT / 20
    for k in range(len(acc) - 1):
        for _ in range(20):
            w += -(9.81 * th + acc[k]) / hang * h
            th += w * h
    return math.hypot(th, w / math.sqrt(9.81 / hang))


def test_the_swing_period_jerk_leaves_the_grapple_still_and_a_steeper_one_does_not():
    hang = 1.3
    s = np.linspace(0.0, 6.0, 31)
    q = np.column_stack([s])
    lim = limits([5.0], [50.0], [1e4])
    kw = {"tip_speed": 1.5, "tip_accel": 0.8, "tip": np.column_stack([s, 0 * s, 0 * s])}
    shaped = time_path(s, q, lim, swing=swing_period(hang), **kw)
    steep = time_path(s, q, lim, swing=swing_period(hang) / 4, **kw)
    assert shaped.jerk == pytest.approx(0.8 / swing_period(hang))
    assert residual_swing(shaped, hang) < 0.2 * residual_swing(steep, hang)
    assert math.degrees(residual_swing(shaped, hang)) < 0.5


def test_a_speed_change_over_one_swing_period_leaves_the_grapple_still_and_is_quicker():
    """``one_period`` (cycle_version 10): speeding up to the top speed and stopping from
    it each take one swing period T with short ramps, where the ramp of one period takes
    2·√(v·T/a) with the acceleration never reaching its limit (1.5 m/s, 0.8 m/s², T =
    2.29 s: 4.1 s). Held to the pendulum (`residual_swing`) and to the closed form of
    the rest-to-rest move under the limits it sets (`rest_to_rest_time`)."""
    hang = 1.3
    period = swing_period(hang)
    s = np.linspace(0.0, 10.0, 51)
    q = np.column_stack([s])
    lim = limits([5.0], [50.0], [1e4])
    kw = {"tip_speed": 1.5, "tip_accel": 0.8, "tip": np.column_stack([s, 0 * s, 0 * s])}
    ramps = time_path(s, q, lim, swing=period, **kw)
    one = time_path(s, q, lim, swing=period, one_period=True, **kw)
    assert one.accel == pytest.approx(1.5 / period)  # the top speed gained in one period
    assert one.jerk == pytest.approx(1e4 / 3.0)  # the joint's own share, not accel / T
    # the grapple is left as still as by the ramps of one period
    assert math.degrees(residual_swing(one, hang)) < 0.5
    # and the move is the rest-to-rest time under those limits, T + ramps each way,
    # more than a second and a half quicker than the ramps of a period
    expected = rest_to_rest_time(10.0, 1.5, one.accel, one.jerk)
    assert expected == pytest.approx(10.0 / 1.5 + period, abs=0.01)
    assert generator_time(one, DT) <= 1.07 * expected
    assert generator_time(one, DT) < generator_time(ramps, DT) - 1.5


def test_generator_time_is_near_ruckigs_optimum_on_a_straight_path():
    s = np.linspace(0.0, 4.0, 21)
    lim = limits([5.0], [50.0], [1e4])
    timing = time_path(
        s, s[:, None], lim, tip_speed=1.5, tip_accel=0.8, swing=2.0,
        tip=np.column_stack([s, 0 * s, 0 * s]),
    )  # fmt: skip
    expected = rest_to_rest_time(4.0, 1.5, 0.8, 0.8 / 2.0)
    got = generator_time(timing, DT)
    # never faster than the optimum; a little slower, as the end-held smoothing bends the
    # ends of the path (`smoothed`)
    assert expected - DT <= got <= 1.07 * expected


def per_sample_walk(kin, q0, p):
    """The joint path as the tracker walks it, one `joint_velocities` call per sample
    through the kinematics' public per-sample interface (the reference `walk` is held to)."""
    q = [np.asarray(q0, dtype=float)]
    for k in range(1, len(p)):
        q.append(q[-1] + kin.joint_velocities(q[-1], p[k] - kin.tip(q[-1])))
    return np.array(q)


@pytest.mark.parametrize("name", SYSTEMS)
def test_the_joint_path_is_the_per_sample_ik_walk(name):
    _, q, p, _ = planned_joint_path(name)
    system = make_system(name)
    kin = make_kinematics(system)
    q0 = system.read().q[system.spec.indices(JointRole.TIP)]
    ref = per_sample_walk(kin, q0, p)
    # the same arithmetic on plain floats: equal to rounding (1e-12 of a radian or metre)
    np.testing.assert_allclose(q, ref, rtol=0.0, atol=1e-12)
    # and it follows the path from the first sample on (the loader's test path starts
    # off the machine's start): every tip within 2 cm of its point (one corrective
    # step per 0.2 m sample leaves the chord's sag behind)
    tips = kin.tips(q)
    assert np.linalg.norm(tips[1:] - p[1:], axis=1).max() < 0.02
    np.testing.assert_allclose(tips, [kin.tip(row) for row in q], rtol=0.0, atol=1e-12)


@pytest.mark.parametrize(("accel", "jerk"), [(0.8, 0.6), (0.8, 0.349), (1.0, 1.0)])
def test_the_generator_keeps_a_cap_it_speeds_up_toward(accel, jerk):
    """The caps of the loader's straight joint-space move (the trolley's and hoist's
    speed limits: 1.0 m/s at the ends, 0.6 m/s in the middle). Speeding up toward the
    slower middle, the generator of cycle_version ≤ 3 found it too late (its room to
    brake left out the acceleration under way) and went through it at up to 1.5× the
    cap; the ``end_aware`` generator keeps it (to 3 % between these coarse samples)."""
    caps = np.array([1.0, 0.86, 0.67, 0.6, 0.6, 0.6, 0.6, 0.6, 0.6, 0.67, 0.86, 1.0])
    s = np.linspace(0.0, 2.175, len(caps))

    def worst(end_aware: bool) -> float:
        timing = PathTiming(s=s, v_cap=caps, accel=accel, jerk=jerk, end_aware=end_aware)
        sp, v, _ = run_generator(timing).T
        assert sp[-1] == pytest.approx(timing.total) and v[-1] == 0.0
        return float(np.max(v / np.interp(sp, s, caps)))

    assert worst(True) <= 1.03
    assert worst(False) > 1.2


def ruckig_braking(v: float, a0: float, vk: float) -> float:
    """Metres ruckig's own time-optimal velocity move takes from speed ``v`` and
    acceleration ``a0`` to speed ``vk`` at rest acceleration (limits 0.8 /s², 0.349 /s³)."""
    from ruckig import ControlInterface, InputParameter, Ruckig, Trajectory

    inp = InputParameter(1)
    inp.control_interface = ControlInterface.Velocity
    inp.current_velocity, inp.current_acceleration = [v], [a0]
    inp.target_velocity = [vk]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [10.0], [0.8], [0.349]
    traj = Trajectory(1)
    Ruckig(1).calculate(inp, traj)
    return float(traj.at_time(traj.duration)[0][0])


@pytest.mark.parametrize(("v", "a0"), [(1.5, 0.0), (0.6, -0.3), (1.2, -0.8), (2.0, -0.5)])
def test_the_stop_distance_is_ruckigs(v, a0):
    assert stop_distance(v, a0, 0.8, 0.349) == pytest.approx(ruckig_braking(v, a0, 0.0))


@pytest.mark.parametrize(("v", "a0"), [(1.5, 0.0), (1.2, -0.3), (1.4, -0.8), (2.0, -0.5)])
def test_the_braking_room_to_a_slower_cap_is_ruckigs(v, a0):
    # `brake_to`, the room the cap-keeping generator leaves for a slower stretch ahead:
    # the braking from (v, a0) down to each cap, ending at zero acceleration — or, where
    # easing the braking off at once already loses more speed than that (v = 1.4 at
    # −0.8: 0.92 m/s), the easing itself, which ends below the cap
    caps = np.array([0.1, 0.4, 0.7, 0.95])
    eased = v - a0 * a0 / (2.0 * 0.349)
    expected = [ruckig_braking(v, a0, min(vk, eased)) for vk in caps]
    got = [brake_to(v, a0, vk, 0.8, 0.349) for vk in caps]
    np.testing.assert_allclose(got, expected, rtol=1e-6)


@pytest.mark.parametrize(("d", "v", "a"), [(4.0, 1.5, 0.8), (0.3, 1.5, 0.8), (12.0, 0.6, 2.0)])
def test_the_path_bound_of_a_constant_cap_is_the_trapezoid(d, v, a):
    s = np.linspace(0.0, d, 23)
    flat = PathTiming(s=s, v_cap=np.full_like(s, v), accel=a, jerk=1e12)
    # the jerk dropped: accelerate at a to v (or as far as half the length allows), brake
    assert path_lower_bound(flat) == pytest.approx(rest_to_rest_time(d, v, a, math.inf), rel=1e-6)
    # whatever the jerk limit: the tracked tip does not keep it (`path_lower_bound`)
    jerky = PathTiming(s=s, v_cap=np.full_like(s, v), accel=a, jerk=0.35)
    assert path_lower_bound(jerky) == path_lower_bound(flat)


def test_the_path_bound_of_one_joint_is_its_rest_to_rest_time_without_jerk():
    # one joint moved along its own axis: the caps are its speed limit, the path's
    # acceleration half its acceleration limit (`time_path`'s share for q′s̈), no smoothing
    s = np.linspace(0.0, 2.5, 51)
    lim = limits([0.4], [1.2], [1e9])
    timing = time_path(s, s[:, None], lim, tip_speed=10.0, tip_accel=10.0, swing=1e-3, window=0.0)
    expected = rest_to_rest_time(2.5, 0.4, 0.6, math.inf)
    # (the jerk, 600/s³ from the shortest swing period, adds its a/j = 1 ms)
    assert path_lower_bound(timing) == pytest.approx(expected, abs=2e-3)


def varied_timings():
    """Seeded paths with caps that dip and rise (corners, a hoist-limited middle) and the
    planned crane paths of both machines."""
    rng = np.random.default_rng(24)
    for _ in range(12):
        n = int(rng.integers(8, 60))
        s = np.linspace(0.0, float(rng.uniform(0.5, 14.0)), n)
        caps = np.minimum(1.5, rng.uniform(0.15, 1.5, n) + rng.uniform(0.0, 1.0))
        caps = np.convolve(caps, np.ones(3) / 3, mode="same")  # dips a few samples wide
        a = float(rng.uniform(0.3, 1.2))
        yield PathTiming(s=s, v_cap=caps, accel=a, jerk=a / float(rng.uniform(1.0, 3.0)),
                         end_aware=True)  # fmt: skip
    for name in SYSTEMS:
        s, q, p, lim = planned_joint_path(name)
        kw = {"tip_speed": 1.5, "tip_accel": 0.8, "swing": 2.0, "tip": p, "end_aware": True}
        yield time_path(s, q, lim, **kw)
        yield time_path(s, q, lim, one_period=True, **kw)


@pytest.mark.parametrize("timing", list(varied_timings()))
def test_the_stop_speeds_a_timing_keeps_are_those_of_the_stretch_ahead(timing):
    """`_binding` reads the latest stop speeds of the samples ahead from the ones the
    timing worked out once; for every sample they are, bit for bit, what evaluating the
    stretch ahead on its own gives (how each control period computed them before)."""
    for k0 in range(len(timing.s) - 1):
        ahead = latest_stop_speed(timing.total - timing.s[k0:-1], timing.accel, timing.jerk)
        assert timing._stop_speeds[k0:].tobytes() == ahead.tobytes()


@pytest.mark.parametrize("timing", list(varied_timings()))
def test_the_path_bound_is_never_above_the_generators_time(timing):
    """`path_lower_bound` is a lower bound of every timing within the caps: the jerk-
    limited generator's own run (which keeps them, `test_the_generator_keeps_a_cap…`)
    takes no less; and it is no lower than the jerk-free bound of a path capped
    everywhere at its fastest cap (a slower cap anywhere only adds time)."""
    bound = path_lower_bound(timing)
    assert bound <= generator_time(timing, DT) + 1e-9
    flat = rest_to_rest_time(timing.total, float(timing.v_cap.max()), timing.accel, math.inf)
    assert bound >= flat - 1e-9


# --- the compiled timing, held to the numpy it replaced ------------------------------------


def _numpy_smoothed(s, x, window):
    if len(s) < 3 or window <= 0:
        return np.array(x, dtype=float)
    k = max(1, round(window / float(s[1] - s[0])))
    pad = np.concatenate([np.repeat(x[:1], k, 0), x, np.repeat(x[-1:], k, 0)])
    c = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), pad]), axis=0)
    return (c[2 * k + 1 :] - c[: -2 * k - 1]) / (2 * k + 1)


def _numpy_derivatives(s, x):
    if len(s) < 2:
        z = np.zeros_like(x)
        return z, z, z
    step = np.diff(s)
    h = float(step[0])
    grid = h if h > 0 and float(np.ptp(step)) <= 1e-9 * h else s
    d1 = np.gradient(x, grid, axis=0)
    d2 = np.gradient(d1, grid, axis=0)
    return d1, d2, np.gradient(d2, grid, axis=0)


def _numpy_time_path(s, q, lim, *, tip_speed, tip_accel, swing, tip, window=0.3):
    """`time_path` as it was written in numpy (np.gradient, np.where, minimum.reduce)."""
    qs = _numpy_smoothed(s, np.asarray(q, dtype=float), window)
    d1, d2, d3 = (np.abs(d) for d in _numpy_derivatives(s, qs))
    v_lim, a_lim, j_lim = lim.velocity, lim.acceleration, lim.jerk
    with np.errstate(divide="ignore", invalid="ignore"):
        a_path = np.where(d1 > 1e-9, 0.5 * a_lim / d1, np.inf).min()
        j_path = np.where(d1 > 1e-9, j_lim / (3.0 * d1), np.inf).min()
        accel = float(min(tip_accel, a_path))
        jerk = float(min(accel / max(swing, 1e-3), j_path))
        caps = [
            np.where(d1 > 1e-9, v_lim / d1, np.inf),
            np.sqrt(np.where(d2 > 1e-9, 0.5 * a_lim / d2, np.inf)),
            np.where(d2 > 1e-9, j_lim / (9.0 * d2 * accel), np.inf),
            np.cbrt(np.where(d3 > 1e-9, j_lim / (3.0 * d3), np.inf)),
        ]
        v = np.minimum.reduce([c.min(axis=1) for c in caps])
        _, p2, _ = _numpy_derivatives(s, _numpy_smoothed(s, np.asarray(tip, dtype=float), window))
        kappa = np.linalg.norm(p2, axis=1)
        v = np.minimum(v, np.sqrt(np.where(kappa > 1e-9, tip_accel / kappa, np.inf)))
    return np.minimum(v, tip_speed), accel, jerk


def _random_joint_path(rng):
    """A path of 2–90 samples every 0.2 m (or, one time in six, unevenly spaced), its
    joints wandering, some of them still (derivatives exactly zero) or nearly so."""
    n = int(rng.integers(2, 90))
    if rng.random() < 1 / 6:
        s = np.concatenate(([0.0], np.cumsum(rng.uniform(0.05, 0.3, n - 1))))
    else:
        s = np.linspace(0.0, 0.2 * (n - 1), n)
    m = int(rng.choice([2, 3, 4]))
    q = np.cumsum(rng.normal(0.0, 0.05, (n, m)), axis=0)
    q[:, rng.random(m) < 0.25] = 0.3  # a joint that does not move
    if rng.random() < 0.3:
        q[:, 0] = 1e-12 * np.arange(n)  # one that hardly does
    tip = np.cumsum(rng.normal(0.0, 0.2, (n, 3)), axis=0)
    return s, q, tip


def test_compiled_smoothing_and_derivatives_are_bit_identical_to_numpy() -> None:
    rng = np.random.default_rng(29)
    for _ in range(400):
        s, q, _ = _random_joint_path(rng)
        window = float(rng.choice([0.0, 0.1, 0.3, 0.75, 3.0]))
        qs = smoothed(s, q, window)
        assert qs.tobytes() == _numpy_smoothed(s, q, window).tobytes()
        for got, want in zip(derivatives(s, qs), _numpy_derivatives(s, qs), strict=True):
            assert got.shape == want.shape and got.tobytes() == want.tobytes()


def test_compiled_time_path_is_bit_identical_to_numpy() -> None:
    rng = np.random.default_rng(30)
    for _ in range(400):
        s, q, tip = _random_joint_path(rng)
        m = q.shape[1]
        lim = limits(rng.uniform(0.2, 1.0, m), rng.uniform(0.5, 3.0, m), rng.uniform(1.0, 20.0, m))
        kw = {"tip_speed": 1.5, "tip_accel": float(rng.choice([0.0, 0.8])), "swing": 2.0}
        timing = time_path(s, q, lim, tip=tip, **kw)
        v, accel, jerk = _numpy_time_path(s, q, lim, tip=tip, **kw)
        assert timing.v_cap.tobytes() == v.tobytes()
        assert (timing.accel, timing.jerk) == (accel, jerk)


def test_the_compiled_speed_cap_takes_numpys_least_and_its_nan() -> None:
    rng = np.random.default_rng(31)
    d = rng.choice([0.0, 1e-10, 0.3, 2.0, np.inf], (50, 4))
    d[3, 1] = np.nan  # not above 1e-9: its cap at infinity
    d2 = rng.choice([0.0, 1e-10, 0.3, 2.0], (50, 4))
    jerk_cap = rng.choice([0.5, 2.0, np.inf], (50, 4))
    jerk_cap[7, 2] = np.nan  # a NaN cap makes the row's NaN, as np.min does
    v_lim, a_lim, j_lim = rng.uniform(0.2, 1.0, (3, 4))
    for accel in (0.0, 0.7):
        with np.errstate(divide="ignore", invalid="ignore"):
            caps = [
                np.where(d > 1e-9, v_lim / d, np.inf),
                np.sqrt(np.where(d2 > 1e-9, 0.5 * a_lim / d2, np.inf)),
                np.where(d2 > 1e-9, j_lim / (9.0 * d2 * accel), np.inf),
                jerk_cap,
            ]
        want = np.minimum.reduce([c.min(axis=1) for c in caps])
        got = _speed_cap(d, d2, jerk_cap, v_lim, a_lim, j_lim, accel)
        assert np.isnan(got[7]) and got.tobytes() == want.tobytes()


# --- the compiled per-period timing, held to the numpy and Python it replaced ---------------


def _numpy_brake_to(v, a0, vk, a, j):
    """`brake_to` as numpy computed it over the samples ahead (before `_least_room`)."""
    vk = np.asarray(vk, dtype=float)
    b = -a0
    dv = np.maximum(v - vk, 0.0)
    ease = 0.5 * b * b / j
    p = np.sqrt(np.maximum(j * dv + 0.5 * b * b, b * b))
    held = p > a
    p = np.where(held, a, p)
    t2 = np.where(held, np.maximum((dv - (2.0 * a * a - b * b) / (2.0 * j)) / a, 0.0), 0.0)
    t1 = (p - b) / j
    t3 = p / j
    d = dv * t1 - 0.5 * b * t1 * t1 - j * t1**3 / 6.0
    v1 = dv - b * t1 - 0.5 * j * t1 * t1
    d = d + v1 * t2 - 0.5 * p * t2 * t2
    v2 = v1 - p * t2
    d = d + v2 * t3 - 0.5 * p * t3 * t3 + j * t3**3 / 6.0
    braking = d + vk * (t1 + t2 + t3)
    t_ease = b / j
    easing = v * t_ease - 0.5 * b * t_ease * t_ease + j * t_ease**3 / 6.0
    return np.where(dv > ease, braking, easing)


def _python_stop_distance(v, a0, a, j):
    """`stop_distance` as Python computed it (``t**3``: the C library's pow)."""
    b = -a0
    p = math.sqrt(max(j * v + 0.5 * b * b, b * b))
    t2 = 0.0
    if p > a:
        p = a
        t2 = max((v - (2.0 * a * a - b * b) / (2.0 * j)) / a, 0.0)
    t1 = (p - b) / j
    d = v * t1 - 0.5 * b * t1 * t1 - j * t1**3 / 6.0
    v1 = v - b * t1 - 0.5 * j * t1 * t1
    d += v1 * t2 - 0.5 * p * t2 * t2
    v2 = v1 - p * t2
    t3 = p / j
    return d + v2 * t3 - 0.5 * p * t3 * t3 + j * t3**3 / 6.0


def _python_stop_acceleration(v, d, a, j):
    if v <= 0 or _python_stop_distance(v, 0.0, a, j) <= d:
        return 0.0
    lo, hi = 0.0, min(a, math.sqrt(2.0 * j * v))
    if _python_stop_distance(v, -hi, a, j) >= d:
        return -hi
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if _python_stop_distance(v, -mid, a, j) > d:
            lo = mid
        else:
            hi = mid
    return -hi


def _numpy_least_room(timing, s, v, scale, acc):
    """`PathTiming._binding`'s search as numpy computed it: (sample, its room, its speed,
    the acceleration to pass it with), or None where no sample ahead is slower."""
    k0 = int(np.searchsorted(timing.s, s, side="right"))
    if k0 >= len(timing.s) - 1:
        return None
    vk = timing.v_cap[k0:-1] * scale
    a, j = timing.accel, timing.jerk
    before = 0.0
    if timing.end_aware and acc > 0:
        t0 = acc / j
        before = v * t0 + 0.5 * acc * t0 * t0 - j * t0**3 / 6.0
        v = v + 0.5 * acc * t0
    slower = vk < v - 1e-6
    if timing.end_aware:
        slower &= vk < timing._stop_speeds[k0:]
    if not slower.any():
        return None
    dv = np.maximum(v - vk, 0.0)
    with np.errstate(invalid="ignore"):
        if timing.end_aware and acc < 0:
            room = (timing.s[k0:-1] - s) - _numpy_brake_to(v, acc, vk, a, j)
        else:
            t = np.where(dv >= a * a / j, dv / a + a / j, 2.0 * np.sqrt(dv / j))
            room = (timing.s[k0:-1] - s) - before - 0.5 * (v + vk) * t
    room = np.where(slower, room, np.inf)
    k = int(np.argmin(room))
    a_target = 0.0
    if timing.end_aware and not room[k] > 1.0:
        a_target = _python_stop_acceleration(
            float(vk[k]), timing.total - float(timing.s[k0 + k]), a, j
        )
    return k0 + k, float(room[k]), float(vk[k]), a_target


def _binding_inputs(rng, timing, n=60):
    """Progress, speed, scale and acceleration the generator brings to `_binding`: the
    path's ends and samples as well as between them (and beyond), speeds above and below
    the caps (0 and −0 too), scales 0, 1 and between, accelerations of both signs and 0."""
    s_at = timing.s
    for _ in range(n):
        u = rng.random()
        if u < 0.25:
            s = float(rng.choice(s_at))
        elif u < 0.3:
            s = float(rng.choice([-0.3, 0.0, timing.total, timing.total + 0.2]))
        else:
            s = float(rng.uniform(-0.1, timing.total + 0.1))
        v = float(rng.choice([0.0, -0.0, rng.uniform(0.0, 0.3), rng.uniform(0.0, 2.0)]))
        scale = float(rng.choice([0.0, 1.0, rng.uniform(0.2, 1.5)]))
        acc = float(
            rng.choice([0.0, rng.uniform(-timing.accel, 0.0), rng.uniform(0.0, timing.accel)])
        )
        yield s, v, scale, acc


def _timings_both_ways():
    """`varied_timings`, and each without ``end_aware``, its arrays read-only."""
    for t in varied_timings():
        yield t
        s, v_cap = t.s.copy(), t.v_cap.copy()
        s.flags.writeable = v_cap.flags.writeable = False
        yield PathTiming(s=s, v_cap=v_cap, accel=t.accel, jerk=t.jerk, end_aware=False)


def test_the_compiled_binding_search_is_bit_identical_to_numpy() -> None:
    """`_least_room` against the numpy it replaced, every value bit for bit: the room of
    the binding sample (which carries every term of the braking: the jerk-limited time,
    `brake_to` while braking, the travel while the acceleration comes down), its speed
    and the acceleration to pass it with (`stop_acceleration`'s bisection)."""
    rng = np.random.default_rng(34)
    seen = {"braking": 0, "speeding": 0, "binds": 0, "passing": 0}
    for timing in _timings_both_ways():
        stops = timing._stop_speeds if timing.end_aware else np.empty(0)
        for s, v, scale, acc in _binding_inputs(rng, timing, 200):
            want = _numpy_least_room(timing, s, v, scale, acc)
            k, room, vt, a_target = _least_room(
                timing.s, timing.v_cap, stops, s, v, scale, acc, timing.accel, timing.jerk,
                timing.end_aware,
            )  # fmt: skip
            if want is None:
                assert k == -1
                continue
            assert k == want[0]
            for got, ref in zip((room, vt, a_target), want[1:], strict=True):
                assert np.float64(got).tobytes() == np.float64(ref).tobytes()
            seen["braking"] += timing.end_aware and acc < 0
            seen["speeding"] += timing.end_aware and acc > 0
            seen["binds"] += room <= 1.0
            seen["passing"] += a_target != 0.0
    assert min(seen.values()) > 20, seen  # every branch taken, not only the easy one


def test_binding_reads_the_search() -> None:
    timing = next(t for t in varied_timings() if t.end_aware)
    rng = np.random.default_rng(35)
    found = 0
    for s, v, scale, acc in _binding_inputs(rng, timing):
        want = _numpy_least_room(timing, s, v, scale, acc)
        got = timing._binding(s, v, scale, acc)
        if want is None or want[1] > 1.0:
            assert got is None
            continue
        found += 1
        k, room, vt, a_target = want
        assert got == (float(timing.s[k]), vt, a_target, room < 0.0)
    assert found > 5


def _reference_step_lead(timing, s, v, a, dt, lead, scale):
    """`PathTiming.step_lead` as it was: numpy's search, a new ruckig input and
    trajectory every call."""
    from ruckig import ControlInterface, InputParameter, Result, Ruckig, Trajectory

    scale = max(scale, 0.0)
    cap = max(float(np.interp(s, timing.s, timing.v_cap)) * scale, 1e-3)
    target, v_target, a_target, brake = max(timing.total, s), 0.0, 0.0, False
    ahead = _numpy_least_room(timing, s, v, scale, a)
    if ahead is not None and not ahead[1] > 1.0:
        k, room, vt, a_t = ahead
        target, v_target = float(timing.s[k]), vt
        if timing.end_aware:
            a_target, brake = a_t, bool(room < 0.0)
    inp = InputParameter(1)
    inp.current_position = [s]
    inp.current_velocity = [max(v, 0.0)]
    inp.current_acceleration = [a]
    inp.target_velocity = [v_target]
    v_max = max(cap, v_target)
    if brake:
        inp.control_interface = ControlInterface.Velocity
    else:
        inp.target_position = [target]
    if a_target != 0.0:
        inp.target_acceleration = [a_target]
        v_max = max(cap, v_target + a_target * a_target / (2.0 * timing.jerk) + 1e-9)
    inp.max_velocity = [v_max]
    inp.max_acceleration = [timing.accel]
    inp.max_jerk = [timing.jerk]
    traj = Trajectory(1)
    res = Ruckig(1).calculate(inp, traj)
    if res not in (Result.Working, Result.Finished):
        return s, 0.0, 0.0, 0.0
    if traj.duration <= dt:
        if brake:
            return s + v_target * dt, v_target, 0.0, v_target
        return target, v_target, a_target, v_target
    pos, vel, acc = traj.at_time(dt)
    led = float(vel[0])
    if lead > 0:
        led = v_target if traj.duration <= dt + lead else float(traj.at_time(dt + lead)[1][0])
    return float(pos[0]), float(vel[0]), float(acc[0]), led


def test_the_generator_step_is_bit_identical_to_the_one_before_it_was_compiled() -> None:
    """`step_lead` (the compiled search, the cap, ruckig's input and trajectory filled
    again each call) against the step as it was, along each timing's own run and from
    random states in between: a braking call followed by a positional one (or one with
    a target acceleration by one without) leaves nothing of itself in the kept input."""
    rng = np.random.default_rng(36)
    kinds = {"brake": 0, "passing": 0}
    for timing in _timings_both_ways():
        s = v = a = 0.0
        for n in range(3000):
            lead = float(rng.choice([0.0, 0.14]))
            if n % 7 == 3:  # a random state between the run's own
                s, v, _, a = next(_binding_inputs(rng, timing))
            want = _reference_step_lead(timing, s, v, a, DT, lead, 1.0)
            got = timing.step_lead(s, v, a, DT, lead)
            assert np.array(got).tobytes() == np.array(want).tobytes()
            ahead = _numpy_least_room(timing, s, v, 1.0, a)
            if timing.end_aware and ahead is not None and ahead[1] <= 1.0:
                kinds["brake"] += ahead[1] < 0.0
                kinds["passing"] += ahead[3] != 0.0
            s, v, a = got[:3]
            if s >= timing.total - 1e-6 and abs(v) < 1e-6:
                break
    assert min(kinds.values()) > 10, kinds


def test_timings_stepped_by_turns_each_keep_their_own_limits() -> None:
    """One ruckig input is kept per thread and filled again by every call (`_Generator`):
    timings with other limits stepped by turns, as two trials in one thread would, must
    each step as the step did with a fresh input every call (a field left out of the
    filling would carry one timing's limits into another's step)."""
    rng = np.random.default_rng(38)
    timings = list(_timings_both_ways())
    assert len({(t.accel, t.jerk) for t in timings}) > 2
    states = [(0.0, 0.0, 0.0)] * len(timings)
    for n in range(400):
        for i in rng.permutation(len(timings)):
            timing = timings[i]
            s, v, a = states[i]
            if s >= timing.total - 1e-6 and abs(v) < 1e-6:
                continue
            lead = float(rng.choice([0.0, 0.14]))
            want = _reference_step_lead(timing, s, v, a, DT, lead, 1.0)
            got = timing.step_lead(s, v, a, DT, lead)
            assert np.array(got).tobytes() == np.array(want).tobytes(), (n, i)
            states[i] = got[:3]


def test_the_compiled_interpolation_is_numpys() -> None:
    rng = np.random.default_rng(37)
    for _ in range(300):
        n = int(rng.integers(1, 12))
        xp = np.sort(np.round(rng.uniform(-2.0, 2.0, n), int(rng.integers(0, 3))))  # ties too
        fp = rng.normal(size=n)
        if rng.random() < 0.2:
            fp[int(rng.integers(n))] = rng.choice([np.inf, -np.inf])  # a NaN slope
        xs = [*xp, *rng.uniform(-2.5, 2.5, 8), np.nan, np.inf, -np.inf, -0.0]
        for x in xs:
            with np.errstate(invalid="ignore"):
                want = float(np.interp(x, xp, fp))
            assert np.float64(_interp(float(x), xp, fp)).tobytes() == np.float64(want).tobytes()


def test_the_kernels_cube_and_maximum_are_numpys() -> None:
    """A kernel's ``x**3`` multiplies, numpy's and Python's call the C library's pow;
    `_cube` (math.pow, compiled) gives what they give. `_maximum` takes numpy's NaN and
    signed zeros (the second of two equal ones on this host)."""
    rng = np.random.default_rng(38)
    x = np.concatenate([rng.uniform(0.0, 5.0, 20000), rng.uniform(-3.0, 0.0, 2000), [0.0, -0.0]])
    cube = _compiled(_cube)
    cubed = np.array([cube(float(t)) for t in x])
    assert cubed.tobytes() == (x**3).tobytes()
    assert all(np.float64(t**3).tobytes() == np.float64(_cube(t)).tobytes() for t in x.tolist())
    assert (x * x * x != x**3).any()  # the multiplied cube does round differently
    pairs = [(-0.0, 0.0), (0.0, -0.0), (np.nan, 1.0), (1.0, np.nan), (2.0, 1.0), (1.0, 2.0)]
    maximum = _compiled(_maximum)
    for u, w in pairs:
        want = np.maximum(np.array([u]), np.array([w]))[0]
        assert np.float64(maximum(u, w)).tobytes() == np.float64(want).tobytes()


def _compiled(fn):
    """``fn`` compiled on its own, as a kernel compiles it in."""
    import numba

    sims_jit.load()
    return numba.njit(cache=False)(fn)
