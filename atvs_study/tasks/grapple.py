"""Grapple orientation: how far the rotator must turn the grapple to line it up with a log.

Which way the rotator turns the grapple, and along which axis a gripped log lies, are
data of the machine (`sims.base.GrappleAxes` in `SystemSpec.grapple`); this module is
the geometry on top of them, the same for every machine. Quaternions are (w, x, y, z).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from sims.jit import jitable, kernel


def rotate(quat: np.ndarray, v: np.ndarray | tuple[float, ...]) -> np.ndarray:
    """Rotate ``v`` by the unit quaternion ``quat`` = (w, x, y, z)."""
    # in plain floats: np.cross's wrapper costs more than the arithmetic (the rotator's
    # error, once a control period, rotates in `fit_error`)
    w, x, y, z = np.asarray(quat, dtype=float).tolist()
    vx, vy, vz = map(float, v)
    return np.array(_rotate(w, x, y, z, vx, vy, vz))


@jitable
def _rotate(w, x, y, z, vx, vy, vz):
    """`rotate` on scalars: t = 2·(u × v), v + w·t + u × t with u = (x, y, z), the
    cross products in the same operations and order as np.cross, so the same bits."""
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


def axis_error(axis: np.ndarray, current: np.ndarray, desired: np.ndarray) -> float:
    """Signed angle (rad) about ``axis`` from ``current`` to ``desired``, both seen as
    undirected lines (a log is the same either way round), so the result is in (−π/2, π/2]."""
    ax, ay, az = map(float, axis)
    cx, cy, cz = map(float, current)
    dx, dy, dz = map(float, desired)
    return _axis_error(ax, ay, az, cx, cy, cz, dx, dy, dz)


@jitable
def _axis_error(ax, ay, az, cx, cy, cz, dx, dy, dz):
    """`axis_error` on scalars: ``a`` normalised, ``c`` and ``d`` projected off it (u, v),
    the angle between them from their cross and dot products. The operations of the
    numpy version it replaced, in its order: ‖x‖ as √(x·x) (np.linalg.norm's), every
    dot product summed from zero, left to right, as numpy sums a 3-vector's here (a sum
    of −0 products is +0; `tests/atvs_study/tasks/test_grapple.py`)."""
    n = math.sqrt(0.0 + ax * ax + ay * ay + az * az)
    m = 1e-12 if 1e-12 > n else n  # Python's max(n, 1e-12): n unless 1e-12 is larger
    ax, ay, az = ax / m, ay / m, az / m
    ac = 0.0 + ax * cx + ay * cy + az * cz
    ux, uy, uz = cx - ax * ac, cy - ay * ac, cz - az * ac
    ad = 0.0 + ax * dx + ay * dy + az * dz
    vx, vy, vz = dx - ax * ad, dy - ay * ad, dz - az * ad
    if (
        math.sqrt(ux * ux + uy * uy + uz * uz) < 1e-9
        or math.sqrt(vx * vx + vy * vy + vz * vz) < 1e-9
    ):
        return 0.0
    wx, wy, wz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx  # u × v
    e = math.atan2(0.0 + ax * wx + ay * wy + az * wz, 0.0 + ux * vx + uy * vy + uz * vz)
    if e > math.pi / 2:
        e -= math.pi
    elif e <= -math.pi / 2:
        e += math.pi
    return e


def fit_error(
    grapple_quat: np.ndarray,
    rotator_axis: tuple[float, float, float],
    quat: np.ndarray,
    axis: tuple[float, float, float],
    desired: np.ndarray,
) -> float:
    """`axis_error` about the rotator's axis (``rotator_axis`` turned by the grapple's
    ``grapple_quat``) from ``axis`` turned by ``quat`` (the grapple's grip axis, or a
    held log's own) to ``desired``: the rotator's error, once a control period, in one
    compiled call (`_fit_error`). The axes are the machine's (`sims.base.GrappleAxes`),
    the quaternions and ``desired`` float64 arrays."""
    return _fit_error(
        grapple_quat, _vector(tuple(rotator_axis)), quat, _vector(tuple(axis)), desired
    )


@lru_cache(maxsize=32)
def _vector(v: tuple[float, ...]) -> np.ndarray:
    """A machine's axis as the array a kernel takes, made once (kept private: not to be
    written)."""
    return np.array(v, dtype=float)


@kernel("f8(f8[:], f8[::1], f8[:], f8[::1], f8[:])")
def _fit_error(grapple_quat, rotator_axis, quat, axis, desired):
    """`fit_error` compiled (issue 21: two rotations and the angle, ~25 µs in Python):
    `_rotate` and `_axis_error`, the very operations `rotate` and `axis_error` run."""
    w, x, y, z = grapple_quat[0], grapple_quat[1], grapple_quat[2], grapple_quat[3]
    a0, a1, a2 = _rotate(w, x, y, z, rotator_axis[0], rotator_axis[1], rotator_axis[2])
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    c0, c1, c2 = _rotate(w, x, y, z, axis[0], axis[1], axis[2])
    return _axis_error(a0, a1, a2, c0, c1, c2, desired[0], desired[1], desired[2])


def acceleration(
    p: np.ndarray, p1: np.ndarray, p0: np.ndarray, dt: float, dt_prev: float
) -> np.ndarray:
    """The acceleration (3,) of a point at ``p0``, ``p1``, ``p`` one period apart (``dt_prev``
    then ``dt`` s, both > 0): the change of its two velocities over the mean period."""
    out = np.empty(3)
    _acceleration(p, p1, p0, float(dt), float(dt_prev), out)
    return out


@kernel("void(f8[:], f8[:], f8[:], f8, f8, f8[::1])")
def _acceleration(p, p1, p0, dt, dt_prev, out):
    """`acceleration` compiled (issue 21: the grapple's, every control period) into
    ``out`` (3,), element by element as numpy's ((p − p1)/dt − (p1 − p0)/dt_prev) /
    (0.5·(dt + dt_prev)). It writes into the caller's array because a kernel that
    returns one pays numba's boxing of it (the work cycle keeps one array for it)."""
    h = 0.5 * (dt + dt_prev)
    for i in range(3):
        out[i] = ((p[i] - p1[i]) / dt - (p1[i] - p0[i]) / dt_prev) / h


def within_limits(error: float, q: float, lower: float, upper: float) -> float:
    """``error`` or its half-turn twin, whichever keeps the rotator inside its limits."""
    if lower <= q + error <= upper:
        return error
    twin = error - math.copysign(math.pi, error) if error != 0 else error
    if lower <= q + twin <= upper:
        return twin
    return error
