"""Time-independent polylines and the follow-the-carrot tracker (thesis §6.2.1–§6.2.2).

A path is an ``(k, 3)`` array of way points; its parameter is the arc length ``s`` from
the first point. Everything here is a pure function of its arguments, so the modes can
keep the only state (the progress ``s``) themselves and tests can check exact numbers.

Algorithm 3 of the thesis, as implemented by :func:`follow_the_carrot`:

1. ``p``: the current tip position.
2. ``c``: the point of the path closest to ``p`` (searched in a window around the last
   progress so that a path that doubles back is followed in order instead of skipping to
   a later part that happens to pass near the tip — one of the limits §7.1.1 reports).
3. look-ahead ``L = L0 + k_L·‖c − p‖``: grows with the deviation, so an operator who
   pushes the tip off the path is pulled back gently along a long chord, not at right
   angles, and the return is smooth when the operator lets go.
4. carrot ``c'`` at ``s + L`` (or ``s − L`` when the progress speed is negative: the
   tracker backs up along the path, which the thesis's tracker could never do).
5. ``v_p = (c' − p)/‖c' − p‖ · k(s)`` with ``k(s)`` the speed profile: it starts at a
   fraction of the cruise speed and accelerates with constant acceleration, cruises, and
   decelerates with constant deceleration to zero at the end of the path (§7.1.1:
   "smoothly accelerate ... smoothly slows down"); the last few centimetres are a linear
   position loop so that the tip settles on the end point instead of chattering.
6./7. adding the operator's velocity and the IK are the mode's job.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sims.jit import IN_1D, IN_2D, dot3, dot_fused, einsum_row3, einsum_rows_known, jitable, kernel


def arc_lengths(path: np.ndarray) -> np.ndarray:
    """Cumulative arc length at each way point, starting at 0.

    The functions below take it as ``cum`` when the caller keeps it (a path's arc
    lengths do not change until it is re-planned, `atvs_study.control.planner.Plan.cum`);
    without it they compute it themselves. Either way the result is the same.
    """
    if isinstance(path, np.ndarray) and path.dtype == np.float64 and path.shape[1:] == (3,):
        return _arc_lengths(path)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    return np.concatenate(([0.0], np.cumsum(seg)))


@kernel(f"f8[::1]({IN_2D})")
def _arc_lengths(path):
    """`arc_lengths` of a path of 3-D points, compiled (every re-plan's new plan, and the
    trackers' paths): each step's length as numpy's norm takes it (the squares added in
    order, then the root), summed in order as cumsum adds them, after a 0."""
    n = path.shape[0]
    cum = np.empty(max(n, 1))  # no points: the 0 alone, as the concatenation gave it
    cum[0] = 0.0
    for i in range(1, n):
        d0 = path[i, 0] - path[i - 1, 0]
        d1 = path[i, 1] - path[i - 1, 1]
        d2 = path[i, 2] - path[i - 1, 2]
        seg = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        cum[i] = seg if i == 1 else cum[i - 1] + seg
    return cum


def clamp(x: float, lo: float, hi: float) -> float:
    """``float(np.clip(x, lo, hi))`` for one number, without numpy's per-call overhead and
    with its exact rules (NaN passes through; ``x`` is kept only if strictly inside, so
    a signed zero at a bound resolves as in numpy)."""
    return float(_clamp(x, lo, hi))


@jitable
def _clamp(x, lo, hi):
    t = x if (x > lo or x != x) else lo
    return t if (t < hi or t != t) else hi


@jitable
def _search_right(a, x):
    """``int(np.searchsorted(a, x, side="right"))`` for a sorted ``a``: how many of its
    elements come before or at ``x`` in numpy's order, which sorts NaN last."""
    lo, hi = 0, a.shape[0]
    while lo < hi:
        mid = (lo + hi) >> 1
        if x < a[mid] or (a[mid] != a[mid] and x == x):
            hi = mid
        else:
            lo = mid + 1
    return lo


