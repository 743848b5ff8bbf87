"""`guidance._near_boxes` against the numpy filter it replaced (issue 21)."""

from __future__ import annotations

import math

import numpy as np

from atvs_study.modes import guidance
from sims import jit


def _numpy_near(tip, grapple, lo, hi, limit2) -> list[tuple[int, int]]:
    """`Guidance._near_obstacles`'s filter as it was (box, point) pairs: the reference."""
    p = np.array((tip, grapple), dtype=float)[:, None, :]
    away = p - np.minimum(np.maximum(p, lo), hi)
    d2 = np.add.reduce(away * away, axis=2)
    near = d2 <= limit2
    return [(int(k), int(n)) for k, n in zip(*np.nonzero(near.T), strict=True)]


def _boxes(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    m = int(rng.integers(0, 6))
    c = rng.normal(size=(m, 3)) * 3.0
    h = np.abs(rng.normal(size=(m, 3))) * rng.choice([0.0, 0.05, 1.0], size=(m, 1))
    return c - h, c + h


def _point_near(rng: np.random.Generator, lo: np.ndarray, hi: np.ndarray, r: float) -> np.ndarray:
    """A point about ``r`` from a random box (on the threshold's edge), or anywhere."""
    if len(lo) == 0 or rng.random() < 0.2:
        return rng.normal(size=3) * 4.0
    k = int(rng.integers(0, len(lo)))
    corner = np.where(rng.random(3) < 0.5, lo[k], hi[k])
    d = rng.normal(size=3)
    d *= r / math.sqrt(float(d @ d))
    return corner + np.abs(d) * np.sign(corner - 0.5 * (lo[k] + hi[k]) + 1e-300)


def test_near_boxes_is_the_numpy_filter() -> None:
    jit.load()
    rng = np.random.default_rng(4242)
    hits = 0
    for case in range(20000):
        lo, hi = _boxes(rng)
        margin = float(rng.choice([0.3, 0.6, 1.0]))
        limit2 = (margin * (1.0 + 1e-6)) ** 2
        tip = _point_near(rng, lo, hi, margin)
        grapple = _point_near(rng, lo, hi, margin * (1.0 + 1e-6))
        if case % 23 == 1:
            tip[rng.integers(0, 3)] = rng.choice([math.nan, math.inf, -math.inf, -0.0])
        if case % 29 == 2 and len(lo):
            grapple = lo[0].copy()  # on the box: distance 0
        with np.errstate(invalid="ignore"):
            want = _numpy_near(tip, grapple, lo, hi, limit2)
        got = guidance._near_boxes(tip, grapple, lo, hi, limit2).tolist()
        assert [(c >> 1, c & 1) for c in got] == want, (case, got, want)
        hits += len(want)
    assert hits > 5000
