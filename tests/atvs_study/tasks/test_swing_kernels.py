"""The work cycle's carried-grapple kernels (`cycle._rest_sample`, `cycle._damping`)
against the numpy they replaced (issue 21), bit for bit."""

from __future__ import annotations

import math

import numpy as np

from atvs_study.control.timing import swing_period
from atvs_study.control.trajectory import vnorm
from atvs_study.tasks import cycle
from atvs_study.tasks.grapple import rotate
from sims import jit


def _numpy_heading(quat: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = rotate(quat, axis)[:2]
    u = a / max(vnorm(a), 1e-9)
    return u, np.array([-u[1], u[0]])


def _numpy_rest_sample(g_pos, tip, acc, quat, axis) -> np.ndarray:
    """`WorkCycle._track_grapple`'s sample as it was: the reference."""
    g = g_pos - tip
    period = swing_period(vnorm(g))
    w2 = (2.0 * np.pi / period) ** 2
    r = g[:2] + acc[:2] / w2
    u, n = _numpy_heading(quat, axis)
    return np.array([r @ u, r @ n])


def _numpy_damping(g_pos, tip, quat, axis, rest) -> np.ndarray:
    """`WorkCycle._swing_damping` (with `_rest_offset`) as it was: the reference."""
    g = g_pos - tip
    k = 2.0 * np.pi / swing_period(vnorm(g))
    if rest is not None:
        u, n = _numpy_heading(quat, axis)
        r = rest[0] * u + rest[1] * n
        g = g - np.array([r[0], r[1], 0.0])
    return np.array([k * g[0], k * g[1], 0.0])


def _case(rng: np.random.Generator, i: int):
    tip = rng.normal(size=3) * 5.0
    hang = rng.uniform(0.0, 3.0) if i % 7 else rng.choice([0.0, 1e-4, 1e-3])
    g_pos = tip + np.array([*(rng.normal(size=2) * 0.1), -hang])
    acc = rng.normal(size=3) * 10.0 ** rng.uniform(-3, 1)
    quat = rng.normal(size=4)
    quat /= vnorm(quat)
    axis = np.eye(3)[rng.integers(0, 3)] * rng.choice([-1.0, 1.0])
    if i % 11 == 3:  # grip axis vertical: no level heading (the 1e-9 floor)
        quat, axis = np.array([1.0, 0.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    if i % 13 == 5:
        g_pos = tip.copy()  # ±0 offsets
        g_pos[rng.integers(0, 3)] = -0.0
        tip[rng.integers(0, 3)] = 0.0
    if i % 17 == 8:
        acc[rng.integers(0, 3)] = rng.choice([math.nan, math.inf, -math.inf])
    if i % 19 == 9:  # (an infinite position: ω = 0, which a kernel divides by as Python
        g_pos[rng.integers(0, 3)] = math.nan  # does, raising; the engine's are finite)
    rest = None if i % 3 == 0 else (float(rng.normal() * 0.05), float(rng.normal() * 0.05))
    return g_pos, tip, acc, quat, axis, rest


def _same(got: np.ndarray, want: np.ndarray) -> bool:
    got, want = np.asarray(got, float), np.asarray(want, float)
    nan = np.isnan(got) & np.isnan(want)
    return bool(np.all(nan | (got.view(np.int64) == want.view(np.int64))))


def test_rest_sample_and_damping_are_the_numpy_they_replaced() -> None:
    jit.load()
    fused = jit.dot_fused()
    rng = np.random.default_rng(2112)
    for i in range(6000):
        g_pos, tip, acc, quat, axis, rest = _case(rng, i)
        with np.errstate(all="ignore"):
            want = _numpy_rest_sample(g_pos, tip, acc, quat, axis)
            got = cycle._rest_sample(g_pos, tip, acc, quat, axis, fused, 2.0)
            assert _same(np.array(got), want), (i, got, want)
            want = _numpy_damping(g_pos, tip, quat, axis, rest)
            r0, r1 = rest or (0.0, 0.0)
            got = cycle._damping(g_pos, tip, quat, axis, r0, r1, rest is not None, fused)
            assert _same(got, want), (i, got, want)


def test_the_rest_sample_squares_as_python_does() -> None:
    """The rounding variants this suite catches: numpy's dot by the other rule, and ω² as
    ω·ω (what LLVM makes of a constant exponent) instead of Python's C pow — the latter
    seen where the acceleration term carries the sample (a grapple hanging plumb)."""
    jit.load()
    fused = jit.dot_fused()
    rng = np.random.default_rng(2113)
    by_square = by_rule = 0
    for i in range(30000):
        g_pos, tip, acc, quat, axis, _ = _case(rng, i)
        g_pos[:2] = tip[:2]
        acc = rng.normal(size=3) * 10.0 ** rng.uniform(0, 3)
        want = _numpy_rest_sample(g_pos, tip, acc, quat, axis)
        g = g_pos - tip
        w = 2.0 * np.pi / swing_period(vnorm(g))
        r = g[:2] + acc[:2] / (w * w)
        u, n = _numpy_heading(quat, axis)
        by_square += not _same(np.array([r @ u, r @ n]), want)
        got = cycle._rest_sample(g_pos, tip, acc, quat, axis, fused, 2.0)
        assert _same(np.array(got), want), (i, got, want)
        other = cycle._rest_sample(g_pos, tip, acc, quat, axis, not fused, 2.0)
        by_rule += not _same(np.array(other), want)
    assert by_square > 0 and by_rule > 0, (by_square, by_rule)