@jitable
def _segment(cum, s):
    """The segment index of arc length ``s``: searchsorted, clamped to [0, k − 2]."""
    return min(max(_search_right(cum, s) - 1, 0), cum.shape[0] - 2)


def vnorm(v: np.ndarray) -> float:
    """‖v‖ of a float vector, bit for bit as ``np.linalg.norm(v)`` computes it (√(v·v),
    the same dot product) at a fraction of its per-call cost (per-step code on 3-vectors)."""
    return math.sqrt(v.dot(v))


def distance(a: np.ndarray, b: np.ndarray) -> float:
    """``vnorm(a - b)`` of two float 3-vectors, bit for bit, in one compiled call."""
    return _distance(a, b, dot_fused())


def distance_at(path: np.ndarray, s: float, p: np.ndarray, *, cum: np.ndarray) -> float:
    """``vnorm(point_at(path, s, cum=cum) - p)`` for a 3-D path, bit for bit, in one call."""
    return _distance_at(path, cum, s, p, dot_fused())


# the work cycle's progress measures two distances every period of a leg, the period's
# tip speed one more every period; numpy's subtraction and dot cost more than the sums
@kernel(f"f8({IN_1D}, {IN_1D}, b1)")
def _distance(a, b, fused):
    """`distance`: the difference, then its norm by numpy's dot as this host adds it
    (`sims.jit.dot_fused`)."""
    d0, d1, d2 = a[0] - b[0], a[1] - b[1], a[2] - b[2]
    return math.sqrt(dot3(fused, d0, d1, d2, d0, d1, d2))


@kernel(f"f8({IN_2D}, {IN_1D}, f8, {IN_1D}, b1)")
def _distance_at(path, cum, s, p, fused):
    """`distance_at`: `point_at`'s point (`_point`), then as `_distance`."""
    q = _point(path, cum, s)
    d0, d1, d2 = q[0] - p[0], q[1] - p[1], q[2] - p[2]
    return math.sqrt(dot3(fused, d0, d1, d2, d0, d1, d2))


@jitable
def _norm3(x0, x1, x2):
    """`vnorm` of the 3-vector (x0, x1, x2) in a kernel: numpy's dot of a 3-vector adds
    the squares in order (its leading zero cannot change a sum of squares)."""
    return math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)


@jitable
def _min2(a, b):
    """Python's ``min(a, b)``: ``a`` unless ``b`` is smaller (NaN and ±0 as Python has them)."""
    return b if b < a else a


@jitable
def _max2(a, b):
    """Python's ``max(a, b)``: ``a`` unless ``b`` is larger."""
    return b if b > a else a


def length(path: np.ndarray, *, cum: np.ndarray | None = None) -> float:
    return float((arc_lengths(path) if cum is None else cum)[-1])


def point_at(path: np.ndarray, s: float, *, cum: np.ndarray | None = None) -> np.ndarray:
    """The point at arc length ``s`` (clamped to the path's ends)."""
    if cum is None:
        cum = arc_lengths(path)
    return _point_at(path, cum, s)


# point_at and tangent_at run 2–4 times a control period in every automated mode; as
# kernels they cost a fifth of their numpy (issue 21)
@kernel(f"f8[::1]({IN_2D}, {IN_1D}, f8)")
def _point_at(path, cum, s):
    return _point(path, cum, s)


@jitable
def _point(path, cum, s):
    s = _clamp(s, 0.0, cum[cum.shape[0] - 1])
    i = _segment(cum, s)
    seg = cum[i + 1] - cum[i]
    f = 0.0 if seg <= 0 else (s - cum[i]) / seg
    out = np.empty(path.shape[1])
    for k in range(path.shape[1]):
        out[k] = path[i, k] + f * (path[i + 1, k] - path[i, k])
    return out


def tangent_at(path: np.ndarray, s: float, *, cum: np.ndarray | None = None) -> np.ndarray:
    """Unit direction of travel at arc length ``s`` (the first non-degenerate segment's at 0)."""
    if cum is None:
        cum = arc_lengths(path)
    return _tangent_at(path, cum, s)


