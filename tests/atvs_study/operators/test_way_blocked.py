"""The pick-and-place plan's blocked-way check, compiled (`pick_and_place._way_blocked`),
against the numpy it replaced, on random ways, ways that graze a box's margin on one
sample, and edge inputs (no boxes, NaN, ±inf, ±0)."""

from __future__ import annotations

import numpy as np

from atvs_study.operators.pick_and_place import _SEGMENT_SAMPLES, _segment_blocked


def _numpy_blocked(p0, p1, centers, halves, horizontal, vertical, samples=_SEGMENT_SAMPLES):
    """A copy of the numpy `_segment_blocked` was (stop 34)."""
    if not len(centers):
        return False
    pad = halves + np.array([horizontal, horizontal, vertical])
    away = np.abs(p1 - centers) > pad
    ends_in = ~(away[:, 0] | away[:, 1] | away[:, 2])
    with np.errstate(invalid="ignore"):  # 0·inf on an infinite way
        points = p0 + samples[:, None, None] * (p1 - p0)
        inside = np.abs(points - centers) <= pad
    hit = inside[..., 0] & inside[..., 1] & inside[..., 2]
    return bool(np.any(hit[:, ~ends_in]))


def _blocked_by_blend(p0, p1, centers, halves, horizontal, vertical):
    """A rounding variant: the way's points as (1 − s)·p0 + s·p1."""
    s = _SEGMENT_SAMPLES[:, None, None]
    pad = halves + np.array([horizontal, horizontal, vertical])
    away = np.abs(p1 - centers) > pad
    ends_in = ~(away[:, 0] | away[:, 1] | away[:, 2])
    inside = np.abs((1 - s) * p0 + s * p1 - centers) <= pad
    hit = inside[..., 0] & inside[..., 1] & inside[..., 2]
    return bool(np.any(hit[:, ~ends_in]))


def _random_cases():
    rng = np.random.default_rng(3)
    for _ in range(300):
        n = int(rng.integers(1, 6))
        yield (
            rng.uniform(-5, 5, 3),
            rng.uniform(-5, 5, 3),
            rng.uniform(-4, 4, (n, 3)),
            rng.uniform(0.1, 2, (n, 3)),
            float(rng.uniform(0, 1)),
            float(rng.uniform(0, 1)),
        )


def _grazing_cases():
    """A box whose x margin ends exactly at one sample of the way, as numpy computes the
    sample: inside by numpy's point, by an ulp either way for another formula."""
    rng = np.random.default_rng(11)
    for _ in range(300):
        p0, p1 = rng.uniform(-5, 5, 3), rng.uniform(-5, 5, 3)
        i = int(rng.integers(1, 15))
        q = p0 + _SEGMENT_SAMPLES[i] * (p1 - p0)
        c = np.array([q[0] + rng.uniform(-1, 1), q[1], q[2]])
        half = np.array([abs(q[0] - c[0]), 1e-6, 1e-6])
        yield p0, p1, c[None], half[None], 0.0, 0.0


def _edge_cases():
    c, h = np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 1.0, 1.0]])
    yield np.zeros(3), np.ones(3), np.zeros((0, 3)), np.zeros((0, 3)), 0.5, 0.5
    yield np.array([-3.0, 0, 0]), np.array([3.0, 0, 0]), c, h, 0.0, 0.0
    yield np.array([-3.0, 0, 0]), np.array([0.5, 0, 0]), c, h, 0.0, 0.0  # ends inside
    yield np.array([-3.0, 1.0, 0]), np.array([3.0, 1.0, 0]), c, h, 0.0, 0.0  # on the face
    yield np.array([-3.0, -0.0, 0]), np.array([3.0, -0.0, -0.0]), -c, h, -0.0, 0.0
    yield np.array([np.nan, 0, 0]), np.array([3.0, 0, 0]), c, h, 0.0, 0.0
    yield np.array([-3.0, 0, 0]), np.array([np.inf, 0, 0]), c, h, 0.0, 0.0
    yield np.array([-np.inf, 0, 0]), np.array([np.inf, 0, 0]), c, h, 0.0, 0.0
    yield np.array([-3.0, 0, 0]), np.array([3.0, 0, 0]), c, np.full((1, 3), np.inf), 0.0, 0.0
    yield np.array([-3.0, 0, 0]), np.array([3.0, 0, 0]), c, h, np.nan, 0.0


CASES = [*_random_cases(), *_grazing_cases(), *_edge_cases()]


def test_way_blocked_as_numpy() -> None:
    differ = [i for i, c in enumerate(CASES) if _segment_blocked(*c) is not _numpy_blocked(*c)]
    assert not differ, f"cases {differ[:10]} of {len(CASES)} differ"


def test_random_ways_are_both_blocked_and_free() -> None:
    results = {_numpy_blocked(*c) for c in _random_cases()}
    assert results == {True, False}


def test_the_grazing_ways_tell_a_rounding_variant_apart() -> None:
    # the blend formula puts some grazing samples an ulp outside the margin, so the test
    # above fails on a kernel that forms the way's points that way
    assert any(_blocked_by_blend(*c) != _numpy_blocked(*c) for c in _grazing_cases())
