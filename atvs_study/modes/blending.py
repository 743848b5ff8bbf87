"""`blending` — interaction with the reference values (thesis §6.1, first test of §7.1.1).

The automation gives joint-velocity references by the state of the task: for each leg
(up from the current store, move to the target, down into it) it heads for the end of
the current path segment, slowing smoothly toward the end of the leg. The operator's
references are added to the automation's before the PID controllers.

``feedback = false`` (§6.1.1): the automation is open loop with respect to the operator.
   It moves along the planned segment in the segment's direction, whatever the operator
   does ("blindly gives velocity references according to the state"); only the state
   changes, the progress along the path and the slow-down read the grapple position.
   The progress follows the tip continuously (the task moves it toward the closest point
   no faster than the tip moves), so a tip pushed beside a corner does not make the
   blind reference jump across it.
   Near a way point it turns toward the next segment over a short stretch (it aims
   `ROUNDING` seconds of travel ahead along the path) instead of jumping there: the new
   paths have corners a fixed direction per segment would turn into steps of every
   joint's reference.
   That turn cuts the corner, and the progress crosses onto the next segment while the
   tip is still beside its line. Up to ``blend_version`` 1 the segment's direction then
   kept that cut to the segment's end: into the last segment, the descent onto the
   place, the loader's load came down 0.12–0.16 m short of the place point with nobody
   at the sticks (its poles leave a 3.0–3.5 m log 0.2–0.4 m each side; it hit the near
   one in half of a dry run's trials), and the leg, which arrives only within
   ``arrive_tol`` of its end, ended by stalling. From version 2 the automation takes
   back on the last segment the offset from its line that the tip had as the progress
   came onto it (`rejoin`): it steers the offset, less the part its own motion has
   already taken back since, out over `ROUNDING` seconds of travel. It reads the tip
   once, as the progress changes segment; what the operator's stick does on the
   segment after that it still does not see, so a push there stays where it put the tip.
   Along the move it was still blind: the tip, lagging the automation's chord toward the
   turn of the planner's arc, ran 0.5–0.9 m inside it with nobody at the sticks, toward
   the forwarder's gate, and the log came within 5 cm of the gate in 17 of 24 blending
   trials of a seeded dry run and struck it in 5–6. From version 3 it takes back, in the
   same way, at every segment change the offset from the new segment's line the tip has
   as the progress comes onto it, not only onto the last. It still reads the tip only at
   a segment change and stays blind between changes (§6.1.1): the planner's arcs are cut
   into segments 0.1–0.15 m long, so on them the tip is read every 0.1 m or so of
   progress, on a long straight segment once; and it takes back a push of the
   operator's at the next change as it takes back its own drift. What it steers out
   turns onto a new reading no faster than the rounding turns a corner (one period's
   travel per period), so an offset a push left, read at the first change after the
   hand-back, is no step in the references. It also counts the task's swing damping
   while the log is lowered (`Task.tip_extra`) as its own motion: uncounted, the
   damping of a swing about a rest estimate a few cm off walked the tip 0.2-0.35 m off
   the descent, and the log came down 0.1 m from the gate.
``feedback = true`` (§6.1.2): the automation re-aims from where the tip is every period
   (at the same point ahead along the path),
   and it is told the operator's reference, so it does not treat the operator's action as
   a disturbance: per joint the automation gives way by as much as the operator asks
   for, ``a' = sign(a)·max(|a| − |op|, 0)`` — where they agree the sum is the larger of
   the two (no overspeed by adding), where they disagree it stops pushing against an
   operator who pushes at least as hard.

Gain law (smooth hand-over, §6.1.2 last paragraph, §7.1.1 "gains ... can depend on the
magnitude of the operator's joystick movements"):

    δ        operator's deflection: the largest motion-axis deflection, 0..1
    a*(δ)    = S((δ − δ0)/(δ1 − δ0)),  S(x) = 3x² − 2x³ on [0, 1] (0 below, 1 above)
    α(t)     = α(t−h) moved toward a*(δ) by at most h/T_take per period when rising and
               h/T_hand when falling: the operator's authority share, reported as-is
    qd_ref   = op_eff + (1 − α)·auto

so the automation's gain ``1 − α`` goes smoothly from 1 (operator hands off) to 0 (full
deflection δ ≥ δ1: the operator has the machine alone). The operator's own reference is
never attenuated while the operator is on the stick (``op_eff = op``); when the stick
returns to centre the last reference fades out with the authority,
``op_eff = op_last·α/α_release``, so that a stick that snaps back in one period still gives
references without a step, and the automation takes over in ``T_hand·α_release``
seconds. With no leg running the operator simply drives (α = 1). The rotator is blended
the same way; the claws are always the operator's.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from atvs_study.control.trajectory import (
    SpeedProfile,
    _max2,
    _min2,
    _point,
    _profile_speed,
    _segment,
)
from atvs_study.modes.base import AUTOMATION, COMMON, Automation, Blend, CraneJoints
from atvs_study.modes.params import ModeSpec, ParamSpec, ParamValue
from atvs_study.modes.stick_layout import OperatorRef
from sims.base import Observation
from sims.jit import IN_1D, IN_2D, dot3, dot_fused, jitable, kernel

SPEC = ModeSpec(
    name="blending",
    summary="operator and automation references added before the PIDs (§6.1), "
    "deflection-dependent gains",
    params=COMMON
    + AUTOMATION
    + (
        ParamSpec(
            name="feedback",
            default=False,
            doc="the automation re-aims and is told the operator's reference (§6.1.2)",
        ),
        ParamSpec(
            name="blend_version",
            default=3,
            minimum=1,
            maximum=3,
            recorded=1,
            doc="3: without feedback, at every segment change the automation takes back the "
            "offset from the new segment's line that the tip had as the progress came onto "
            "it, read once there (the tip ran 0.5-0.9 m inside the forwarder's arc toward "
            "its gate with 2); "
            "2: on a leg's last segment only (the descent to the pick or "
            "place point) the automation takes back the offset from the segment's line "
            "that the tip had as the progress came onto it (the rounded corner's cut); "
            "1: the segment's direction to its end, the cut kept (0.16 m beside the "
            "loader's place point; before issue 15)",
        ),
        ParamSpec(
            name="deflection_start",
            default=0.1,
            minimum=0.0,
            maximum=0.9,
            doc="deflection δ0 below which the automation keeps full gain",
        ),
        ParamSpec(
            name="deflection_full",
            default=0.8,
            minimum=0.1,
            maximum=1.0,
            doc="deflection δ1 at which the operator has full authority",
        ),
        ParamSpec(
            name="takeover_time",
            default=0.15,
            unit="s",
            minimum=0.0,
            maximum=5.0,
            doc="authority may rise from 0 to 1 in no less than this",
        ),
        ParamSpec(
            name="handback_time",
            default=0.8,
            unit="s",
            minimum=0.01,
            maximum=10.0,
            doc="authority falls from 1 to 0 in this after the operator lets go",
        ),
    ),
)


# How far ahead along the path the automation aims: ROUNDING seconds of travel, at least
# CORNER_MIN metres. It turns each corner over that stretch (the tip cuts it by at most
# a fraction of it) instead of at the way point.
ROUNDING, CORNER_MIN = 0.6, 0.2


def smoothstep(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


def target_authority(deflection: float, start: float, full: float) -> float:
    """a*(δ) of the gain law."""
    if full <= start:
        return 1.0 if deflection > start else 0.0
    return smoothstep((deflection - start) / (full - start))


def rate_limit(
    current: float, target: float, dt: float, rise_time: float, fall_time: float
) -> float:
    """Move ``current`` toward ``target`` at most dt/rise_time up or dt/fall_time down."""
    if target > current:
        step = np.inf if rise_time <= 0 else dt / rise_time
        return min(target, current + step)
    step = np.inf if fall_time <= 0 else dt / fall_time
    return max(target, current - step)


@jitable
def across(v: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The part of ``v`` across the unit direction ``u`` (3-vectors): v − (v·u)·u, the dot
    product summed from zero as numpy sums a 3-vector's here (Python runs this as written,
    `_steered` compiles it in)."""
    d = 0.0 + v[0] * u[0] + v[1] * u[1] + v[2] * u[2]
    return np.array([v[0] - d * u[0], v[1] - d * u[1], v[2] - d * u[2]])