@kernel(f"f8[::1]({IN_2D}, {IN_1D}, f8)")
def _tangent_at(path, cum, s):
    s = _clamp(s, 0.0, cum[cum.shape[0] - 1])
    i = _segment(cum, s)
    m, w = path.shape
    d = np.empty(w)
    # this segment, the ones after it, then back from the one before it
    for step in range(m - 1):
        j = i + step if i + step < m - 1 else m - 2 - step
        if j < 0:
            break
        n2 = 0.0  # d·d summed in order, as numpy's dot of a 3-vector (`vnorm`)
        for k in range(w):
            d[k] = path[j + 1, k] - path[j, k]
            n2 += d[k] * d[k]
        n = math.sqrt(n2)
        if n > 1e-12:
            return d / n
    return np.zeros(w)


def segment_index(path: np.ndarray, s: float, *, cum: np.ndarray | None = None) -> int:
    """Index of the segment that contains arc length ``s``."""
    return _segment_of(arc_lengths(path) if cum is None else cum, s)


@kernel(f"i8({IN_1D}, f8)")
def _segment_of(cum, s):
    return _segment(cum, s)


@dataclass(frozen=True)
class Segments:
    """What `closest_point` needs of a path that does not depend on the point: each
    segment's start ``a``, direction ``d``, ``d·d`` and arc lengths. A path is searched
    twice every control period (task progress, tracker) and only changes when it is
    re-planned, so a `Plan` keeps these with it (`Plan.segments`)."""

    a: np.ndarray  # (k − 1, 3)
    d: np.ndarray  # (k − 1, 3)
    pos: np.ndarray  # d·d > 0
    dd_safe: np.ndarray  # d·d, 1 where it is 0 (divide only where defined)
    c0: np.ndarray  # arc length at each segment's start
    c1: np.ndarray  # … and end
    seg: np.ndarray  # c1 − c0
    good: np.ndarray  # seg > 0
    seg_safe: np.ndarray  # seg, 1 where it is 0
    total: float  # cum[−1]
    table: np.ndarray  # (k − 1, 13) the columns `_closest` reads: a, d, dd_safe, c0, c1,
    # seg, seg_safe, pos, good (one array: a kernel's arguments each cost a type check)
    # the last point `feet` was asked for and its answer, as one tuple (replaced whole, so
    # a reader never pairs one point with another's answer)
    _last: list[tuple[bytes, np.ndarray] | None] = field(
        default_factory=lambda: [None], compare=False, repr=False
    )

    def feet(self, p: np.ndarray) -> np.ndarray:
        """Each segment's foot numerator (p − a)·d for the float64 point ``p`` (3,),
        numpy's einsum (whose order of summation a kernel could not promise to repeat).
        The task's progress and the tracker search the same path from the same tip every
        control period, so the last point's answer is kept and given again for a point
        with the same bytes; it is shared, not to be written."""
        key = p.tobytes()
        last = self._last[0]
        if last is not None and last[0] == key:
            return last[1]
        if einsum_rows_known():  # the einsum's own sums, compiled (`_feet`)
            along = _feet(self.table, p)
        else:
            along = np.einsum("ij,ij->i", p - self.a, self.d)
        self._last[0] = (key, along)
        return along


@kernel(f"f8[::1](f8[:, ::1], {IN_1D})")
def _feet(table, p):
    """`Segments.feet` compiled (issue 21: once a control period of every automated leg,
    where the einsum's call cost more than its sums): (p − a)·d of each segment, a and d
    read from ``table``, the products summed as numpy's einsum sums a row of three here
    (`sims.jit.einsum_row3`)."""
    out = np.empty(table.shape[0])
    for i in range(table.shape[0]):
        q0, q1, q2 = p[0] - table[i, 0], p[1] - table[i, 1], p[2] - table[i, 2]
        out[i] = einsum_row3(q0, q1, q2, table[i, 3], table[i, 4], table[i, 5])
    return out


