"""Where a log is set down in the target region: one rule for the automation and the
simulated operator, so that a guided or supervised operator and the automation aim at
the same spot.

The spot is the region's centre, moved along the region's long horizontal axis just far
enough that the log's ends keep ``margin`` clear of whatever stands inside the region at
the log's height — the forwarder's front gate, which a log about as long as the load
space otherwise lands on (its load space is 3.8 m long; the scenario's logs are
3.0–4.0 m). When no position clears, the centre is kept.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sims.base import Box

# The log swings and is seldom gripped at its middle: keep its ends this far from the gate.
END_MARGIN = 0.3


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
