"""The jerk-limited braking `atvs_study.control.timing` looks ahead with, compiled.

Every control period the path's generator (`PathTiming.step_lead`) looks over the
samples ahead for the slower stretch it must start braking for now (`_least_room`), and
reads its speed cap between two samples (`_interp`); in numpy that cost as much as the
rest of the period's timing (issue 21 (b): 23–31 µs a call, 1.5–1.9 µs compiled). The
braking's own formulas (`stop_distance`, `brake_to`, `stop_acceleration`) are plain
functions Python calls as written and the kernel compiles in (`sims.jit.jitable`),
term for term the numpy and Python they replaced (`test_timing`). They live apart from
`timing` because numba keeps a kernel's module alive to the end of the process, and
ruckig's objects in that one would outlive ruckig's own check at exit (`test_jit`).
"""

from __future__ import annotations

import math

import numpy as np

from atvs_study.control.trajectory import _search_right
from sims.jit import IN_1D, jitable, kernel


@jitable
def _interp_at(x, xp, fp):
    """``float(np.interp(x, xp, fp))`` for one number, numpy's steps in numpy's order
    (outside the samples their end values, on a sample its value, NaN for NaN, and
    between two the slope from the left one, or from the right one where that gives NaN),
    without numpy's per-call cost (every control period, `PathTiming.cap`)."""
    n = xp.shape[0]
    if n == 1:  # every x, NaN too, meets the one sample's value
        return fp[0]
    if x != x:
        return x
    if x < xp[0]:
        return fp[0]
    if x > xp[n - 1]:
        return fp[n - 1]
    j = _search_right(xp, x) - 1  # the last sample at or before x
    if j == n - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    y = slope * (x - xp[j]) + fp[j]
    if y != y:
        y = slope * (x - xp[j + 1]) + fp[j + 1]
        if y != y and fp[j] == fp[j + 1]:
            y = fp[j]
    return y


@kernel(f"f8(f8, {IN_1D}, {IN_1D})")
def _interp(x, xp, fp):
    """`_interp_at`, for Python callers."""
    return _interp_at(x, xp, fp)


@jitable
def _maximum(x, y):
    """``np.maximum`` of two numbers: a NaN in either gives NaN; of two equal ones (±0)
    the second, as numpy's loop returns it on this host (`test_timing` holds it to it)."""
    return x if (x > y or x != x) else y


@jitable
def _cube(x):
    """``x**3`` as Python and numpy compute it, the C library's ``pow`` (a kernel's
    ``x**3`` multiplies, which rounds differently)."""
    return math.pow(x, 3.0)


@jitable
def stop_distance(v, a0, a, j):
    """Metres the quickest jerk-limited stop from speed ``v`` ≥ 0 and acceleration
    ``a0`` (−a ≤ a0 ≤ 0, with v ≥ a0²/2j so it can come to rest) takes: the braking
    deepens at jerk ``j`` to a peak p (at most ``a``), holds it, and eases off to rest."""
    b = -a0
    p = math.sqrt(max(j * v + 0.5 * b * b, b * b))
    t2 = 0.0
    if p > a:
        p = a
        t2 = max((v - (2.0 * a * a - b * b) / (2.0 * j)) / a, 0.0)
    t1 = (p - b) / j
    d = v * t1 - 0.5 * b * t1 * t1 - j * _cube(t1) / 6.0
    v1 = v - b * t1 - 0.5 * j * t1 * t1
    d += v1 * t2 - 0.5 * p * t2 * t2
    v2 = v1 - p * t2
    t3 = p / j
    return d + v2 * t3 - 0.5 * p * t3 * t3 + j * _cube(t3) / 6.0