def segments(path: np.ndarray, cum: np.ndarray | None = None) -> Segments:
    """The `Segments` of ``path`` (``cum``: its `arc_lengths`)."""
    if cum is None:
        cum = arc_lengths(path)
    a = path[:-1]
    d = path[1:] - a
    c0, c1 = cum[:-1], cum[1:]
    seg = c1 - c0
    dd = np.einsum("ij,ij->i", d, d)
    pos = dd > 0
    good = seg > 0
    dd_safe, seg_safe = np.where(pos, dd, 1.0), np.where(good, seg, 1.0)
    table = np.column_stack([a, d, dd_safe, c0, c1, seg, seg_safe, pos, good])
    return Segments(
        a=a,
        d=d,
        pos=pos,
        dd_safe=dd_safe,
        c0=c0,
        c1=c1,
        seg=seg,
        good=good,
        seg_safe=seg_safe,
        total=float(cum[-1]),
        table=table,
    )


def closest_point(
    path: np.ndarray,
    p: np.ndarray,
    *,
    s_min: float = -np.inf,
    s_max: float = np.inf,
    cum: np.ndarray | None = None,
    segs: Segments | None = None,
) -> tuple[np.ndarray, float]:
    """The point of the path closest to ``p`` within arc lengths ``[s_min, s_max]``.

    Returns ``(point, s)``. Ties go to the smallest ``s`` so the result is deterministic.
    ``segs``: the path's `segments`, when the caller keeps them (same result).
    """
    p = np.asarray(p, dtype=float)
    if segs is None:
        segs = segments(path, cum)
    # f: each segment's parameter of the foot of ``p`` (`Segments.feet`)
    along = segs.feet(p)
    return _closest(path, along, p, segs.table, float(s_min), float(s_max))


@kernel(f"Tuple((f8[::1], f8))({IN_2D}, f8[:], {IN_1D}, f8[:, ::1], f8, f8)")
def _closest(path, along, p, table, s_min, s_max):
    return _nearest(path, along, p, table, s_min, s_max)


@jitable
def _nearest(path, along, p, table, s_min, s_max):
    """The compiled rest of `closest_point` (``along``: its einsum): a path of one point is
    that point; otherwise the window [s_min, s_max] is clipped to the path, and each
    segment's foot parameter ``along / d·d`` is clipped to [0, 1] and to the part of the
    segment inside the window (numpy's clip, `clamp`). Then its distance to ``p`` (segments
    outside the window at infinity) and the nearest one, the first of equal ones
    (np.argmin, which also takes the first NaN); ``table``: `Segments.table`. Returns
    (point, s)."""
    if path.shape[0] == 1:
        return path[0].copy(), 0.0
    s_min = _max2(s_min, 0.0)
    s_max = _min2(s_max, table[table.shape[0] - 1, 8])  # the last segment's end: cum[−1]
    if s_max < s_min:
        s_min = s_max
    best, i_best, f_best = np.inf, 0, 0.0
    for i in range(table.shape[0]):
        a0, a1, a2 = table[i, 0], table[i, 1], table[i, 2]
        d0, d1, d2 = table[i, 3], table[i, 4], table[i, 5]
        dd_safe, c0, c1, seg_safe = table[i, 6], table[i, 7], table[i, 8], table[i, 10]
        good = table[i, 12] != 0.0
        f = along[i] / dd_safe if table[i, 11] != 0.0 else 0.0
        lo = _clamp((s_min - c0) / seg_safe if good else 0.0, 0.0, 1.0)
        hi = _clamp((s_max - c0) / seg_safe if good else 0.0, 0.0, 1.0)
        f = _clamp(f, lo, hi)
        r0, r1, r2 = a0 + f * d0 - p[0], a1 + f * d1 - p[1], a2 + f * d2 - p[2]
        dist = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2) if (c1 >= s_min and c0 <= s_max) else np.inf
        if i == 0 or (best == best and (dist < best or dist != dist)):
            best, i_best, f_best = dist, i, f
    i, f = i_best, f_best
    point = np.empty(3)
    for k in range(3):
        point[k] = table[i, k] + f * table[i, 3 + k]
    return point, table[i, 7] + f * table[i, 9]


