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


def test_a_log_swinging_on_the_grapple_keeps_the_clearance_from_the_gate():
    # the log's surface, its axis's end moved toward the gate by a swing of SWING_TOL on
    # a grapple hanging `hang` below the tip, is CLEARANCE from the gate; the end margin
    # alone (0.3 m to the axis's end) leaves 0.15 m to the surface of a log of 0.15 m
    import math

    from atvs_study.tasks.placement import CLEARANCE, SWING_TOL, place_spot

    half, r, hang = 1.7, 0.15, 1.3
    x, y = place_spot(REGION, [GATE], half, r, hang)
    gate_back = GATE.center[0] - GATE.half_size[0]
    surface = x + half + r + hang * math.sin(SWING_TOL)
    assert y == 0.0 and gate_back - surface >= CLEARANCE - 1e-9
    x_old, _ = place_xy(REGION, [GATE], half, r)
    assert gate_back - (x_old + half + r + hang * math.sin(SWING_TOL)) < CLEARANCE


@pytest.mark.parametrize("actuators", ["direct", "hydraulic"])
def test_the_simulated_operator_aims_where_the_automation_sets_the_log_down(actuators):
    # one rule for both (module doc of `placement`): the automation of a new trial (the
    # mode's default cycle_version) and the simulated operator, for every log
    import sims
    from atvs_study.modes import brief_for
    from atvs_study.operators.motor import OperatorParams
    from atvs_study.operators.pick_and_place import PickAndPlace
    from atvs_study.operators.sticks import TipStickLayout
    from tests.atvs_study.modes_support import arbiter_for

    system = sims.make("forwarder830-v1", actuators=actuators)
    obs = system.reset(scenario=None, seed=1)
    task = arbiter_for(system, "autonomous").task
    layout = TipStickLayout.for_system(system, brief_for(system, "manual").sticks)
    operator = PickAndPlace(system.scene(), task.goal, OperatorParams(), layout)
    for log in range(len(system.scene().log_length)):
        aim = operator._place_xy(log, obs)
        np.testing.assert_array_equal(aim, task._place_point(obs, log)[:2])