def rejoin(along: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """The blind direction on a segment with ``offset`` still to take back: the chord
    ``along`` the segment (the way point ahead from the progress point) less the offset,
    so the tip closes it over the chord's length."""
    return along - offset


@jitable
def toward(current: np.ndarray, target: np.ndarray, step: float) -> np.ndarray:
    """``current`` moved toward ``target`` by at most ``step`` (Euclidean; none when
    ``step`` ≤ 0). 3-vectors; ‖gap‖ as `vnorm` computes it."""
    gap = target - current
    n = math.sqrt(gap[0] * gap[0] + gap[1] * gap[1] + gap[2] * gap[2])
    step = 0.0 if 0.0 > step else step  # Python's max(step, 0.0)
    if n <= step:
        return target.copy()
    return current + gap * (step / n)


@kernel("f8[::1](f8[::1], f8[::1], f8[::1], f8)")
def _steered(steer, offset, u, step):
    """blend_version 3's steering toward the offset on segment direction ``u``, compiled
    (issue 21: every period of a blended leg): `toward` from the part of ``steer`` across
    ``u`` to the offset's, by at most ``step``."""
    return toward(across(steer, u), across(offset, u), step)


def yield_to_operator(auto: np.ndarray, op: np.ndarray) -> np.ndarray:
    """§6.1.2: per joint the automation gives way by as much as the operator asks for,
    ``sign(a)·max(|a| − |op|, 0)``. Where they agree the sum is then the larger of the
    two (no overspeed by adding); where they disagree the automation stops pushing
    against an operator who pushes at least as hard. Continuous in ``op``, so the
    operator's reference fading out at hand-back brings the automation back without a step.
    """
    return np.sign(auto) * np.maximum(np.abs(auto) - np.abs(op), 0.0)


class Blending:
    def __init__(self, machine: CraneJoints, params: Mapping[str, ParamValue]) -> None:
        self.machine = machine
        self.feedback = bool(params["feedback"])
        self.d0 = float(params["deflection_start"])
        self.d1 = float(params["deflection_full"])
        self.t_take = float(params["takeover_time"])
        self.t_hand = float(params["handback_time"])
        # blend_version 2 without feedback: the last segment's offset still to take back
        # (module docstring), and the path it belongs to; from 3 every segment's, and the
        # segment it belongs to
        version = int(params["blend_version"])
        self.rejoins = version >= 2 and not self.feedback
        self.every_segment = self.rejoins and version >= 3
        self._offset = np.zeros(3)
        self._offset_path: np.ndarray | None = None
        self._offset_segment = -1
        self._steer = np.zeros(3)  # version 3: the part of the offset being steered out
        self._v_auto = np.zeros(3)  # the tip velocity the automation asked for
        self._u_last = np.zeros(3)  # the direction of the segment being rejoined
        self.profile = SpeedProfile(
            cruise=float(params["speed"]),
            accel=float(params["accel"]),
            decel=float(params["accel"]),
        )
        self.alpha = 1.0
        self._op_last = np.zeros(machine.n)
        self._alpha_release = 1.0
        self._touching = False

    def arbitrate(self, op: OperatorRef, obs: Observation, auto: Automation) -> Blend:
        m = self.machine
        motion = op.qd.copy()
        motion[m.claw] = 0.0
        claw = op.qd - motion
        if not auto.running or auto.leg is None:
            self.alpha, self._touching = 1.0, op.deflection > 0
            self._op_last = motion
            qd = m.limit(op.qd)
            return Blend(qd_ref=qd, operator_ref=op.qd, automation_ref=np.zeros(m.n), authority=1.0)
        a_ref = self._automation(obs, auto) + auto.extra
        a_ref[m.claw] = 0.0
        target = target_authority(op.deflection, self.d0, self.d1)
        self.alpha = rate_limit(self.alpha, target, auto.dt, self.t_take, self.t_hand)
        if self._offset_path is not None:
            # what the automation's own share of the blend takes back of the offset; the
            # operator's share is not counted: the automation does not see it. From
            # version 3 its own share includes the tip motion of the task's swing damping
            # (`Task.tip_extra`), which it asked for too: uncounted, a damping that acts
            # on a rest estimate a few cm off walks the tip 0.2-0.35 m off the descent
            own = self._v_auto
            extra = auto.task.tip_extra(obs) if self.every_segment else None
            if extra is not None:
                own = own + extra
            self._offset = self._offset + (1.0 - self.alpha) * auto.dt * across(own, self._u_last)
        touching = op.deflection > 0
        if touching:
            op_eff = motion
            self._op_last = motion
        else:
            if self._touching:
                self._alpha_release = max(self.alpha, 1e-9)
            op_eff = self._op_last * min(self.alpha / self._alpha_release, 1.0)
        self._touching = touching
        if self.feedback:
            a_ref = yield_to_operator(a_ref, op_eff)
        qd = m.limit(op_eff + (1.0 - self.alpha) * a_ref + claw)
        return Blend(
            qd_ref=qd,
            operator_ref=op_eff + claw,
            automation_ref=a_ref,
            authority=float(self.alpha),
        )

    def _automation(self, obs: Observation, auto: Automation) -> np.ndarray:
        """Head for the end of the current segment; slow down toward the end of the leg
        (at the leg's timed speed, `Leg.speed`, when the task timed its path). The
        direction, the speed and blend_version 2/3's offset to take back are one kernel
        (`_direction`); what it did with the offset's bookkeeping comes back as a code."""
        leg = auto.leg
        assert leg is not None
        path = leg.path
        p = self.profile
        v = np.empty(3)
        i, kept = _direction(
            path, leg.cum, leg.s, obs.tip, leg.command, leg.timing is not None,
            p.cruise, p.accel, p.decel, p.start_fraction, p.settle,
            self.feedback, self.rejoins, self.every_segment, auto.dt,
            self._offset_path is not path, self._offset_segment,
            self._steer, self._offset, self._u_last, v, dot_fused(),
        )  # fmt: skip
        if kept == _OFFSET_DROPPED:
            self._offset_path = None
        elif kept == _OFFSET_KEPT:
            self._offset_path, self._offset_segment = path, i
        self._v_auto = v
        return self.machine.ik(obs, v)


# `_direction`'s word on the rejoined offset: not looked at (feedback, or version 1), let
# go (version 2 off the last segment), or kept for the segment it returns
_OFFSET_UNTOUCHED, _OFFSET_DROPPED, _OFFSET_KEPT = 0, 1, 2


@jitable
def _quotient(a, b):
    """``a / b`` as numpy divides (IEEE: ±inf or NaN by zero) where a kernel, as Python,
    would raise."""
    if b != 0.0:
        return a / b
    if a == 0.0 or a != a or b != b:
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


# the blended leg's automation direction every period of blending (issue 21): two
# `point_at`s, three norms and the rejoin's steering were ~20 numpy calls
@kernel(
    f"Tuple((i8, i8))({IN_2D}, {IN_1D}, f8, {IN_1D}, f8, b1, f8, f8, f8, f8, f8, b1, b1, b1,"
    " f8, b1, i8, f8[::1], f8[::1], f8[::1], f8[::1], b1)"
)
def _direction(
    path, cum, s, tip, command, timed, cruise, accel, decel, start_fraction, settle,
    feedback, rejoins, every_segment, dt, new_path, offset_segment, steer, offset, u_last,
    v, fused,
):  # fmt: skip
    """`Blending._automation`'s tip velocity into ``v`` and its rejoin state (``steer``,
    ``offset``, ``u_last``, written in place; ``new_path``: the offset was read on
    another path, ``offset_segment`` the segment it was read on), in the operations of
    the numpy and Python it replaced: the segment as `segment_index`, the distances and
    the end test by numpy's dot as this host adds it (``fused``, `sims.jit.dot_fused`),
    the profile as `SpeedProfile.speed`, Python's min/max, numpy's elementwise division.
    Returns (segment, what became of the offset: `_OFFSET_*`)."""
    last = path.shape[0] - 2
    i = _segment(cum, s)
    e0, e1, e2 = path[i + 1, 0], path[i + 1, 1], path[i + 1, 2]
    to_go = cum[cum.shape[0] - 1] - s
    if i == last:
        d0, d1, d2 = e0 - tip[0], e1 - tip[1], e2 - tip[2]
        to_go = math.sqrt(dot3(fused, d0, d1, d2, d0, d1, d2))
    if timed:  # the path timed to the joints' limits by the task
        speed = _min2(command, to_go / settle) if i == last else command
    else:
        speed = _profile_speed(cruise, accel, decel, start_fraction, settle, s, to_go, 1.0)
    ahead = _point(path, cum, s + _max2(CORNER_MIN, ROUNDING * speed))
    kept = _OFFSET_UNTOUCHED
    if feedback:
        d = ahead - tip
    else:
        d = ahead - _point(path, cum, s)  # blind to where the operator put it
        if rejoins:
            if i != last and not every_segment:
                kept = _OFFSET_DROPPED
            else:
                u = path[i + 1] - path[i]
                n = math.sqrt(dot3(fused, u[0], u[1], u[2], u[0], u[1], u[2]))
                for k in range(3):
                    u_last[k] = _quotient(u[k], n)
                if new_path or offset_segment != i:
                    if new_path:
                        steer[:] = 0.0
                    off = across(tip - path[i], u_last)
                    offset[:] = off
                kept = _OFFSET_KEPT
                if not every_segment:
                    d = d - across(offset, u_last)
                else:
                    steer[:] = toward(across(steer, u_last), across(offset, u_last), speed * dt)
                    d = d - steer
        if i == last:
            a0, a1, a2 = e0 - tip[0], e1 - tip[1], e2 - tip[2]
            b0, b1, b2 = e0 - path[i, 0], e1 - path[i, 1], e2 - path[i, 2]
            if dot3(fused, a0, a1, a2, b0, b1, b2) <= 0:
                d = np.zeros(3)  # past the end of the last segment: stop
    n = math.sqrt(dot3(fused, d[0], d[1], d[2], d[0], d[1], d[2]))
    for k in range(3):
        v[k] = d[k] / n * speed if n > 1e-9 else 0.0
    return i, kept