@dataclass(frozen=True, kw_only=True)
class SpeedProfile:
    """Cruise speed with constant acceleration at the start and deceleration at the end.

    ``start_fraction`` of the cruise speed is available at ``s = 0`` so the tracker starts
    moving at all; ``settle`` (s) is the time constant of the final linear approach.
    """

    cruise: float = 0.5  # m/s
    accel: float = 0.5  # m/s²
    decel: float = 0.5  # m/s²
    start_fraction: float = 0.15
    settle: float = 0.3  # s

    def __post_init__(self) -> None:
        if self.cruise < 0 or self.accel <= 0 or self.decel <= 0 or self.settle <= 0:
            raise ValueError("SpeedProfile: cruise >= 0, accel, decel and settle > 0")

    def speed(self, s_from_start: float, to_go: float, scale: float = 1.0) -> float:
        """Speed after ``s_from_start`` metres with ``to_go`` metres (≥ 0) left.

        ``scale`` multiplies the cruise speed (an operator asking to go faster or slower
        along the path); the start and end ramps keep their accelerations.
        """
        return float(
            _profile_speed(
                self.cruise, self.accel, self.decel, self.start_fraction, self.settle,
                s_from_start, to_go, scale,
            )
        )  # fmt: skip


@jitable
def _profile_speed(cruise, accel, decel, start_fraction, settle, s_from_start, to_go, scale):
    """`SpeedProfile.speed` on the profile's fields (the tracker's kernel runs it too)."""
    cruise = cruise * _max2(scale, 0.0)
    v0 = start_fraction * cruise
    up = math.sqrt(v0 * v0 + 2.0 * accel * _max2(s_from_start, 0.0))
    to_go = _max2(to_go, 0.0)
    down = _min2(math.sqrt(2.0 * decel * to_go), to_go / settle)
    return _min2(_min2(cruise, up), down)  # Python's min(cruise, up, down)


@dataclass(frozen=True, kw_only=True)
class Carrot:
    """One tracker step: the velocity toward the carrot and the points that made it."""

    velocity: np.ndarray  # (3,) v_p, m/s
    closest: np.ndarray  # (3,) c
    carrot: np.ndarray  # (3,) c'
    s: float  # arc length of c (the progress)
    deviation: float  # ‖c − p‖
    lookahead: float  # L


# Twelve parameters: algorithm 3's inputs (path, point, speed profile, look-ahead law)
# plus keyword-only state a caller carries between control steps (progress hint, search
# window, direction, the path's precomputed segments); grouping them would hide which
# step of the algorithm reads which.
def follow_the_carrot(
    path: np.ndarray,
    p: np.ndarray,
    *,
    profile: SpeedProfile,
    lookahead_min: float = 0.3,
    lookahead_gain: float = 1.5,
    s_hint: float | None = None,
    window: float = 1.0,
    direction: float = 1.0,
    cum: np.ndarray | None = None,
    segs: Segments | None = None,
    travelled_before: float = 0.0,
    speed: float | None = None,
    end_loop: bool = False,
) -> Carrot:
    """Algorithm 3, steps 1–5 (see the module docstring).

    ``s_hint`` is the previous progress; the closest point is searched within
    ``[s_hint − window − e, s_hint + window + e]`` (``e`` = distance of ``p`` from the
    previous closest point) so progress cannot jump to a distant part of the path.
    ``direction`` scales the profile's speed: 1 = forward at cruise, 0 = hold position on
    the path, negative = back up toward the start. ``cum``: the path's `arc_lengths`,
    ``segs`` its `segments` (both optional; the same result). ``travelled_before``: arc
    length already covered on earlier paths of the same move (a re-plan from the moving
    tip), added to the start ramp's distance going forward. ``speed``: the tip speed to
    move at, from a path timed elsewhere (`atvs_study.control.timing`), instead of the
    profile's; the profile's final linear approach still settles the tip on the end.
    ``end_loop``: on that approach the timed speed is also capped by the linear
    approach's (``to_go / settle``): a timed speed that has not come down by the time
    the tip reaches the end (its generator, re-started from the tip's progress every
    period, found too little room left to stop in) would drive the tip at that speed
    into a point centimetres away, back and forth across it every period.
    """
    p = np.asarray(p, dtype=float)
    if cum is None:
        cum = arc_lengths(path)
    if segs is None:
        segs = segments(path, cum)
    # the one numpy step (`Segments.feet`): the foot parameters do not depend on the
    # window, and the task's progress has asked for this tip's already
    along = segs.feet(p)
    v, c, target, s, e, lookahead = _carrot(
        path, cum, segs.table, along, p,
        s_hint is not None, 0.0 if s_hint is None else float(s_hint), float(window),
        float(lookahead_min), float(lookahead_gain), float(direction), float(travelled_before),
        speed is not None, 0.0 if speed is None else float(speed), bool(end_loop),
        profile.cruise, profile.accel, profile.decel, profile.start_fraction, profile.settle,
    )  # fmt: skip
    return Carrot(velocity=v, closest=c, carrot=target, s=s, deviation=e, lookahead=lookahead)


