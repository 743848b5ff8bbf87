"""The supervising operator's collision watch, compiled (`simulated._first_entered`),
against the numpy it replaced, on random points and boxes, points on a box's margin,
and edge inputs (no points, no boxes, NaN, ±inf, ±0)."""

from __future__ import annotations

import numpy as np

from atvs_study.operators.simulated import _first_entered


def _numpy_first(points, moved, c, h):
    """A copy of the numpy `SimulatedOperator._collision_ahead` ran (stop 34): the box
    index, or −1."""
    with np.errstate(invalid="ignore"):  # inf − inf on the edge cases
        now = np.abs(points[:, None, :] - c) <= h
        soon = np.abs(moved[:, None, :] - c) <= h + 0.05
    enter = (soon[..., 0] & soon[..., 1] & soon[..., 2]) & ~(
        now[..., 0] & now[..., 1] & now[..., 2]
    )
    if not enter.any():
        return -1
    return int(np.flatnonzero(enter.ravel())[0]) % c.shape[0]


def _first_by_shifted_margin(points, moved, c, h):
    """A rounding variant: the 5 cm taken off the distance instead of added to the box."""
    now = np.abs(points[:, None, :] - c) <= h
    soon = np.abs(moved[:, None, :] - c) - 0.05 <= h
    enter = (soon[..., 0] & soon[..., 1] & soon[..., 2]) & ~(
        now[..., 0] & now[..., 1] & now[..., 2]
    )
    return int(np.flatnonzero(enter.ravel())[0]) % c.shape[0] if enter.any() else -1


def _random_cases():
    rng = np.random.default_rng(5)
    for _ in range(300):
        m, n = int(rng.integers(1, 5)), int(rng.integers(1, 7))
        points = rng.uniform(-3, 3, (m, 3))
        yield (
            points,
            points + rng.normal(0, 1, (m, 3)),
            rng.uniform(-3, 3, (n, 3)),
            rng.uniform(0.1, 1.5, (n, 3)),
        )


def _margin_cases():
    """A moved point whose x lies on a box's grown margin as numpy computes it."""
    rng = np.random.default_rng(9)
    for _ in range(300):
        c = rng.uniform(-3, 3, (1, 3))
        h = rng.uniform(0.1, 1.5, (1, 3))
        moved = c + np.array([[h[0, 0] + 0.05, 0.0, 0.0]])
        yield c + 3 * h, moved, c, h


def _edge_cases():
    c, h = np.zeros((1, 3)), np.ones((1, 3))
    far, near = np.array([[5.0, 0, 0]]), np.array([[0.5, 0, 0]])
    yield np.zeros((0, 3)), np.zeros((0, 3)), c, h
    yield far, near, np.zeros((0, 3)), np.zeros((0, 3))
    yield far, near, c, h  # enters
    yield near, near, c, h  # already in
    yield np.array([[np.nan, 0, 0]]), near, c, h
    yield far, np.array([[np.nan, 0, 0]]), c, h
    yield far, np.array([[-0.0, -0.0, -0.0]]), -c, h
    yield far, near, c, np.full((1, 3), np.inf)
    yield np.array([[np.inf, 0, 0]]), near, c, h
    yield far, np.array([[1.05, 0, 0]]), c, h  # on the grown face
    yield np.vstack([far, far]), np.vstack([far, near]), np.vstack([c, c]), np.vstack([h, h])


CASES = [*_random_cases(), *_margin_cases(), *_edge_cases()]


def test_first_entered_as_numpy() -> None:
    differ = [i for i, c in enumerate(CASES) if _first_entered(*c) != _numpy_first(*c)]
    assert not differ, f"cases {differ[:10]} of {len(CASES)} differ"


def test_random_cases_enter_and_do_not() -> None:
    found = {_numpy_first(*c) for c in _random_cases()}
    assert -1 in found and len(found) > 2


def test_the_margin_cases_tell_a_rounding_variant_apart() -> None:
    assert any(_first_by_shifted_margin(*c) != _numpy_first(*c) for c in _margin_cases())
