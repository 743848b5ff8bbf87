"""Where logs are set down: clear of the forwarder's front gate, the same for automation
and simulated operator."""

import numpy as np
import pytest

from atvs_study.tasks.placement import END_MARGIN, place_xy
from sims.base import Box
from tests.atvs_study.modes_support import make_system

REGION = Box(name="bunk", center=(-3.0, 0.0, 2.3), half_size=(1.9, 1.1, 0.85))
GATE = Box(name="gate", center=(-1.05, 0.0, 2.4), half_size=(0.06, 1.15, 0.95))


def test_short_log_goes_to_the_middle():
    np.testing.assert_allclose(place_xy(REGION, [GATE], 1.0, 0.15), [-3.0, 0.0])


def test_long_log_is_moved_back_just_far_enough_to_clear_the_gate():
    half = 2.0
    x, y = place_xy(REGION, [GATE], half, 0.15, step=0.01)
    gate_back = GATE.center[0] - GATE.half_size[0]
    assert y == 0.0
    assert x + half + END_MARGIN <= gate_back + 1e-9  # clear
    assert x + 0.01 + half + END_MARGIN >= gate_back - 1e-9  # and no further than one step


def test_obstacles_above_the_log_do_not_move_it():
    beam = Box(name="beam", center=(-1.05, 0.0, 4.0), half_size=(0.06, 1.15, 0.2))
    np.testing.assert_allclose(place_xy(REGION, [beam], 2.0, 0.15), [-3.0, 0.0])


@pytest.mark.parametrize("log", range(4))
def test_forwarder_logs_placed_by_the_automation_clear_the_gate(log):
    from atvs_study.goal import TaskGoal
    from atvs_study.tasks.cycle import WorkCycle

    system = make_system("forwarder830-v1")
    scene = system.scene()
    obs = system.reset(scenario=None, seed=1)
    cycle = WorkCycle(system.spec, scene, TaskGoal(source="ground", target="bunk"))
    x, y, _ = cycle._place_point(obs, log)
    gate = next(b for b in scene.obstacles if b.name == "gate")
    front = x + 0.5 * scene.log_length[log]
    assert front < gate.center[0] - gate.half_size[0]
    bunk = scene.region("bunk")
    assert abs(x - bunk.center[0]) <= bunk.half_size[0] and y == pytest.approx(bunk.center[1])
