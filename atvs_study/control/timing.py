"""Timing a planned path to the machine's limits, and the lower bound of a move.

Three pieces, all from the same `MotionLimits` (joint speed, acceleration, jerk):

* `motion_limits` reads the limits off the joints' actuators (`sims.base.JointSpec`):
  the speed is the joint's nominal top speed; acceleration and jerk follow from the
  drive's response time τ — the hydraulic drive's dead time plus valve lag when the
  joint declares one, else the velocity loop's integral time ``kp/ki`` — as
  ``a = v/τ`` and ``j = a/τ`` (a first-order response reaches speed ``v`` with initial
  slope ``v/τ``). The automation may ask for less (the tip caps below), never more.
* `PathTiming` times one tip path: along the path the tip speed may not make any joint
  exceed its speed (``v(s) = minᵢ vᵢ/|dqᵢ/ds|``, the joint path integrated through the
  machine's own IK), nor its acceleration or jerk (the curvature terms, `time_path`).
  Every control period `PathTiming.step` (`step_lead`: also the speed to command
  where the actuators answer late, `actuator_lag`) runs ruckig's
  jerk-limited, time-optimal online generator for the path parameter from the tip's
  progress toward the path's end at rest: speed, acceleration and jerk of the path
  parameter within limits, and the move ends at rest. The jerk limit is the swing
  filter: the tip's acceleration ramps over one period ``T = 2π√(ℓ/g)`` of the hanging
  grapple (length ℓ), and a ramp that long leaves no swing at that period behind it
  (the ramp is the acceleration step convolved with a box of width ``T``, whose
  spectrum is zero at ``1/T``) — input shaping done by the jerk limit.
* `lower_bound` is the time-optimal rest-to-rest joint-space move between the two
  configurations under the same limits, ignoring every obstacle (ruckig, all joints
  synchronised): no collision-free path can be faster, so ``cycle time / lower bound``
  measures the automation's efficiency.

ruckig was chosen over toppra by measurement (``benchmarks/planner_speed.py``): a
re-plan must fit one control period, and a toppra parameterisation of a crane path
costs several milliseconds (its 99th percentile above a 10 ms period on the study
host), a ruckig step a few microseconds; ruckig also limits jerk, which the swing needs.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from ruckig import ControlInterface, InputParameter, Result, Ruckig, Trajectory

from atvs_study.control.braking import _interp, _least_room
from atvs_study.control.path_caps import (
    _resampled,
    compiled_caps,
    derivatives,
    smoothed,
    speed_cap,
)
from atvs_study.control.tip import TipKinematics
from atvs_study.control.trajectory import arc_lengths
from sims.base import JointSpec

GRAVITY = 9.81


@dataclass(frozen=True, kw_only=True)
class MotionLimits:
    """Per-joint limits: speed (rad/s or m/s), acceleration (/s²) and jerk (/s³)."""

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    def __post_init__(self) -> None:
        for name in ("velocity", "acceleration", "jerk"):
            if not np.all(np.asarray(getattr(self, name)) > 0):
                raise ValueError(f"MotionLimits.{name} must be > 0")


def response_time(joint: JointSpec) -> float:
    """τ (s) of the joint's drive: dead time + valve lag of a hydraulic drive, else the
    velocity loop's integral time kp/ki (how fast the tuned loop brings the joint to a
    new speed)."""
    h = joint.hydraulic
    if h is not None:
        return h.dead_time + h.valve_lag
    return joint.gains.kp / joint.gains.ki


def motion_limits(joints: tuple[JointSpec, ...] | list[JointSpec]) -> MotionLimits:
    """`MotionLimits` of ``joints`` read off their actuators (module docstring)."""
    v = np.array([j.speed_limit for j in joints], dtype=float)
    tau = np.array([response_time(j) for j in joints], dtype=float)
    a = v / tau
    return MotionLimits(velocity=v, acceleration=a, jerk=a / tau)


def actuator_lag(joint: JointSpec) -> float:
    """Seconds by which the joint's actuator answers a change of its speed reference
    late: a hydraulic drive's dead time plus its spool's time constant (how far a
    first-order lag runs behind a ramp), 0 for the direct motors, which follow within
    the velocity loop (`JointSpec.limits`). Measured on the pilot's hydraulic forwarder:
    each crane joint's speed is its reference 0.13–0.15 s late, the sum here 0.12–0.16 s."""
    lim = joint.limits()
    return lim.dead_time + lim.valve_lag


