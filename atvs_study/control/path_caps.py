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

from sims.jit import jitable, kernel


def smoothed(s: np.ndarray, x: np.ndarray, window: float) -> np.ndarray:
    """``x`` (samples along ``s``, rows) averaged over ±``window`` metres of arc length,
    the ends held: the path as the carrot tracker drives it, its corners rounded over the
    look-ahead (the timing's derivatives are taken of this, not of the corners)."""
    if len(s) < 3 or window <= 0:
        return np.array(x, dtype=float)
    ds = float(s[1] - s[0])
    k = max(1, round(window / ds))
    return _moving_average(np.ascontiguousarray(x, dtype=float), k)


@kernel("f8[:, ::1](f8[:, ::1], i8)")
def _moving_average(x, k):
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


@kernel("f8[::1](f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], f8[::1], f8[::1], f8)")
def _speed_cap(d1, d2, jerk_cap, v_lim, a_lim, j_lim, accel):
    """`speed_cap` with the jerk's cap given (numba's cbrt would take a power, not C's
    cbrt): the least of the four over the joints, NaN if any is (as numpy's min and
    minimum take it)."""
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
