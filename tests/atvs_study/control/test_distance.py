"""`trajectory.distance`/`distance_at` against the numpy they replaced (issue 21)."""

from __future__ import annotations

import math

import numpy as np

from atvs_study.control import trajectory
from atvs_study.control.trajectory import arc_lengths, distance, distance_at, point_at, vnorm
from sims import jit


def _bits(x: float) -> bytes:
    return b"nan" if math.isnan(x) else np.float64(x).tobytes()


def _vector(rng: np.random.Generator) -> np.ndarray:
    k = rng.integers(0, 8)
    if k < 5:
        return rng.normal(size=3) * 10.0 ** rng.uniform(-6, 4)
    if k == 5:
        return rng.choice([0.0, -0.0, 1.0, -1.0], size=3)
    if k == 6:
        return rng.choice([math.nan, math.inf, -math.inf, 0.0, 2.0], size=3)
    return np.full(3, rng.normal())


def test_distance_is_vnorm_of_the_difference() -> None:
    jit.load()
    fused = jit.dot_fused()
    rng = np.random.default_rng(515)
    other = 0
    for case in range(20000):
        a, b = _vector(rng), _vector(rng)
        if case % 9 == 0:
            b = a.copy()  # zero distance
        with np.errstate(invalid="ignore"):
            want = vnorm(a - b)
        assert _bits(distance(a, b)) == _bits(want), (case, a, b)
        # the rounding variant caught: numpy's dot by the other rule
        other += _bits(trajectory._distance(a, b, not fused)) != _bits(want)
    assert other > 100


def test_distance_at_is_vnorm_from_point_at() -> None:
    jit.load()
    rng = np.random.default_rng(516)
    for case in range(5000):
        k = int(rng.integers(1, 6))
        path = np.cumsum(rng.normal(size=(k, 3)), axis=0)
        if case % 7 == 0 and k > 1:
            path[1] = path[0]  # a zero-length segment
        cum = arc_lengths(path)
        s = float(rng.uniform(-1.0, cum[-1] + 1.0)) if case % 11 else float(cum[-1])
        p = _vector(rng)
        with np.errstate(invalid="ignore"):
            want = vnorm(point_at(path, s, cum=cum) - p)
        assert _bits(distance_at(path, s, p, cum=cum)) == _bits(want), case


def test_compiled_feet_are_the_einsum() -> None:
    """`Segments.feet` through `_feet` against the einsum it replaced, on random paths and
    points (±0, NaN and inf among them)."""
    jit.load()
    assert jit.einsum_rows_known()
    rng = np.random.default_rng(517)
    for case in range(4000):
        k = int(rng.integers(1, 40))
        path = np.cumsum(rng.normal(size=(k, 3)) * 10.0 ** rng.uniform(-3, 2), axis=0)
        segs = trajectory.segments(path)
        p = _vector(rng)
        with np.errstate(all="ignore"):
            want = np.einsum("ij,ij->i", p - segs.a, segs.d)
            got = segs.feet(p)
        assert [_bits(x) for x in got.tolist()] == [_bits(x) for x in want.tolist()], case
        assert segs.feet(p.copy()) is got  # the same point's answer, kept