def swing_period(hang: float) -> float:
    """The small-swing period (s) of a grapple hanging ``hang`` metres below its pivot."""
    return 2.0 * math.pi * math.sqrt(max(hang, 1e-3) / GRAVITY)


def joint_path(
    kin: TipKinematics,
    q0: np.ndarray,
    points: np.ndarray,
    *,
    step: float = 0.2,
    cum: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The path resampled every ``step`` metres of arc length, and the TIP joint
    positions that follow it from ``q0`` through the machine's own IK (one corrective
    IK step per sample from the last reached configuration, which also takes up the
    error the previous step left, so the redundancy is resolved as the tracker
    resolves it; `TipKinematics.walk`). Returns ``(s, q, p)``: (n,), (n, n_tip) and the
    tip's samples (n, 3). ``cum``: the points' `arc_lengths` where the caller has them
    (a `Plan` keeps its own, `Plan.cum`)."""
    if cum is None:
        cum = arc_lengths(points)
    total = float(cum[-1])
    n = max(2, math.ceil(total / step) + 1)
    # np.linspace and np.interp per coordinate, compiled (`_resampled`)
    s, p = _resampled(np.asarray(points, dtype=float)[:, :3], np.asarray(cum, dtype=float), n)
    return s, kin.walk(np.asarray(q0, dtype=float), p), p


@dataclass(frozen=True, kw_only=True)
class PathTiming:
    """The limits of the path parameter (tip arc length) along one path.

    ``s``: samples of arc length; ``v_cap``: the largest tip speed at each sample that
    keeps every joint within its limits there; ``accel``, ``jerk``: the path parameter's
    acceleration and jerk limits. `step` looks ahead for the slower stretches.
    """

    s: np.ndarray
    v_cap: np.ndarray
    accel: float
    jerk: float
    # the slower stretches ahead are braked for with the present acceleration and the
    # stop at the end in view (`_binding`); False: as the timing was before (up to
    # cycle_version 3)
    end_aware: bool = False

    @property
    def total(self) -> float:
        return float(self.s[-1])

    @cached_property
    def _stop_speeds(self) -> np.ndarray:
        """`latest_stop_speed` at each sample but the last: the timing's own, so worked
        out once a path, not in every control period `_binding` slices it (elementwise,
        so a slice of it is what the slice's own evaluation gives)."""
        return latest_stop_speed(self.total - self.s[:-1], self.accel, self.jerk)

    def cap(self, s: float) -> float:
        """The speed cap at progress ``s``, interpolated between the samples."""
        return _interp(s, self.s, self.v_cap)

    def step(
        self, s: float, v: float, a: float, dt: float, scale: float = 1.0
    ) -> tuple[float, float, float]:
        """One control period of the jerk-limited generator from progress ``s`` with the
        generator's speed ``v`` and acceleration ``a``: (progress, speed, acceleration)
        after ``dt``, heading for the end at rest, the speed cap here times ``scale``."""
        return self.step_lead(s, v, a, dt, 0.0, scale)[:3]

    def step_lead(
        self, s: float, v: float, a: float, dt: float, lead: float, scale: float = 1.0
    ) -> tuple[float, float, float, float]:
        """`step`, and the speed the same plan has ``lead`` seconds after ``dt``: the
        speed to command now where the actuators answer a command ``lead`` seconds late
        (a hydraulic drive's dead time and spool lag, `actuator_lag`), so that the tip
        moves at the generator's speed instead of that much behind it. ``lead = 0``:
        the fourth value is the speed after ``dt``."""
        scale = max(scale, 0.0)
        cap = max(self.cap(s) * scale, 1e-3)
        target, v_target, a_target, brake = max(self.total, s), 0.0, 0.0, False
        ahead = self._binding(s, v, scale, a)
        if ahead is not None:
            target, v_target, a_target, brake = ahead
        gen = _GENERATOR
        inp, traj = gen.inp, gen.traj
        # every field a call reads is set: the input is the one of the last call
        inp.current_position = [s]
        inp.current_velocity = [max(v, 0.0)]
        inp.current_acceleration = [a]
        inp.target_velocity = [v_target]
        inp.target_acceleration = [a_target if a_target != 0.0 else 0.0]  # (not −0)
        v_max = max(cap, v_target)
        if brake:
            # no room left to reach the stretch at its speed: brake for it now, at the
            # limits (a position target there would plan past it and back)
            inp.control_interface = ControlInterface.Velocity
            inp.target_position = [0.0]
        else:
            inp.control_interface = ControlInterface.Position
            inp.target_position = [target]
        if a_target != 0.0:
            # a target passed braking is reached from the faster speed where it began to
            v_max = max(cap, v_target + a_target * a_target / (2.0 * self.jerk) + 1e-9)
        inp.max_velocity = [v_max]
        inp.max_acceleration = [self.accel]
        inp.max_jerk = [self.jerk]
        res = gen.ruckig.calculate(inp, traj)
        if res not in (Result.Working, Result.Finished):
            return s, 0.0, 0.0, 0.0
        if traj.duration <= dt:  # there: at rest on the target (the end or a slow stretch)
            if brake:
                return s + v_target * dt, v_target, 0.0, v_target
            return target, v_target, a_target, v_target
        pos, vel, acc = traj.at_time(dt)
        led = float(vel[0])
        if lead > 0:
            if traj.duration <= dt + lead:
                led = v_target
            else:
                led = float(traj.at_time(dt + lead)[1][0])
        return float(pos[0]), float(vel[0]), float(acc[0]), led

    def _binding(
        self, s: float, v: float, scale: float, acc: float = 0.0
    ) -> tuple[float, float, float, bool] | None:
        """The slower stretch ahead that the generator must start braking for now:
        ``(position, speed, acceleration)`` of the sample with the least room left to
        brake to its cap (jerk-limited, from ``v``), when that room is under a metre of
        travel, else None. Aiming ruckig at it makes it arrive there at that speed; a cap
        that only bounds the speed where the tip already is would be met late, the jerk
        limit taking seconds to build the braking. ``end_aware`` (the timing's flag):
        the room counts the acceleration ``acc`` the generator has to take back first
        (without it a generator still speeding up found a corner too late and went
        through it half as fast again as its cap), stretches the stop at the end keeps
        to anyway are passed over, and a stretch is aimed at with the braking the stop
        after it needs (`stop_acceleration`). The samples are searched by `_least_room`,
        compiled: run every control period over every sample ahead, its numpy cost as
        much as the rest of the period's timing."""
        stops = self._stop_speeds if self.end_aware else _NO_STOPS
        k, room, vt, a_target = _least_room(
            self.s, self.v_cap, stops, s, v, scale, acc, self.accel, self.jerk, self.end_aware
        )
        if k < 0 or room > 1.0:
            return None
        return float(self.s[k]), vt, a_target, self.end_aware and room < 0.0


_NO_STOPS = np.empty(0)  # `_least_room`'s stop speeds where the timing is not end_aware


def latest_stop_speed(d: np.ndarray, a: float, j: float) -> np.ndarray:
    """The fastest a jerk-limited (``j``), acceleration-limited (``a``) move can go ``d``
    metres before the point where it comes to rest: braking at the limits until the end
    (the stop run backwards from rest: jerk ``j`` until ``a``, then ``a``). No stop at
    the end passes that point faster."""
    d = np.maximum(np.asarray(d, dtype=float), 0.0)
    d1 = a**3 / (6.0 * j * j)  # where the backward run reaches the acceleration limit
    v1 = a * a / (2.0 * j)
    jerk_only = 0.5 * j * np.cbrt(6.0 * d / j) ** 2
    with_accel = np.sqrt(v1 * v1 + 2.0 * a * np.maximum(d - d1, 0.0))
    return np.where(d <= d1, jerk_only, with_accel)


class _Generator(threading.local):
    """ruckig's 1-DoF time-optimal generator with the input it is given and the
    trajectory it fills, one set per thread (ruckig works in buffers of its own). Every
    call is given the whole state and asks for the whole trajectory (`Ruckig.calculate`;
    the online `update` would reuse a trajectory it keeps), so one set serves every path;
    the input and trajectory are kept and filled again only because building them cost
    a quarter of the call (3.0 → 2.3 µs)."""

    def __init__(self) -> None:
        self.ruckig = Ruckig(1)
        self.inp = InputParameter(1)
        self.traj = Trajectory(1)


_GENERATOR = _Generator()


# Seven parameters: the joint path (s, q) with the tip's samples, the joints' limits and
# the automation's three tip caps; grouping the caps would hide which bound reads which.
def time_path(
    s: np.ndarray,
    q: np.ndarray,
    limits: MotionLimits,
    *,
    tip_speed: float,
    tip_accel: float,
    swing: float,
    tip: np.ndarray | None = None,
    window: float = 0.3,
    end_aware: bool = False,
    one_period: bool = False,
) -> PathTiming:
    """`PathTiming` of the joint path ``(s, q)`` under ``limits`` (TIP joints), the
    tip's own caps ``tip_speed`` (m/s) and ``tip_accel`` (m/s²), and the jerk that ramps
    the acceleration over one ``swing`` period (s); ``swing`` 0 where nothing swings (the
    period floored at 1 ms: the jerk is then the joints' own share).

    A joint's motion along the path is ``q̇ = q′ṡ``, ``q̈ = q′s̈ + q″ṡ²`` and
    ``q⃛ = q′s⃛ + 3q″ṡs̈ + q‴ṡ³`` (primes: d/ds of the path ``smoothed`` over ``window``).
    The path parameter's acceleration limit takes half of each joint's acceleration for
    the ``q′s̈`` term and its jerk limit a third of each joint's jerk for ``q′s⃛``; the
    speed cap keeps the remaining terms within the remaining shares. ``tip`` (the tip's
    samples) adds the tip's own centripetal acceleration ``κṡ² ≤ tip_accel``.

    ``one_period`` (cycle_version 10): a change of speed takes one ``swing`` period T,
    instead of ramping the acceleration over one. The acceleration limit becomes the
    fastest speed the path reaches divided by T: its top cap, or ``length / T`` where
    the path is too short to reach it speeding up and braking one period each. The jerk
    limit becomes the joints' own share (``q′s⃛``), which makes the ramps short. A start
    from rest to that speed, or a stop from it, is then one acceleration pulse T long,
    whose spectrum, box(ramp)·box(T), is zero at the swing's frequency, as the ramp of
    one period's is. The change takes T plus a ramp, where the ramp of one period, the
    acceleration never reaching its limit, takes 2√(Δv·T/a): 1.5 m/s at 0.8 m/s² with
    T = 2.29 s, 2.4 s against 4.1 s. A smaller change (slowing for a corner) is a pulse
    shorter than T and leaves more swing than the ramps did.
    """
    lims = (limits.velocity, limits.acceleration, limits.jerk)
    tips = {"tip_speed": tip_speed, "tip_accel": tip_accel, "swing": swing}
    # a re-plan's path (evenly sampled, with the tip's samples) in kernels, any other in
    # the numpy they were written from
    caps = compiled_caps(s, q, tip, lims, window, **tips)
    if caps is None:
        caps = _numpy_caps(s, q, tip, lims, window, **tips)
    v, accel, jerk, j_path = caps
    if one_period and len(s) > 1 and math.isfinite(j_path):
        period = max(swing, 1e-3)
        reach = max(min(float(v.max()), float(s[-1] - s[0]) / period), 1e-3)
        accel = float(min(accel, reach / period))
        jerk = float(max(j_path, jerk))
    return PathTiming(s=s, v_cap=v, accel=accel, jerk=jerk, end_aware=end_aware)


def _numpy_caps(
    s: np.ndarray,
    q: np.ndarray,
    tip: np.ndarray | None,
    limits: tuple[np.ndarray, np.ndarray, np.ndarray],
    window: float,
    *,
    tip_speed: float,
    tip_accel: float,
    swing: float,
) -> tuple[np.ndarray, float, float, float]:
    """`time_path`'s speed cap and path limits (v, accel, jerk, j_path) in numpy: for
    any path, and the reference `compiled_caps` is held to."""
    qs = smoothed(s, np.asarray(q, dtype=float), window)
    d1, d2, d3 = (np.abs(d) for d in derivatives(s, qs))
    v_lim, a_lim, j_lim = limits
    with np.errstate(divide="ignore", invalid="ignore"):
        a_path = np.where(d1 > 1e-9, 0.5 * a_lim / d1, np.inf).min()
        j_path = np.where(d1 > 1e-9, j_lim / (3.0 * d1), np.inf).min()
        accel = float(min(tip_accel, a_path))
        jerk = float(min(accel / max(swing, 1e-3), j_path))
        v = speed_cap(d1, d2, d3, (v_lim, a_lim, j_lim), accel)
        if tip is not None:
            _, p2, _ = derivatives(s, smoothed(s, np.asarray(tip, dtype=float), window))
            kappa = np.linalg.norm(p2, axis=1)
            v = np.minimum(v, np.sqrt(np.where(kappa > 1e-9, tip_accel / kappa, np.inf)))
    return np.minimum(v, tip_speed), accel, jerk, float(j_path)


def straight_joint_path(
    kin: TipKinematics, q0: np.ndarray, q1: np.ndarray, *, step: float = 0.2
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The straight joint-space move q0 → q1 as `joint_path` returns a path: samples
    every ``step`` metres of the tip's arc length ``s``, the joint positions ``q`` and
    the tip ``p`` (forward kinematics) there."""
    lam = np.linspace(0.0, 1.0, 401)[:, None]
    q = np.asarray(q0, float) + lam * (np.asarray(q1, float) - np.asarray(q0, float))
    p = kin.tips(q)
    cum = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))))
    n = max(2, math.ceil(float(cum[-1]) / step) + 1)
    s = np.linspace(0.0, float(cum[-1]), n)
    resample = lambda x: np.column_stack(  # noqa: E731
        [np.interp(s, cum, x[:, k]) for k in range(x.shape[1])]
    )
    return s, resample(q), resample(p)


def generator_time(timing: PathTiming, dt: float, *, limit: float = 600.0) -> float:
    """Seconds the jerk-limited generator takes along ``timing`` from rest to rest at
    its end, on its own (no tracking lag): the timing's own duration."""
    s = v = a = 0.0
    t = 0.0
    while t < limit:
        s, v, a = timing.step(s, v, a, dt)
        t += dt
        if s >= timing.total - 1e-6 and abs(v) < 1e-6:
            return t
    return math.inf


def path_lower_bound(timing: PathTiming) -> float:
    """Seconds of the time-optimal rest-to-rest motion along ``timing``'s path under its
    speed caps and its path acceleration limit, the jerk limit dropped: a true lower
    bound of every jerk-limited timing that keeps those caps (`generator_time` among
    them), where `generator_time` itself, an online heuristic, is none.

    The classical two passes over the samples: the speed at sample k can be no more than
    its cap, nor more than what accelerating from the previous sample (forward) or
    braking to the next (backward) at ``timing.accel`` allows (``v²`` changes by at most
    ``2a·ds``). Between two samples the speed is under both parabolas through them and
    under the larger of their caps (the interpolated cap lies below it); the time of
    that envelope, accelerate–cruise–brake per segment, is the bound (exact for a
    constant cap: the trapezoid).

    The jerk stays out on purpose: the tip as the tracker drives it does not keep the
    generator's swing-period jerk (the final approach's linear loop, the arrival
    tolerance), and a bound that counted it, e.g. the seven-phase rest-to-rest time of
    the whole length at its fastest cap, came out above the loader's executed first leg
    (4.38 s against 4.20 s)."""
    s = np.asarray(timing.s, dtype=float)
    n = len(s)
    if n < 2 or timing.total <= 0:
        return 0.0
    a = float(timing.accel)
    c2 = np.asarray(timing.v_cap, dtype=float) ** 2
    ds = np.diff(s)
    u = c2.copy()  # v² at the samples
    u[0] = u[-1] = 0.0  # from rest, to rest
    for k in range(1, n):
        u[k] = min(u[k], u[k - 1] + 2.0 * a * ds[k - 1])
    for k in range(n - 2, -1, -1):
        u[k] = min(u[k], u[k + 1] + 2.0 * a * ds[k])
    u0, u1 = u[:-1], u[1:]
    v0, v1 = np.sqrt(u0), np.sqrt(u1)
    cap = np.sqrt(np.maximum(c2[:-1], c2[1:]))
    peak = 0.5 * (u0 + u1 + 2.0 * a * ds)  # v² where the two parabolas meet
    cruising = peak > cap * cap
    vp = np.where(cruising, cap, np.sqrt(peak))
    d_cruise = np.where(cruising, ds - (2.0 * cap * cap - u0 - u1) / (2.0 * a), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        cruise = np.where(d_cruise > 0, d_cruise / vp, 0.0)
    return float(np.sum((2.0 * vp - v0 - v1) / a + cruise))


def lower_bound(q0: np.ndarray, q1: np.ndarray, limits: MotionLimits) -> float:
    """Seconds of the time-optimal rest-to-rest move q0 → q1 under ``limits`` (every
    joint within its speed, acceleration and jerk; obstacles ignored)."""
    q0 = np.asarray(q0, dtype=float)
    q1 = np.asarray(q1, dtype=float)
    n = len(q0)
    if n == 0 or np.allclose(q0, q1, atol=1e-9, rtol=0.0):
        return 0.0
    inp = InputParameter(n)
    inp.current_position = q0.tolist()
    inp.target_position = q1.tolist()
    inp.max_velocity = np.asarray(limits.velocity, float).tolist()
    inp.max_acceleration = np.asarray(limits.acceleration, float).tolist()
    inp.max_jerk = np.asarray(limits.jerk, float).tolist()
    traj = Trajectory(n)
    res = Ruckig(n).calculate(inp, traj)
    if res not in (Result.Working, Result.Finished):
        raise ValueError(f"ruckig could not time the move: {res}")
    return float(traj.duration)


def rest_to_rest_time(distance: float, v: float, a: float, j: float) -> float:
    """Closed form of the time-optimal rest-to-rest move of one joint over ``distance``
    with speed, acceleration and jerk limits (the reference the tests hold
    `lower_bound` to): the seven-phase profile, with its cruise and constant-acceleration
    phases dropped when the distance is too short for them."""
    d = abs(distance)
    if d == 0:
        return 0.0
    # acceleration phase reaching speed v: with or without a constant-acceleration part
    if v * j >= a * a:
        t_acc = v / a + a / j  # time to reach v: jerk a/j, hold, jerk a/j
        d_acc = 0.5 * v * t_acc
    else:
        t_acc = 2.0 * math.sqrt(v / j)
        d_acc = 0.5 * v * t_acc
    if d >= 2.0 * d_acc:
        return 2.0 * t_acc + (d - 2.0 * d_acc) / v
    # no cruise: the peak speed vp < v solves d = vp·t_acc(vp)
    lo, hi = 0.0, v
    for _ in range(200):
        vp = 0.5 * (lo + hi)
        t = vp / a + a / j if vp * j >= a * a else 2.0 * math.sqrt(vp / j)
        if vp * t < d:
            lo = vp
        else:
            hi = vp
    vp = 0.5 * (lo + hi)
    return 2.0 * (vp / a + a / j if vp * j >= a * a else 2.0 * math.sqrt(vp / j))