@jitable
def brake_to(v, a0, vk, a, j):
    """Metres the quickest jerk-limited braking from speed ``v`` and acceleration
    ``a0`` ≤ 0 down to the speed ``vk`` (< v) takes, ending at zero acceleration:
    `stop_distance` of the speed to lose, seen from a frame moving at ``vk``, plus that
    frame's travel. Where easing off the braking at once already loses more speed than
    that, the easing off itself."""
    b = -a0
    dv = _maximum(v - vk, 0.0)
    ease = 0.5 * b * b / j  # speed lost easing the braking off at once
    if not dv > ease:  # (NaN too: numpy's where took the easing then)
        t_ease = b / j
        return v * t_ease - 0.5 * b * t_ease * t_ease + j * _cube(t_ease) / 6.0
    p = math.sqrt(_maximum(j * dv + 0.5 * b * b, b * b))
    t2 = 0.0
    if p > a:
        p = a
        t2 = _maximum((dv - (2.0 * a * a - b * b) / (2.0 * j)) / a, 0.0)
    t1 = (p - b) / j
    t3 = p / j
    d = dv * t1 - 0.5 * b * t1 * t1 - j * _cube(t1) / 6.0
    v1 = dv - b * t1 - 0.5 * j * t1 * t1
    d = d + v1 * t2 - 0.5 * p * t2 * t2
    v2 = v1 - p * t2
    d = d + v2 * t3 - 0.5 * p * t3 * t3 + j * _cube(t3) / 6.0
    return d + vk * (t1 + t2 + t3)


@jitable
def stop_acceleration(v, d, a, j):
    """The acceleration (≤ 0) to pass a point at speed ``v`` with, so that the quickest
    stop from there (`stop_distance`) comes to rest ``d`` metres on: 0 where a stop from
    zero acceleration fits, the hardest braking the stop allows where none fits."""
    if v <= 0 or stop_distance(v, 0.0, a, j) <= d:
        return 0.0
    lo, hi = 0.0, min(a, math.sqrt(2.0 * j * v))  # braking b = −acceleration
    if stop_distance(v, -hi, a, j) >= d:
        return -hi
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if stop_distance(v, -mid, a, j) > d:
            lo = mid
        else:
            hi = mid
    return -hi


@kernel(f"Tuple((i8, f8, f8, f8))({IN_1D}, {IN_1D}, {IN_1D}, f8, f8, f8, f8, f8, f8, b1)")
def _least_room(s_at, v_cap, stop_speeds, s, v, scale, acc, a, j, end_aware):
    """`PathTiming._binding`'s search, compiled: over the samples ahead of ``s`` (but
    the last) whose cap times ``scale`` is below ``v`` (and, ``end_aware``, below the
    latest stop speed ``stop_speeds`` there), the room left to brake to that cap, and
    the sample with the least (np.argmin: the first of equal ones, the first NaN).
    Returns (its index, or −1 where no sample is slower; its room; its speed; the
    acceleration to pass it with, `stop_acceleration`, where it binds, room ≤ 1 m,
    and ``end_aware``, else 0). Term for term the numpy it replaced (`test_timing`)."""
    n = s_at.shape[0]
    k0 = _search_right(s_at, s)
    if k0 >= n - 1:
        return -1, np.inf, 0.0, 0.0
    before = 0.0  # travel before the braking can begin
    if end_aware and acc > 0:
        # still speeding up: the acceleration has to come down to zero first (at the
        # jerk limit), which takes a speed and a distance of its own
        t0 = acc / j
        before = v * t0 + 0.5 * acc * t0 * t0 - j * _cube(t0) / 6.0
        v = v + 0.5 * acc * t0
    ramp = a * a / j  # the speed change that reaches the acceleration limit
    k, best, any_slower = -1, np.inf, False
    for i in range(k0, n - 1):
        vk = v_cap[i] * scale
        # a stretch no stop at the end can pass faster than its cap is not one to
        # brake for: the stop at the end (ruckig's own target) keeps to it anyway
        slower = vk < v - 1e-6 and (not end_aware or vk < stop_speeds[i])
        room = np.inf
        if slower:
            any_slower = True
            if end_aware and acc < 0:
                # already braking: the room the braking under way still needs
                room = (s_at[i] - s) - brake_to(v, acc, vk, a, j)
            else:
                dv = _maximum(v - vk, 0.0)
                t = dv / a + a / j if dv >= ramp else 2.0 * math.sqrt(dv / j)
                room = (s_at[i] - s) - before - 0.5 * (v + vk) * t
        if i == k0 or (best == best and (room < best or room != room)):
            k, best = i, room
    if not any_slower:
        return -1, np.inf, 0.0, 0.0
    vt = v_cap[k] * scale
    a_target = 0.0
    # end_aware: pass the stretch already braking as hard as the stop at the end after
    # it needs (reaching it at rest acceleration, too fast to stop in the metres left,
    # the generator braked to a crawl and crept to the end)
    if end_aware and not best > 1.0:
        a_target = stop_acceleration(vt, s_at[n - 1] - s_at[k], a, j)
    return k, best, vt, a_target
