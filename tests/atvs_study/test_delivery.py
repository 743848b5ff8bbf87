"""`atvs_study.delivery`: the one rule for placed and delivered logs, against the trial
monitor and against plain box arithmetic."""

from __future__ import annotations

import numpy as np

from atvs_study.delivery import DeliveryWatch, TargetBox, placed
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
