"""`atvs_study.delivery`: the one rule for placed and delivered logs, against the trial
monitor and against plain box arithmetic."""

from __future__ import annotations

import numpy as np

from atvs_study.delivery import DeliveryWatch, TargetBox, log_speeds, placed
from sims.base import Box

TARGET = TargetBox.of(Box(name="store_b", center=(2.0, 0.0, 0.5), half_size=(0.5, 1.0, 0.5)))


def test_placed_is_the_centre_inside_the_box_boundary_included_and_not_held():
    pos = np.array(
        [
            [2.0, 0.0, 0.5],  # the centre
            [2.5, 1.0, 1.0],  # on the corner: inside
            [2.0, 0.0, 1.01],  # 1 cm above the top (a pole top): outside
            [2.0, 0.0, 0.5],  # inside but held
            [0.0, 0.0, 0.5],  # elsewhere
        ]
    )
    assert placed(pos, (3,), TARGET) == [0, 1]
    assert placed(np.zeros((0, 3)), (), TARGET) == []


def test_placed_agrees_with_box_contains_on_random_points():
    rng = np.random.default_rng(4)
    box = Box(name="b", center=(2.0, 0.0, 0.5), half_size=(0.5, 1.0, 0.5))
    pos = rng.uniform([1.0, -2.0, -0.5], [3.0, 2.0, 1.5], size=(500, 3))
    expected = [i for i, p in enumerate(pos) if box.contains(p, margin=0.0)]
    assert placed(pos, (), TargetBox.of(box)) == expected


def watch(first: np.ndarray, settle: float = 0.03) -> DeliveryWatch:
    return DeliveryWatch(
        target=TARGET, period=0.01, rest_speed=0.05, settle_time=settle, first_pos=first
    )


def test_delivered_after_resting_placed_for_the_settle_time_and_again_after_a_grasp():
    inside = np.array([[2.0, 0.0, 0.5]])
    w = watch(np.array([[0.0, 0.0, 0.5]]))
    assert w.update(inside, ()) == []  # it jumped in: moving, not resting
    assert [w.update(inside, ()) for _ in range(3)] == [[], [], [0]]
    assert w.count == 1 and w.update(inside, ()) == []  # written once
    w.picked_up(0)
    assert w.count == 0
    assert w.update(inside, (0,)) == []  # held: not placed
    assert [w.update(inside, ()) for _ in range(3)] == [[], [], [0]]


def test_a_moving_log_is_not_delivered_even_inside_the_target():
    w = watch(np.array([[1.8, 0.0, 0.5]]))
    for k in range(10):  # sliding at 0.1 m/s, twice the rest speed
        assert w.update(np.array([[1.8 + 0.001 * (k + 1), 0.0, 0.5]]), ()) == []
    assert w.count == 0


class NumpyWatch:
    """`DeliveryWatch` as it was on arrays (stop 34), the reference of the float one."""

    def __init__(self, *, target, period, rest_speed, settle_time, first_pos):
        self.target, self.period = target, period
        self.rest_speed, self.settle_time = rest_speed, settle_time
        self._prev_pos = first_pos.copy()
        self._rest = np.zeros(first_pos.shape[0])
        self._delivered = np.zeros(first_pos.shape[0], dtype=bool)

    @property
    def count(self) -> int:
        return int(self._delivered.sum())

    def picked_up(self, log: int) -> None:
        self._delivered[log] = False
        self._rest[log] = 0.0

    def update(self, log_pos, held):
        if log_pos.shape[0] == 0:
            return []
        speed = np.linalg.norm(log_pos - self._prev_pos, axis=1) / self.period
        self._prev_pos = log_pos.copy()
        inside = np.zeros(log_pos.shape[0], dtype=bool)
        inside[placed(log_pos, held, self.target)] = True
        resting = inside & (speed <= self.rest_speed)
        self._rest = np.where(resting, self._rest + self.period, 0.0)
        newly = resting & ~self._delivered & (self._rest >= self.settle_time - 1e-9)
        self._delivered |= newly
        return [int(i) for i in np.flatnonzero(newly)]


def test_log_speeds_are_numpys_norm_bit_for_bit():
    """Random moves over many scales and the edges (±0, NaN, ±inf, overflow, underflow).
    Summing the squares as x + (y + z) instead differs on about 5 % of random rows."""
    rng = np.random.default_rng(21)
    scale = rng.choice([1e-300, 1e-8, 1e-3, 1.0, 1e3, 1e200], size=(3000, 3))
    prev = rng.normal(size=(3000, 3))
    pos = prev + rng.normal(size=(3000, 3)) * scale
    edges = np.array(
        [
            [0.0, 0.0, 0.0],
            [-0.0, 0.0, -0.0],
            [np.nan, 0.0, 0.0],
            [np.inf, 0.0, 0.0],
            [-np.inf, 1.0, 2.0],
            [1e300, 1e300, 0.0],
            [5e-324, 0.0, 5e-324],
        ]
    )
    pos, prev = np.vstack([pos, edges]), np.vstack([prev, np.zeros_like(edges)])
    for period in (0.01, 0.002, 1.0 / 3.0):
        with np.errstate(all="ignore"):  # the overflow and inf - inf rows
            expected = np.linalg.norm(pos - prev, axis=1) / period
        got = np.array(log_speeds(pos.tolist(), prev.tolist(), period))
        np.testing.assert_array_equal(got, expected)
        finite = np.isfinite(expected)
        assert got[finite].tobytes() == expected[finite].tobytes()
    assert log_speeds([], [], 0.01) == []


def test_the_watch_decides_as_the_numpy_watch_did_step_by_step():
    """Three logs wandering about the target's boundary at speeds about the rest speed,
    picked up now and then, NaN positions at times: the same deliveries at the same
    steps and the same rest times to the bit."""
    rng = np.random.default_rng(5)
    deliveries = 0
    for trial in range(25):
        period, settle = rng.choice([0.01, 0.002, 0.02]), rng.choice([0.03, 0.5, 0.1])
        first = rng.uniform([1.3, -1.2, -0.2], [2.7, 1.2, 1.2], size=(3, 3))
        kw = dict(target=TARGET, period=period, rest_speed=0.05, settle_time=settle)
        new, old = DeliveryWatch(first_pos=first, **kw), NumpyWatch(first_pos=first, **kw)
        pos = first.copy()
        for _ in range(400):
            step = rng.normal(size=(3, 3)) * 0.05 * period * rng.choice([0.3, 0.57, 1.0, 3.0])
            pos = pos + step * (rng.random((3, 1)) < 0.7)
            shown = pos.copy()
            if rng.random() < 0.01:
                shown[rng.integers(3), rng.integers(3)] = np.nan
            held = tuple(int(i) for i in np.flatnonzero(rng.random(3) < 0.05))
            for i in held:
                new.picked_up(i)
                old.picked_up(i)
            newly = new.update(shown, held)
            assert newly == old.update(shown, held), trial
            assert new.count == old.count
            deliveries += len(newly)
            assert np.array(new._rest).tobytes() == old._rest.tobytes()
    assert deliveries > 20  # the decisions were exercised, not only "still moving"
