"""The shape of a joint path as `atvs_study.control.timing.time_path` reads it, compiled.

A re-plan times its new path every time, dozens of times a second while an operator
co-drives; in numpy the moving average, the three finite differences and the per-joint
speed caps were a few dozen small-array calls, most of a re-plan's timing. Here they
are `jit` kernels, term for term the numpy they replaced (``test_timing.py`` holds them
to it byte for byte): the same sums in the same order, the same floats.

A module of its own, not beside ruckig in `timing`: numba keeps a compiled function's
module globals alive to the very end of the process, and ruckig's objects among them
(its classes, the shared generator) would outlive nanobind's check at exit, which then
reports them as leaked.
"""

from __future__ import annotations

import math

import numpy as np

from atvs_study.control.braking import _interp_at
from atvs_study.control.trajectory import _max2, _min2
from sims.jit import IN_1D, IN_2D, jitable, kernel


def smoothed(s: np.ndarray, x: np.ndarray, window: float) -> np.ndarray:
    """``x`` (samples along ``s``, rows) averaged over ±``window`` metres of arc length,
    the ends held: the path as the carrot tracker drives it, its corners rounded over the
    look-ahead (the timing's derivatives are taken of this, not of the corners)."""
    if len(s) < 3 or window <= 0:
        return np.array(x, dtype=float)
    ds = float(s[1] - s[0])
    k = max(1, round(window / ds))
    return _moving_average(np.ascontiguousarray(x, dtype=float), k)


@jitable
def _average(x, k):
    """The mean of each ``2k + 1`` consecutive rows of ``x`` padded with ``k`` copies of
    its first and of its last row (the ends held), from the running sum of the padded
    rows as numpy's cumsum adds it (row after row from a row of zeros): each mean is
    the difference of two running sums over ``2k + 1``."""
    # held, not reflected: the average bends a path into its end points, which the caps
    # read as a little curvature there (a straight move is timed ~6 % slower than
    # ruckig's optimum; reflecting the path through its ends breaks the jerk bound there)
    n, m = x.shape
    width = 2 * k + 1
    run = np.empty((n + 2 * k + 1, m))
    run[0, :] = 0.0
    for i in range(n + 2 * k):
        row = min(max(i - k, 0), n - 1)  # the padded path's row i
        for j in range(m):
            run[i + 1, j] = run[i, j] + x[row, j]
    out = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            out[i, j] = (run[i + width, j] - run[i, j]) / float(width)
    return out


@kernel("f8[:, ::1](f8[:, ::1], i8)")
def _moving_average(x, k):
    """`_average` of ``x`` over ``k`` rows either side (`smoothed`'s kernel)."""
    return _average(x, k)


@jitable
def _gradient(f, h):
    """``np.gradient(f, h, axis=0)`` (``edge_order=1``): central differences over
    ``2h`` inside, one-sided ones at the two ends."""
    n, m = f.shape
    out = np.empty((n, m))
    two_h = 2.0 * h
    for i in range(1, n - 1):
        for j in range(m):
            out[i, j] = (f[i + 1, j] - f[i - 1, j]) / two_h
    for j in range(m):
        out[0, j] = (f[1, j] - f[0, j]) / h
        out[n - 1, j] = (f[n - 1, j] - f[n - 2, j]) / h
    return out


@kernel("UniTuple(f8[:, ::1], 3)(f8[:, ::1], f8)")
def _differences(x, h):
    """The first, second and third derivatives of the rows of ``x`` sampled every ``h``,
    each `_gradient` of the one before (np.gradient's, three times over)."""
    d1 = _gradient(x, h)
    d2 = _gradient(d1, h)
    return d1, d2, _gradient(d2, h)


