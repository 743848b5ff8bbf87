"""Grapple orientation: how far the rotator must turn the grapple to line it up with a log.

Which way the rotator turns the grapple, and along which axis a gripped log lies, are
data of the machine (`sims.base.GrappleAxes` in `SystemSpec.grapple`); this module is
the geometry on top of them, the same for every machine. Quaternions are (w, x, y, z).
"""

from __future__ import annotations

import math

import numpy as np


def rotate(quat: np.ndarray, v: np.ndarray | tuple[float, ...]) -> np.ndarray:
    """Rotate ``v`` by the unit quaternion ``quat`` = (w, x, y, z)."""
    # t = 2·(u × v), v + w·t + u × t with u = (x, y, z), in plain floats: it runs three
    # times a control period, where np.cross's wrapper costs more than the arithmetic
    # (the same operations in the same order as np.cross, so the same bits)
    w, x, y, z = (float(c) for c in quat)
    vx, vy, vz = (float(c) for c in v)
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return np.array(
        [
            vx + w * tx + (y * tz - z * ty),
            vy + w * ty + (z * tx - x * tz),
            vz + w * tz + (x * ty - y * tx),
        ]
    )


def axis_error(axis: np.ndarray, current: np.ndarray, desired: np.ndarray) -> float:
    """Signed angle (rad) about ``axis`` from ``current`` to ``desired``, both seen as
    undirected lines (a log is the same either way round), so the result is in (−π/2, π/2]."""
    # ‖x‖ as √(x·x): what np.linalg.norm computes for a vector, without its wrapper
    axis = np.asarray(axis, dtype=float)
    a = axis / max(math.sqrt(axis @ axis), 1e-12)
    u = current - a * float(a @ current)
    d = desired - a * float(a @ desired)
    if math.sqrt(u @ u) < 1e-9 or math.sqrt(d @ d) < 1e-9:
        return 0.0
    ux, uy, uz = u.tolist()
    dx, dy, dz = d.tolist()
    u_x_d = np.array([uy * dz - uz * dy, uz * dx - ux * dz, ux * dy - uy * dx])
    e = math.atan2(float(a @ u_x_d), float(u @ d))
    if e > math.pi / 2:
        e -= math.pi
    elif e <= -math.pi / 2:
        e += math.pi
    return e


def within_limits(error: float, q: float, lower: float, upper: float) -> float:
    """``error`` or its half-turn twin, whichever keeps the rotator inside its limits."""
    if lower <= q + error <= upper:
        return error
    twin = error - math.copysign(math.pi, error) if error != 0 else error
    if lower <= q + twin <= upper:
        return twin
    return error
