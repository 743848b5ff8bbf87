"""Where a log is set down in the target region: one rule for the automation and the
simulated operator, so that a guided or supervised operator and the automation aim at
the same spot.

The spot is the region's centre, moved along the region's long horizontal axis just far
enough that the log's ends keep ``margin`` clear of whatever stands inside the region at
the log's height — the forwarder's front gate, which a log about as long as the load
space otherwise lands on (its load space is 3.8 m long; the scenario's logs are
3.0–4.0 m). When no position clears, the centre is kept.

How clear: the log hangs from the grapple and swings while it is lowered, so its ends
keep the planner's clearance (`CLEARANCE`) beyond its radius and the sway of a swing of
up to `SWING_TOL` (`swing_margin`) — the rule `place_spot` applies for the simulated
operator and the automation alike (from ``cycle_version`` 6). Before version 6 the
automation kept the fixed `END_MARGIN` to the axis's ends (`place_xy`'s default), which
recorded trials re-simulate with.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sims.base import Box

# The log swings and is seldom gripped at its middle: keep its ends this far from the gate
# (the least margin; the automation before cycle_version 6 kept this one only).
END_MARGIN = 0.3
CLEARANCE = 0.15  # m between a carried log and an obstacle (the planner's, `TaskConfig`)
SWING_TOL = 0.1  # rad the grapple may swing while a log is lowered into place


def swing_margin(
    radius: float, hang: float, *, clearance: float = CLEARANCE, swing_tol: float = SWING_TOL
) -> float:
    """How far the axis's ends of a log of ``radius`` hanging ``hang`` (m, boom tip to
    grapple centre) below the tip stay from an obstacle, so that its surface keeps
    ``clearance`` while it swings by up to ``swing_tol``: the end margin alone (0.3 m)
    left 0.17 m to the surface of the forwarder's logs, and the hydraulic drive's 4-5°
    swing while lowering brought them to 0.12 m of the front gate."""
    return max(END_MARGIN, clearance + radius + hang * float(np.sin(swing_tol)))


def place_spot(
    region: Box,
    obstacles: Sequence[Box],
    half_length: float,
    radius: float,
    hang: float,
    *,
    clearance: float = CLEARANCE,
    swing_tol: float = SWING_TOL,
) -> np.ndarray:
    """(x, y) where a log hanging ``hang`` below the boom tip is set down: `place_xy`
    with the margin of a swinging log (`swing_margin`)."""
    margin = swing_margin(radius, hang, clearance=clearance, swing_tol=swing_tol)
    return place_xy(region, obstacles, half_length, radius, margin=margin)


def place_xy(
    region: Box,
    obstacles: Sequence[Box],
    half_length: float,
    radius: float,
    *,
    margin: float = END_MARGIN,
    step: float = 0.05,
) -> np.ndarray:
    """(x, y) for the centre of a log of ``half_length`` and ``radius`` lying along the
    long axis of ``region``, nearest the centre with its ends clear of ``obstacles``."""
    c = np.asarray(region.center, dtype=float)
    h = np.asarray(region.half_size, dtype=float)
    best = c[:2].copy()
    if not obstacles:
        return best
    k = 0 if h[0] >= h[1] else 1
    other = 1 - k
    bc = np.array([b.center for b in obstacles], dtype=float).reshape(-1, 3)
    bh = np.array([b.half_size for b in obstacles], dtype=float).reshape(-1, 3)
    floor = c[2] - h[2]
    z0, z1 = floor, floor + 2.0 * radius
    across = np.abs(bc[:, other] - c[other]) <= bh[:, other] + radius
    level = (bc[:, 2] - bh[:, 2] <= z1) & (bc[:, 2] + bh[:, 2] >= z0)
    lo = (bc[:, k] - bh[:, k])[across & level]
    hi = (bc[:, k] + bh[:, k])[across & level]
    # candidate offsets from the centre, nearest first (0, +step, −step, +2·step, …)
    steps = np.arange(0.0, h[k] + 1e-9, step)
    offsets = np.concatenate([steps, -steps[1:]])
    for d in offsets[np.argsort(np.abs(offsets), kind="stable")]:
        x = c[k] + d
        a, b = x - half_length - margin, x + half_length + margin
        if not np.any((lo <= b) & (hi >= a)):
            best[k] = x
            break
    return best