def derivatives(s: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """First, second and third derivatives of the rows ``x`` along ``s`` (finite
    differences; zeros for a path too short to have them)."""
    if len(s) < 2:
        z = np.zeros_like(x)
        return z, z, z
    # evenly spaced samples (every path here is resampled so): the spacing as one number,
    # which np.gradient handles without the per-sample spacing arithmetic, as
    # `_differences` does
    step = np.diff(s)
    h = float(step[0])
    if h > 0 and float(np.ptp(step)) <= 1e-9 * h:
        return _differences(np.ascontiguousarray(x, dtype=float), h)
    d1 = np.gradient(x, s, axis=0)
    d2 = np.gradient(d1, s, axis=0)
    d3 = np.gradient(d2, s, axis=0)
    return d1, d2, d3


def speed_cap(
    d1: np.ndarray,
    d2: np.ndarray,
    d3: np.ndarray,
    limits: tuple[np.ndarray, np.ndarray, np.ndarray],
    accel: float,
) -> np.ndarray:
    """The largest tip speed at each sample that keeps every joint within its shares of
    its limits (`timing.time_path`): ``v/|q′|``, ``√(a/2|q″|)``, ``j/(9|q″|·s̈)`` and
    ``∛(j/3|q‴|)``, each at infinity where its derivative is below 1e-9, the least of
    them over the joints. ``d1 d2 d3``: |q′|, |q″|, |q‴| (n, joints); ``limits``: the
    joints' speed, acceleration and jerk; ``accel``: the path's s̈ limit."""
    v_lim, a_lim, j_lim = (np.ascontiguousarray(x, dtype=float) for x in limits)
    with np.errstate(divide="ignore", invalid="ignore"):  # the masked quotients
        jerk_cap = np.cbrt(np.where(d3 > 1e-9, j_lim / (3.0 * d3), np.inf))  # C's cbrt
    return _speed_cap(d1, d2, jerk_cap, v_lim, a_lim, j_lim, accel)


@jitable
def _least_cap(d1, d2, jerk_cap, v_lim, a_lim, j_lim, accel):
    """The least of `speed_cap`'s four caps over the joints at each sample, NaN if any
    is (as numpy's min and minimum take it)."""
    n, m = d1.shape
    out = np.empty(n)
    for i in range(n):
        best = np.inf
        for j in range(m):
            c1 = v_lim[j] / d1[i, j] if d1[i, j] > 1e-9 else np.inf
            c2 = math.sqrt(0.5 * a_lim[j] / d2[i, j]) if d2[i, j] > 1e-9 else np.inf
            den = 9.0 * d2[i, j] * accel
            c3 = (j_lim[j] / den if den != 0.0 else np.inf) if d2[i, j] > 1e-9 else np.inf
            for c in (c1, c2, c3, jerk_cap[i, j]):
                if best == best and (c < best or c != c):
                    best = c
        out[i] = best
    return out


@kernel("f8[::1](f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], f8[::1], f8[::1], f8)")
def _speed_cap(d1, d2, jerk_cap, v_lim, a_lim, j_lim, accel):
    """`speed_cap` with the jerk's cap given (numba's cbrt would take a power, not C's
    cbrt): `_least_cap`."""
    return _least_cap(d1, d2, jerk_cap, v_lim, a_lim, j_lim, accel)


# -- the whole cap of an evenly sampled path (a re-plan's, every time) --------------------


def compiled_caps(
    s: np.ndarray,
    q: np.ndarray,
    tip: np.ndarray | None,
    limits: tuple[np.ndarray, np.ndarray, np.ndarray],
    window: float,
    *,
    tip_speed: float,
    tip_accel: float,
    swing: float,
) -> tuple[np.ndarray, float, float, float] | None:
    """`timing.time_path`'s speed cap ``v`` and its path limits ``accel``, ``jerk`` and
    ``j_path`` in two kernels and numpy's cbrt, the values its numpy computes
    (`timing._numpy_caps`, which ``test_timing.py`` holds this to byte for byte): for
    the paths a re-plan times, evenly spaced along ``s`` (`derivatives`' rule), with
    the joint rows ``q`` (n, joints ≥ 1) and the tip's ``tip`` (n, 3). None for any
    other path, which the caller times in numpy. The numpy around the kernels was a
    re-plan's costliest Python (issue 21)."""
    h = _even_step(s) if isinstance(s, np.ndarray) and s.dtype == np.float64 else 0.0
    if not h > 0 or tip is None:
        return None
    n = len(s)
    q = np.ascontiguousarray(q, dtype=float)
    tip = np.ascontiguousarray(tip, dtype=float)
    v_lim, a_lim, j_lim = (np.ascontiguousarray(x, dtype=float) for x in limits)
    m = q.shape[1] if q.ndim == 2 else 0
    if not (m > 0 and q.shape[0] == n and tip.shape == (n, 3)):
        return None
    if not (v_lim.shape == a_lim.shape == j_lim.shape == (m,)):
        return None
    k = 0 if n < 3 or window <= 0 else max(1, round(window / h))  # `smoothed`'s
    shape = _joint_shape(q, k, h, j_lim)
    jerk_cap = np.cbrt(shape[2])  # C's cbrt, numpy's loop (numba's would take a power)
    return _path_caps(
        shape[0], shape[1], jerk_cap, v_lim, a_lim, j_lim, tip, k, h, tip_speed, tip_accel, swing
    )


@kernel(f"f8({IN_1D})")
def _even_step(s):
    """The step of the samples ``s`` where `derivatives` takes them as evenly spaced
    (the first step positive, the spread of the steps within 1e-9 of it: np.ptp of
    np.diff, a NaN step spreading them), else 0.0."""
    n = s.shape[0]
    if n < 2:
        return 0.0
    h = s[1] - s[0]
    hi = lo = h
    for i in range(1, n - 1):
        d = s[i + 1] - s[i]
        if d != d:
            return 0.0
        hi, lo = max(hi, d), min(lo, d)
    if h != h:
        return 0.0
    return h if h > 0 and hi - lo <= 1e-9 * h else 0.0


@jitable
def _minimum(x, y):
    """``np.minimum`` of two numbers: a NaN in either gives NaN; of two equal ones (±0)
    the second, as numpy's loop returns it (`test_timing` holds it to it)."""
    return x if (x < y or x != x) else y


@kernel("f8[:, :, ::1](f8[:, ::1], i8, f8, f8[::1])")
def _joint_shape(q, k, h, j_lim):
    """What `time_path` reads of the joint path ``q`` sampled every ``h``, smoothed over
    ``k`` samples either side (0: as given, `smoothed`): |q′|, |q″| and the jerk cap's
    cube ``j/(3|q‴|)`` (∞ where |q‴| ≤ 1e-9), as one (3, n, joints) array (one array
    returned costs a third of three)."""
    x = _average(q, k) if k > 0 else q
    d1 = _gradient(x, h)
    d2 = _gradient(d1, h)
    d3 = _gradient(d2, h)
    n, m = q.shape
    out = np.empty((3, n, m))
    for i in range(n):
        for j in range(m):
            out[0, i, j] = abs(d1[i, j])
            out[1, i, j] = abs(d2[i, j])
            a3 = abs(d3[i, j])
            out[2, i, j] = j_lim[j] / (3.0 * a3) if a3 > 1e-9 else np.inf
    return out


@kernel(
    "Tuple((f8[::1], f8, f8, f8))(f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], f8[::1], f8[::1], "
    "f8[:, ::1], i8, f8, f8, f8, f8)"
)
def _path_caps(d1, d2, jerk_cap, v_lim, a_lim, j_lim, tip, k, h, tip_speed, tip_accel, swing):
    """`time_path`'s limits from the joint path's shape (`_joint_shape`): the path
    parameter's acceleration (half of each joint's for the ``q′s̈`` term, at most
    ``tip_accel``) and jerk (a third of each joint's for ``q′s⃛``, ``j_path``; at most
    the acceleration over one ``swing`` period), and at each sample the speed cap
    (`_least_cap`) within the tip's centripetal ``κṡ² ≤ tip_accel`` (κ the norm of the
    smoothed tip's second derivative, its squares summed in order as numpy's norm adds
    them) and ``tip_speed``. Returns (v, accel, jerk, j_path), each as the numpy took it:
    its min's NaN, Python's min and max, np.minimum's NaN and second of equals."""
    n, m = d1.shape
    a_path = j_path = np.inf
    for i in range(n):
        for j in range(m):
            ca = 0.5 * a_lim[j] / d1[i, j] if d1[i, j] > 1e-9 else np.inf
            cj = j_lim[j] / (3.0 * d1[i, j]) if d1[i, j] > 1e-9 else np.inf
            if a_path == a_path and (ca < a_path or ca != ca):
                a_path = ca
            if j_path == j_path and (cj < j_path or cj != cj):
                j_path = cj
    accel = _min2(tip_accel, a_path)
    jerk = _min2(accel / _max2(swing, 1e-3), j_path)
    v = _least_cap(d1, d2, jerk_cap, v_lim, a_lim, j_lim, accel)
    p = _average(tip, k) if k > 0 else tip
    p2 = _gradient(_gradient(p, h), h)
    for i in range(n):
        kappa = math.sqrt(p2[i, 0] * p2[i, 0] + p2[i, 1] * p2[i, 1] + p2[i, 2] * p2[i, 2])
        bend = math.sqrt(tip_accel / kappa) if kappa > 1e-9 else np.inf
        v[i] = _minimum(_minimum(v[i], bend), tip_speed)
    return v, accel, jerk, j_path


@kernel(f"Tuple((f8[::1], f8[:, ::1]))({IN_2D}, {IN_1D}, i8)")
def _resampled(points, cum, n):
    """`timing.joint_path`'s samples: ``n`` arc lengths from 0 to ``cum[-1]`` as
    np.linspace spaces them (i times the step, or i/(n − 1) times the length where the
    step is 0; the last one the length) and the way points ``points`` interpolated
    there, each coordinate as np.interp takes it (`_interp_at`)."""
    total = cum[cum.shape[0] - 1]
    div = n - 1
    step = total / div
    s = np.empty(n)
    for i in range(n):
        s[i] = (i * step if step != 0 else (i / div) * total) + 0.0
    s[n - 1] = total
    p = np.empty((n, points.shape[1]))
    for k in range(points.shape[1]):
        for i in range(n):
            p[i, k] = _interp_at(s[i], cum, points[:, k])
    return s, p
