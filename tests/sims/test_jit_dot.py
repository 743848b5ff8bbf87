"""`sims.jit.dot2`/`dot3`: numpy's small dot products as this host's numpy adds them."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from sims import jit
from sims.jit import dot2, dot3, kernel


@kernel("f8(f8[::1], f8[::1], b1)")
def _dot3(a, b, fused):
    return dot3(fused, a[0], a[1], a[2], b[0], b[1], b[2])


@kernel("f8(f8[::1], f8[::1], b1)")
def _dot2(a, b, fused):
    return dot2(fused, a[0], a[1], b[0], b[1])


def _exact(a: np.ndarray, b: np.ndarray, fused: bool) -> float:
    """The sum from zero, each term rounded once (fused) or its product rounded first, in
    exact rational arithmetic: an independent reference for each rule (finite inputs)."""
    acc = 0.0
    for x, y in zip(a.tolist(), b.tolist(), strict=True):
        if fused:
            acc = float(Fraction(x) * Fraction(y) + Fraction(acc))
        else:
            acc = acc + x * y
    return acc


def _vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    k = rng.integers(0, 6)
    if k < 4:
        return rng.normal(size=n) * 10.0 ** rng.uniform(-8, 8, size=n)
    if k == 4:
        return rng.choice([0.0, -0.0, 1.0, -1.0, 1.0 + 2.0**-27], size=n)
    return rng.choice([math.nan, math.inf, -math.inf, 0.0, -0.0, 2.5], size=n)


def _bits(x: float) -> bytes:
    return b"nan" if math.isnan(x) else np.float64(x).tobytes()


def test_the_dot_rule_in_force_is_numpys_and_the_other_one_is_not() -> None:
    jit.load()
    fused = jit.dot_fused()
    rng = np.random.default_rng(77)
    other = 0
    for case in range(20000):
        n = 2 + case % 2
        a, b = _vectors(rng, n), _vectors(rng, n)
        if case % 5 == 0:
            b = a.copy()  # v·v: vnorm's
        with np.errstate(all="ignore"):
            want = float(a @ b)
        kern = _dot3 if n == 3 else _dot2
        got = kern(a, b, fused)
        assert _bits(got) == _bits(want), (case, a, b, got, want)
        other += _bits(kern(a, b, not fused)) != _bits(want)
    assert other > 1000  # the rounding variant (the other rule) is caught


def test_both_rules_against_exact_arithmetic() -> None:
    jit.load()
    rng = np.random.default_rng(78)
    for case in range(4000):
        n = 2 + case % 2
        a = rng.normal(size=n) * 10.0 ** rng.uniform(-6, 6, size=n)
        b = rng.normal(size=n) * 10.0 ** rng.uniform(-6, 6, size=n)
        kern = _dot3 if n == 3 else _dot2
        for fused in (False, True):
            assert _bits(kern(a, b, fused)) == _bits(_exact(a, b, fused)), (case, fused)
    # from zero: a sum of −0 products is +0 either way (numpy's start)
    z = np.array([-0.0, -0.0, -0.0])
    one = np.ones(3)
    assert _bits(_dot3(z, one, True)) == _bits(0.0) == _bits(_dot3(z, one, False))


def test_the_probe_tells_the_rules_apart() -> None:
    x = 1.0 + 2.0**-27
    a, b = np.array([-1.0, x, 0.0]), np.array([1.0, x, 0.0])
    assert _exact(a, b, False) == 2.0**-26
    assert _exact(a, b, True) == 2.0**-26 + 2.0**-54
    assert jit.dot_fused() == (float(a @ b) != 2.0**-26)


@kernel("f8[::1](f8[:, ::1], f8[:, ::1])")
def _rows(a, b):
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        out[i] = jit.einsum_row3(a[i, 0], a[i, 1], a[i, 2], b[i, 0], b[i, 1], b[i, 2])
    return out


def test_einsum_rows_are_added_first_and_third_then_second() -> None:
    """numpy's einsum("ij,ij->i") of three columns, row by row, against `einsum_row3` on
    random rows at any scale and rows of ±0, ±inf and NaN; the in-order sum (the rounding
    variant) differs on many."""
    jit.load()
    assert jit.einsum_rows_known()
    rng = np.random.default_rng(79)
    in_order = 0
    for case in range(3000):
        k = int(rng.integers(0, 40))
        a = rng.normal(size=(k, 3)) * 10.0 ** rng.uniform(-6, 6, size=(k, 3))
        b = rng.normal(size=(k, 3))
        if case % 4 == 0:
            a = rng.choice([0.0, -0.0, 1.0, -1.0, math.inf, -math.inf, math.nan], size=(k, 3))
        with np.errstate(all="ignore"):
            want = np.einsum("ij,ij->i", a, b)
            got = _rows(a, b)
            p = a * b
            plain = (0.0 + p[:, 0] + p[:, 1]) + p[:, 2]
        for w, g, q in zip(want.tolist(), got.tolist(), plain.tolist(), strict=True):
            assert _bits(g) == _bits(w), (case, g, w)
            in_order += _bits(q) != _bits(w)
    assert in_order > 1000