# the tracker runs every period of every automated mode; its numpy and Python around the
# kernels it calls cost more than they do (issue 21)
@kernel(
    f"Tuple((f8[::1], f8[::1], f8[::1], f8, f8, f8))({IN_2D}, {IN_1D}, f8[:, ::1], f8[:],"
    f" {IN_1D}, b1, f8, f8, f8, f8, f8, f8, b1, f8, b1, f8, f8, f8, f8, f8)"
)
def _carrot(
    path, cum, table, along, p, hinted, s_hint, window, lookahead_min, lookahead_gain,
    direction, travelled_before, timed, speed, end_loop,
    cruise, accel, decel, start_fraction, settle,
):  # fmt: skip
    """`follow_the_carrot` past its einsum (``along``), compiled: the arguments are its
    own, ``hinted``/``timed`` saying whether ``s_hint``/``speed`` were given, and the
    profile's fields."""
    total = cum[cum.shape[0] - 1]
    if hinted:
        q = _point(path, cum, s_hint)
        e_prev = _norm3(q[0] - p[0], q[1] - p[1], q[2] - p[2])
        w = window + e_prev
        c, s = _nearest(path, along, p, table, s_hint - w, s_hint + w)
    else:
        c, s = _nearest(path, along, p, table, -np.inf, np.inf)
    e = _norm3(c[0] - p[0], c[1] - p[1], c[2] - p[2])
    lookahead = lookahead_min + lookahead_gain * e
    forward = direction >= 0
    s_carrot = _min2(s + lookahead, total) if forward else _max2(s - lookahead, 0.0)
    target = _point(path, cum, s_carrot)
    delta = target - p
    dist = _norm3(delta[0], delta[1], delta[2])
    # Remaining distance: along the path to the end we are heading for, plus how far the
    # tip is from the carrot once the carrot sits on that end.
    to_go = (total - s) if forward else s
    at_end = s_carrot >= total - 1e-12 if forward else s_carrot <= 1e-12
    if at_end:
        to_go = dist
    travelled = s + travelled_before if forward else total - s
    if not timed:
        speed = _profile_speed(
            cruise, accel, decel, start_fraction, settle, travelled, to_go, abs(direction)
        )
    elif at_end:
        # the last stretch: the timed speed, but never below the profile's start speed on
        # the final linear approach, so a tip the timing has stopped just short (a grapple
        # set down on a log) is still pressed onto the end point
        creep = start_fraction * cruise
        settled = to_go / settle
        speed = _max2(_min2(speed, settled) if end_loop else speed, _min2(settled, creep))
    v = delta / dist * speed if dist > 1e-9 else np.zeros(3)
    return v, c, target, s, e, lookahead
