"""The hand's compiled period (`atvs_study.operators.hand.hand_step`) against the numpy
it replaced in `SimulatedOperator.act`, bit for bit, on random and edge inputs."""

from __future__ import annotations

import numpy as np

from atvs_study.operators.base import axis_reading
from atvs_study.operators.hand import hand_step
from atvs_study.operators.sticks import GUIDE_AXES

_AXES = np.ascontiguousarray(GUIDE_AXES, dtype=np.int64)


def _numpy_hand(z, tremor, plan, hand, alpha, guidance, stiffness):
    """A copy of the numpy the kernel replaced (act, stop 34)."""
    drive = np.array(z, dtype=float)
    drive *= tremor
    drive += 1.0
    drive *= plan
    drive -= hand
    drive *= alpha
    new = hand + drive
    stick = np.zeros(6)
    stick[:] = new
    stick[GUIDE_AXES] += np.asarray(guidance, dtype=float).reshape(4) / stiffness
    return new, axis_reading(stick)


def _rounded_half_up(z, tremor, plan, hand, alpha, guidance, stiffness):
    """A rounding variant: the stick's count rounded half up instead of half to even."""
    new, _ = _numpy_hand(z, tremor, plan, hand, alpha, guidance, stiffness)
    stick = new.copy()
    stick[GUIDE_AXES] += np.asarray(guidance, dtype=float).reshape(4) / stiffness
    counts = np.clip(np.floor(stick * 32768 + 0.5), -32768, 32767)
    return new, counts / 32768


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """The same floats: equal bits, or NaN in both places."""
    nan = np.isnan(a) & np.isnan(b)
    return bool(np.all(nan | (a.view(np.int64) == b.view(np.int64))))


def _cases():
    rng = np.random.default_rng(7)
    for _ in range(400):
        scale = 10.0 ** rng.uniform(-6, 1)
        yield (
            rng.standard_normal(6),
            float(rng.uniform(0, 0.1)),
            np.clip(rng.standard_normal(6) * scale, -1.0, 1.0),
            rng.uniform(-1.2, 1.2, 6),
            float(rng.uniform(0, 1)),
            rng.uniform(-1, 1, (2, 2)),
            float(rng.uniform(0.5, 5)),
        )
    # stick positions on a count's half (ties), at and past the ends, ±0, NaN, ±inf:
    # tremor 0 and alpha 1 from a hand at 0 put the plan itself on the stick
    ties = (np.arange(-4, 4) + 0.5) / 32768.0
    edge = np.array([0.0, -0.0, 1.0, -1.0, 32767 / 32768, 1.5, -1.5, np.nan, np.inf, -np.inf])
    for values in (ties[:6], ties[2:], edge[:6], edge[4:]):
        yield np.zeros(6), 0.0, values, np.zeros(6), 1.0, np.zeros((2, 2)), 2.0
    # -0 everywhere, NaN or inf in the guidance and the draws
    yield -np.zeros(6), 0.0, -np.zeros(6), -np.zeros(6), 0.0, -np.zeros((2, 2)), 2.0
    yield np.full(6, np.nan), 0.02, np.ones(6), np.zeros(6), 0.1, np.full((2, 2), np.inf), 2.0
    yield np.ones(6), 0.02, np.ones(6), np.zeros(6), 0.1, np.array([[np.nan, -np.inf], [0, 1]]), 2.0


def test_hand_step_gives_the_numpy_floats() -> None:
    differ = []
    for i, case in enumerate(_cases()):
        z, tremor, plan, hand, alpha, guidance, stiffness = case
        want_hand, want_reading = _numpy_hand(*case)
        got_hand, got_reading = np.full(6, 7.0), np.full(6, 7.0)
        hand_step(z, tremor, plan, hand, alpha, guidance, stiffness, _AXES, got_hand, got_reading)
        if not (_same(got_hand, want_hand) and _same(got_reading, want_reading)):
            differ.append(i)
    assert not differ, f"cases {differ[:10]} differ"


def test_the_cases_tell_a_rounding_variant_apart() -> None:
    # half up instead of half to even: the tie cases give other readings, so the test
    # above fails on a kernel that rounds that way
    differ = [not _same(_rounded_half_up(*c)[1], _numpy_hand(*c)[1]) for c in _cases()]
    assert any(differ)


def test_hand_step_leaves_its_inputs_alone() -> None:
    plan, hand = np.full(6, 0.5), np.full(6, 0.25)
    hand_step(
        np.ones(6), 0.02, plan, hand, 0.1, np.ones((2, 2)), 2.0, _AXES, np.empty(6), np.empty(6)
    )
    assert np.all(plan == 0.5) and np.all(hand == 0.25)
