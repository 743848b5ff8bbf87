"""The simulated operator: its delay, noise, intermittency, population and skill effects."""

from __future__ import annotations

import numpy as np
import pytest

from atvs_study.goal import TaskGoal
from atvs_study.modes import brief_for
from atvs_study.operators.base import AXES, AXIS_COUNTS, BUTTONS, OperatorInput, axis_reading
from atvs_study.operators.brief import OperatorRole
from atvs_study.operators.motor import OperatorParams, reaction_time, submovement
from atvs_study.operators.population import (
    SKILL_PROFILE,
    draw_population,
    params_for_skill,
)
from atvs_study.operators.replay_operator import ReplayExhausted, ReplayOperator
from atvs_study.operators.scripted import ScriptedOperator, Segment
from atvs_study.operators.simulated import SimulatedOperator, make_simulated_operator
from atvs_study.operators.sticks import TipStickLayout
from atvs_study.operators.task_model import GoToPoint, alignment_error
from sims.base import Observation

DT = 0.01
LAYOUT = TipStickLayout(tip_speed=1.0, rotator_speed=1.0)
RX = AXES.index("right_x")


def view(t: float, tip=(0.0, 0.0, 0.0)) -> Observation:
    """A still crane with its tip at ``tip`` (the operator sees nothing move)."""
    tip = np.asarray(tip, dtype=float)
    return Observation(
        t=t,
        q=np.zeros(4),
        qd=np.zeros(4),
        tip=tip,
        grapple_pos=tip - np.array([0.0, 0.0, 0.5]),
        grapple_quat=np.array([1.0, 0.0, 0.0, 0.0]),
        claw_opening=1.0,
        log_pos=np.zeros((0, 3)),
        log_quat=np.zeros((0, 4)),
    )


def run_point(op: SimulatedOperator, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Times and right_x stick of an operator that sees a still crane for ``seconds``."""
    times = np.arange(round(seconds / DT)) * DT
    sticks = np.array([op.act(view(t), np.zeros((2, 2)), t).axes[RX] for t in times])
    return times, sticks


def point_operator(params: OperatorParams, target, seed: int = 0) -> SimulatedOperator:
    task = GoToPoint(target, params, LAYOUT)
    return SimulatedOperator(task, params, LAYOUT, np.random.default_rng(seed))


QUIET = {"noise": 0.0, "tremor": 0.0}


@pytest.mark.parametrize("delay", [0.12, 0.2, 0.3])
def test_first_stick_movement_follows_a_target_step_after_the_delay(delay):
    # deciding at every control step, the stick moves exactly one delay after the step
    params = OperatorParams(delay=delay, decision_interval=DT, **QUIET)
    step_at = 1.0
    op = point_operator(params, lambda t: np.array([0.5 if t >= step_at else 0.0, 0.0, 0.0]))
    times, sticks = run_point(op, 2.0)
    first = times[np.flatnonzero(np.abs(sticks) > 1e-12)[0]]
    assert first - step_at == pytest.approx(delay, abs=DT + 1e-9)
    assert np.all(sticks[times < step_at + delay - DT] == 0.0)


@pytest.mark.parametrize("interval", [0.05, 0.1])
def test_deciding_every_interval_adds_at_most_one_interval_to_the_delay(interval):
    params = OperatorParams(delay=0.2, decision_interval=interval, **QUIET)
    step_at = 1.003  # between two decisions
    op = point_operator(params, lambda t: np.array([0.5 if t >= step_at else 0.0, 0.0, 0.0]))
    times, sticks = run_point(op, 2.0)
    first = times[np.flatnonzero(np.abs(sticks) > 1e-12)[0]]
    assert 0.2 - 1e-9 <= first - step_at <= 0.2 + interval + DT + 1e-9
    # and the onsets fall on the decision grid
    onsets = np.array(op.onsets)
    assert np.allclose(np.round(onsets / interval) * interval, onsets, atol=1e-9)


def test_stick_rises_with_the_neuromuscular_lag():
    params = OperatorParams(delay=0.1, lag=0.1, refractory=5.0, **QUIET)
    # far enough for a command capped at the preferred speed: held, not shrinking
    op = point_operator(params, lambda t: np.array([2.0, 0.0, 0.0]))
    _, sticks = run_point(op, 1.0)
    onset = op.onsets[0]
    plan = sticks[-1]
    # first-order: 1 − e^(−t/T) of the plan one lag after the onset (the sample at the
    # onset already moves by one step)
    k = round((onset + 0.1) / DT) - 1
    assert sticks[k] / plan == pytest.approx(1 - np.exp(-1.0), abs=0.02)


def test_the_simulated_sticks_report_16_bit_counts_as_sdl_does():
    op = point_operator(OperatorParams(delay=0.1, lag=0.1), lambda t: np.array([2.0, 0.3, 0.0]))
    _, sticks = run_point(op, 1.0)
    assert np.any(sticks != 0.0)
    counts = np.asarray(sticks) * AXIS_COUNTS
    assert np.array_equal(counts, np.rint(counts))  # whole counts: multiples of 2⁻¹⁵
    # the nearest count, within SDL's −32768…32767
    x = np.array([0.2, -0.2, 1.0, -1.0, 1.5, 0.5 / AXIS_COUNTS * 0.99, -3.0])
    expected = np.array([6554, -6554, 32767, -32768, 32767, 0, -32768]) / AXIS_COUNTS
    assert np.array_equal(axis_reading(x), expected)


def _approach(params: OperatorParams, distance: float, seconds: float) -> np.ndarray:
    """Tip positions of a quiet operator driving a K/s plant (1 m/s per full stick) to a
    point ``distance`` away."""
    op = point_operator(params, lambda t: np.array([distance, 0.0, 0.0]))
    x, xs = 0.0, []
    for t in np.arange(round(seconds / DT)) * DT:
        xs.append(x)
        x += DT * op.act(view(float(t), (x, 0.0, 0.0)), np.zeros((2, 2)), float(t)).axes[RX]
    return np.array(xs)


def test_with_an_exact_internal_model_intermittent_control_follows_continuous_control():
    # Gawthrop et al. 2011: with the system-matched hold, an intermittent controller whose
    # internal model is exact reproduces the underlying continuous law between its looks.
    # Here: no delay, a short lag, no noise, the proportional law on an integrator, whose
    # continuous solution is x = D·(1 − e^(−g·t)); refractory 0.4 s, so the whole approach
    # is made of a few submovements.
    params = OperatorParams(delay=0.0, lag=0.01, refractory=0.4, decision_interval=DT, **QUIET)
    d, g = 0.2, params.gain  # g·d = 0.3 < the preferred speed: the law is proportional
    xs = _approach(params, d, 3.0)
    t = np.arange(xs.size) * DT
    continuous = d * (1 - np.exp(-g * t))
    # within what the two control steps of start-up (lag, one step) leave behind: 3 %
    assert np.max(np.abs(xs - continuous)) < 0.03 * d
    # a zero-order hold of the same submovements (each kept for its interval) runs ahead
    # of the continuous law and overshoots: the reference the hold is tested against
    held = np.zeros_like(xs)
    x, u = 0.0, 0.0
    for k in range(1, xs.size):
        if k % round(0.4 / DT) == 1:
            u = g * (d - x)
        x += DT * u
        held[k] = x
    assert np.max(np.abs(held - continuous)) > 3 * np.max(np.abs(xs - continuous))


def test_submovement_noise_is_proportional_to_the_command():
    params = OperatorParams(noise=0.15)
    rng = np.random.default_rng(1)
    sds = []
    for amplitude in (0.1, 0.3, 0.6):
        d = np.zeros(len(AXES))
        d[RX] = amplitude
        draws = np.array([submovement(d, params, rng) for _ in range(4000)])
        sds.append(np.std(draws[:, RX]))
        # a push along x strays along y of the same stick, by the same law
        assert np.std(draws[:, AXES.index("right_y")]) == pytest.approx(sds[-1], rel=0.1)
        assert np.all(draws[:, AXES.index("left_x")] == 0.0)  # the other stick stays still
    np.testing.assert_allclose(np.array(sds) / [0.1, 0.3, 0.6], 0.15, rtol=0.08)
    assert np.all(submovement(np.zeros(len(AXES)), params, rng) == 0.0)


def test_stick_scatter_across_people_scales_with_the_signal():
    params = OperatorParams(noise=0.2, tremor=0.0, dead_zone=0.0, gain=1.0)
    spread = []
    for distance in (0.15, 0.45):
        finals = []
        for seed in range(150):
            op = point_operator(params, lambda t, d=distance: np.array([d, 0.0, 0.0]), seed)
            _, sticks = run_point(op, 1.2)
            finals.append(sticks[-1])
        spread.append(np.std(finals) / np.mean(finals))
    assert spread[0] == pytest.approx(spread[1], rel=0.3)  # same relative scatter


def test_submovements_respect_the_refractory_interval():
    params = OperatorParams(refractory=0.35, dead_zone=0.0)
    op = point_operator(params, lambda t: np.array([0.5 * np.sin(3.0 * t), 0.0, 0.0]))
    run_point(op, 6.0)
    gaps = np.diff(op.onsets)
    assert len(op.onsets) > 10
    assert np.all(gaps >= 0.35 - 1e-9)
    assert np.min(gaps) == pytest.approx(0.35, abs=DT + 1e-9)  # busy: corrects as soon as it may


def test_reaction_time_is_right_skewed_around_published_values():
    params = OperatorParams()
    rng = np.random.default_rng(3)
    rts = np.array([reaction_time(params, rng) for _ in range(20000)])
    assert 0.2 <= rts.mean() <= 0.25
    assert rts.mean() > np.median(rts)  # right-skewed
    assert rts.mean() == pytest.approx(params.rt_mu + params.rt_tau, abs=0.003)


def test_guidance_force_moves_a_compliant_hand():
    params = OperatorParams(stiffness=2.5, **QUIET)
    op = point_operator(params, lambda t: np.zeros(3))
    force = np.array([[0.0, -0.4], [0.5, 0.0]])  # left y, right x
    inp = op.act(view(0.0), force, 0.0)
    # to the stick's 16-bit reading (`axis_reading`)
    assert inp.axis("right_x") == pytest.approx(0.5 / 2.5, abs=0.5 / AXIS_COUNTS)
    assert inp.axis("left_y") == pytest.approx(-0.4 / 2.5, abs=0.5 / AXIS_COUNTS)
    assert inp.axis("right_y") == 0.0


def test_practice_shortens_delay_and_noise_down_to_a_floor():
    p = OperatorParams(delay=0.25, noise=0.2, learning=0.05, learning_floor=0.7)
    later = p.after_practice(4)
    assert later.delay == pytest.approx(0.25 * 0.95**4)
    assert later.noise < p.noise
    assert p.after_practice(1000).delay == pytest.approx(0.25 * 0.7)
    assert p.after_practice(0) is p


def test_params_are_validated():
    with pytest.raises(ValueError, match="refractory"):
        OperatorParams(refractory=0.0)
    with pytest.raises(ValueError, match="speed"):
        OperatorParams(speed=1.5)


def test_alignment_error_is_modulo_a_half_turn():
    axis = np.array([0.0, 0.0, 1.0])

    def yaw(a):
        return np.array([np.cos(a / 2), 0.0, 0.0, np.sin(a / 2)])

    assert alignment_error(yaw(0.0), yaw(0.3), axis) == pytest.approx(0.3)
    assert alignment_error(yaw(0.0), yaw(np.pi - 0.1), axis) == pytest.approx(-0.1)


# --- population -----------------------------------------------------------------------------


def test_population_is_seeded_and_stable_under_growth():
    a = draw_population(6, seed=42)
    b = draw_population(6, seed=42)
    assert a == b
    assert draw_population(3, seed=42) == a[:3]
    assert draw_population(6, seed=43) != a
    assert [p.id for p in a] == ["S01", "S02", "S03", "S04", "S05", "S06"]
    rng_a, rng_b = a[0].rng_for(2), b[0].rng_for(2)
    assert rng_a.random() == rng_b.random()


def test_skill_orders_the_parameters():
    novice, expert = params_for_skill(0.0), params_for_skill(1.0)
    assert expert.delay < novice.delay and 0.12 <= expert.delay and novice.delay <= 0.3
    assert expert.noise < novice.noise
    assert expert.refractory < novice.refractory
    assert 0.2 <= expert.refractory and novice.refractory <= 0.5
    assert expert.speed > novice.speed
    people = draw_population(60, seed=7)
    skill = np.array([p.skill for p in people])
    for name, sign in (("delay", -1), ("noise", -1), ("speed", 1)):
        values = np.array([getattr(p.params, name) for p in people])
        assert sign * np.corrcoef(skill, values)[0, 1] > 0.6, name
    for p in people:
        assert 0.12 <= p.params.delay <= 0.3 and 0.2 <= p.params.refractory <= 0.5
    assert set(SKILL_PROFILE) <= set(OperatorParams.__dataclass_fields__)


# --- scripted and replay operators ------------------------------------------------------------


def test_scripted_operator_plays_its_schedule():
    op = ScriptedOperator(
        [
            Segment(start=0.0, end=1.0, axes={"right_x": 0.5}),
            Segment(start=0.5, end=1.5, axes={"right_x": 0.7}, buttons=("grip_close",)),
        ]
    )
    g = np.zeros((2, 2))
    assert op.act(view(0.2), g, 0.2).axis("right_x") == 0.5
    both = op.act(view(0.7), g, 0.7)
    assert both.axis("right_x") == 1.0 and both.button("grip_close")
    assert op.act(view(2.0), g, 2.0).axes.tolist() == [0.0] * len(AXES)
    assert len(op.guidance_seen) == 3
    with pytest.raises(ValueError, match="unknown axis"):
        Segment(start=0, end=1, axes={"stick": 1.0})


def test_replay_operator_feeds_rows_back_in_step():
    import pandas as pd

    n = 5
    data = {"step": np.arange(n), "t": np.arange(n) * DT}
    for i, a in enumerate(AXES):
        data[f"ax_{a}"] = np.linspace(0, 1, n) * (i + 1) / 10
    for b in BUTTONS:
        data[f"btn_{b}"] = np.arange(n) % 2 == 0
    op = ReplayOperator(pd.DataFrame(data))
    got = [op.act(view(k * DT), np.zeros((2, 2)), k * DT) for k in range(n)]
    assert isinstance(got[0], OperatorInput)
    np.testing.assert_array_equal(got[3].axes, [data[f"ax_{a}"][3] for a in AXES])
    assert got[2].button("start") and not got[1].button("start")
    with pytest.raises(ReplayExhausted):
        op.act(view(n * DT), np.zeros((2, 2)), n * DT)
    op2 = ReplayOperator(pd.DataFrame(data))
    with pytest.raises(ValueError, match="out of step"):
        op2.act(view(0.5), np.zeros((2, 2)), 0.5)


# --- on a real system -------------------------------------------------------------------------


def _loader_and_modes():
    try:
        import sims
        from atvs_study.modes import make_arbiter

        system = sims.make("loader2d-v1")
    except (ImportError, KeyError) as exc:
        pytest.skip(f"needs sims loader2d-v1 and atvs_study.modes.make_arbiter: {exc}")
    return system, make_arbiter


GOAL = TaskGoal(source="store_a", target="store_b", logs=1)


def _operator_loop(
    system, make_arbiter, goal: TaskGoal, params: OperatorParams, mode: str, seed, mode_params=None
):
    """A simulated operator for ``mode`` on a freshly reset ``system``, and its loop."""
    from atvs_study.loop import Loop

    system.reset(seed=seed)
    op = make_simulated_operator(
        system,
        goal=goal,
        brief=brief_for(system, mode),
        params=params,
        rng=np.random.default_rng(seed),
    )
    arbiter = make_arbiter(system, mode, mode_params or {}, goal=goal, seed=seed)
    return op, Loop(system, op, arbiter)


def _trial(params: OperatorParams, mode: str, seed: int, limit: float = 90.0):
    """One simulated trial: completion time, vertical wobble while carrying, stick activity."""
    system, make_arbiter = _loader_and_modes()
    op, loop = _operator_loop(system, make_arbiter, GOAL, params, mode, seed)
    carry_z, activity = [], []
    for _ in range(round(limit * 100)):
        rec = loop.step()
        activity.append(float(np.abs(rec.inp.axes).sum()))
        if op.task.phase == "transport":
            carry_z.append(rec.obs.grapple_pos[2])
        if op.task.phase == "done":
            break
    z = np.array(carry_z)
    wobble = float(np.sqrt(np.mean((z - np.median(z)) ** 2))) if z.size else np.nan
    return op.task.phase == "done", rec.t, wobble, float(np.mean(activity)), op


def test_experts_finish_faster_and_with_less_path_error_than_novices():
    results = {}
    for skill in (0.0, 1.0):
        runs = [_trial(params_for_skill(skill), "manual", seed) for seed in (0, 1)]
        assert all(done for done, *_ in runs), f"skill {skill} did not deliver the log"
        results[skill] = (np.mean([r[1] for r in runs]), np.mean([r[2] for r in runs]))
    (t_novice, e_novice), (t_expert, e_expert) = results[0.0], results[1.0]
    assert t_expert < t_novice
    assert 1.3 < t_novice / t_expert < 2.5  # field spread: best 40–100 % above the worst
    assert e_expert < e_novice


def test_shared_mode_needs_less_input_than_manual():
    from dataclasses import replace

    params = replace(params_for_skill(0.5), reliance=1.0)  # the hands-off end of reliance
    done_m, _, _, act_manual, op_m = _trial(params, "manual", 0)
    done_s, _, _, act_shared, op_s = _trial(params, "trajectory", 0)
    assert done_m and done_s
    assert op_s.role is OperatorRole.SHARE and op_m.role is OperatorRole.DRIVE
    assert act_shared < 0.5 * act_manual


# --- on the forwarder -------------------------------------------------------------------------

FORWARDER_GOAL = TaskGoal(source="ground", target="bunk", logs=1)
FORWARDER_LIMIT = 180.0  # the pilot protocol's time limit


def _forwarder_trial(
    params: OperatorParams, mode: str, seed: int = 1, name: str = "forwarder830-v1"
):
    """One forwarder trial (log from the ground to the bunk) on system ``name``: completion
    time or None, and the operator (its ``tip_path`` lists the tip positions of the
    trial)."""
    try:
        import sims
        from atvs_study.modes import make_arbiter

        system = sims.make(name)
    except (ImportError, KeyError) as exc:
        pytest.skip(f"needs sims forwarder830-v1 and atvs_study.modes: {exc}")
    # the pilot forwarder's pick offset: at 0 the claws dig in and the automated approach
    # ends too low for a grab (a known defect of the new paths, issue 24)
    automated = {"pick_offset": 0.2} if mode != "manual" else {}
    op, loop = _operator_loop(
        system, make_arbiter, FORWARDER_GOAL, params, mode, seed, mode_params=automated
    )
    bunk = system.scene().region("bunk")
    rest = 0.0
    op.tip_path = []
    for _ in range(round(FORWARDER_LIMIT * loop.config.control_rate)):
        rec = loop.step()
        obs = rec.obs
        op.tip_path.append(obs.tip.copy())
        # the protocol's success rule: a released log resting in the bunk for 0.5 s
        resting = [
            i
            for i in range(len(obs.log_pos))
            if i not in obs.held and bunk.contains(obs.log_pos[i])
        ]
        rest = rest + loop.config.period if resting and op.task.phase == "done" else 0.0
        if rest >= 0.5:
            return rec.t, op
    return None, op


def test_forwarder_experts_deliver_the_log_faster_and_on_a_shorter_path_than_novices():
    from analysis.metrics import path_length

    t_novice, novice = _forwarder_trial(params_for_skill(0.0), "manual")
    t_expert, expert = _forwarder_trial(params_for_skill(1.0), "manual")
    assert t_novice is not None and t_expert is not None, (t_novice, t_expert)
    assert t_expert < t_novice < FORWARDER_LIMIT
    assert expert.layout.slew_center is not None  # swings around the column, not across it
    # path error on the same scenario (log and bunk): the excess path of sequential,
    # noisy moves makes the novice's tip travel farther (19–25 m vs 17–18 m, seeds 1–3)
    assert path_length(expert.tip_path) < 0.95 * path_length(novice.tip_path)


# v2 too: with every forwarder built lean (at 6276653) the supervised trial did not
# finish. The supervisor waited in its descent, the grapple still 0.13 m above the log's
# axis: it had entered the phase after the automation's descent had ended, and
# `_stopped_for` counts a stop only after it has seen a move. At f4011dc the same trial
# delivers at 25.24 s on v1 and 25.44 s on v2.
@pytest.mark.parametrize("name", ["forwarder830-v1", "forwarder830-v2"])
@pytest.mark.parametrize("reliance", [0.0, 1.0])
def test_forwarder_shared_mode_completes_whether_the_operator_co_drives_or_supervises(
    reliance, name
):
    from dataclasses import replace

    params = replace(params_for_skill(1.0), reliance=reliance)
    t, op = _forwarder_trial(params, "trajectory", name=name)
    assert t is not None and t < FORWARDER_LIMIT
    assert op.role is OperatorRole.SHARE


def test_the_operator_sees_a_log_as_delivered_as_the_trial_monitor_does():
    # a log left on a pole top 1 cm above store B is not delivered, for the monitor and so
    # for the operator: it goes back for it instead of calling the trial done
    import dataclasses

    from atvs_study.operators.pick_and_place import PickAndPlace

    system, _ = _loader_and_modes()
    view = system.read()
    scene = system.scene()
    b = scene.region(GOAL.target)
    layout = TipStickLayout.for_system(system, brief_for(system, "manual").sticks)
    task = PickAndPlace(scene, GOAL, OperatorParams(), layout)
    top = np.array([b.center[0], 0.0, b.center[2] + b.half_size[2]])
    quat = np.array([[1.0, 0.0, 0.0, 0.0]])
    above = dataclasses.replace(view, log_pos=top[None] + [0, 0, 0.01], log_quat=quat, held=())
    below = dataclasses.replace(view, log_pos=top[None] - [0, 0, 0.01], log_quat=quat, held=())
    assert task._in_target(above) == set() and task._in_target(below) == {0}


@pytest.mark.parametrize(("share", "lifts"), [(0.15, True), (0.9, False)])
def test_a_grapple_that_will_not_open_is_eased_up_while_releasing(share, lifts):
    # Claws closed past each other under a log swing their tips down as they open; set on
    # the support, they open at a fraction of their rate until the grapple rises (issue
    # 15: 0.07–0.1/s of a 0.46/s claw). The operator lifts the tip a little while they
    # are held back, and holds it still while they open freely.
    import dataclasses

    from atvs_study.operators.pick_and_place import Phase, PickAndPlace
    from atvs_study.operators.task_model import Percept

    system, _ = _loader_and_modes()
    start = system.read()
    layout = dataclasses.replace(
        TipStickLayout.for_system(system, brief_for(system, "manual").sticks), claw_rate=0.46
    )
    task = PickAndPlace(system.scene(), GOAL, OperatorParams(), layout)
    task.log = 0
    task._enter(Phase.RELEASE)
    rate = share * layout.claw_rate  # opening per second, seen from the first look
    zero = np.zeros(3)
    for k in range(1, 101):  # one second, well past the press taking effect
        seen = dataclasses.replace(start, t=k * DT, claw_opening=rate * k * DT, held=())
        decision = task.decide(Percept(seen, zero, zero, rate, DT))
    assert decision.phase == Phase.RELEASE and "grip_open" in decision.buttons
    if lifts:
        assert decision.v_tip[2] > 0 and np.allclose(decision.v_tip[:2], 0.0)
    else:
        assert np.allclose(decision.v_tip, 0.0)


@pytest.mark.parametrize(("opening", "holds"), [(0.35, True), (0.85, False)])
def test_claws_a_release_gave_up_on_are_held_open_while_the_grapple_rises(opening, holds):
    # After the release's timeout the operator rises away (retreat). Claws still short of
    # well open keep the open button held; let go, they stopped a third open and the log
    # still in them rose with the grapple, 2 m, before the next approach opened them
    # (issue 15). Well open, there is nothing left to press.
    import dataclasses

    from atvs_study.operators.pick_and_place import Phase, PickAndPlace
    from atvs_study.operators.task_model import Percept

    system, _ = _loader_and_modes()
    start = system.read()
    layout = TipStickLayout.for_system(system, brief_for(system, "manual").sticks)
    task = PickAndPlace(system.scene(), GOAL, OperatorParams(), layout)
    task.log = 0
    task._enter(Phase.RETREAT)
    low = np.array([0.0, 0.0, 1.5])  # the grapple just set down in the store, under the poles' tops
    seen = dataclasses.replace(
        start,
        t=DT,
        tip=start.tip - low,
        grapple_pos=start.grapple_pos - low,
        claw_opening=opening,
        held=(),
    )
    zero = np.zeros(3)
    decision = task.decide(Percept(seen, zero, zero, 0.1, DT))
    assert decision.phase == Phase.RETREAT
    assert ("grip_open" in decision.buttons) is holds
    assert decision.v_tip[2] > 0  # rising all the same


# --- the collision watch over the support ---------------------------------------------------


def _held_log_view(scene, centre, pitch_deg: float) -> Observation:
    """Log 0 held at ``centre``, its axis along x tilted by ``pitch_deg`` (+x end up),
    the grapple 0.07 m above its axis and the tip 1.3 m above that (a still picture)."""
    half = -0.5 * np.radians(pitch_deg)  # about y: a negative angle lifts the +x end
    quat = np.array([np.cos(half), 0.0, np.sin(half), 0.0])
    n = len(scene.log_length)
    log_pos = np.zeros((n, 3))
    log_pos[0] = centre
    log_quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    log_quat[0] = quat
    grapple = np.asarray(centre, float) + np.array([0.0, 0.0, 0.07])
    return Observation(
        t=0.0,
        q=np.zeros(4),
        qd=np.zeros(4),
        tip=grapple + np.array([0.0, 0.0, 1.3]),
        grapple_pos=grapple,
        grapple_quat=np.array([1.0, 0.0, 0.0, 0.0]),
        claw_opening=0.0,
        log_pos=log_pos,
        log_quat=log_quat,
        held=(0,),
    )


def test_a_log_lowered_over_the_bunk_is_not_seen_going_through_it_into_the_frame():
    # S03's trajectory trial 3 of the seed-1 demo with cycle_version 10: a log hanging
    # pitched 13° over the bunk, its low end past the rear bunk above the rear frame, was
    # lowered at 0.4 m/s; the watch extrapolated that end straight down through the
    # bunk's floor into the frame, braked and lifted, lowered again — 150 s above the
    # bunk. The reference is the geometry: the bunk's floor lies above the rear frame's
    # top, so a log coming to rest on the floor cannot reach the frame.
    import sims

    system = sims.make("forwarder830-v1")
    system.reset(seed=0)
    scene = system.scene()
    goal = TaskGoal(source="ground", target="bunk", logs=1)
    op = make_simulated_operator(
        system,
        goal=goal,
        brief=brief_for(system, "trajectory"),
        params=OperatorParams(),
        rng=np.random.default_rng(0),
    )
    bunk, frame = scene.region("bunk"), next(b for b in scene.obstacles if b.name == "rear_frame")
    floor = bunk.center[2] - bunk.half_size[2]
    radius = scene.log_radius[0]
    assert frame.center[2] + frame.half_size[2] + 0.05 < floor + radius - 0.1
    down = np.array([0.0, 0.0, -0.4]) * OperatorParams().anticipation
    # the trial's picture (29.9 s): centre over the bunk, the low end beyond its rear end
    over = _held_log_view(scene, (-3.46, -0.05, 2.01), 13.2)
    length = scene.log_length[0]
    low_end_x = -3.46 - 0.5 * length * np.cos(np.radians(13.2))
    assert low_end_x < bunk.center[0] - bunk.half_size[0]  # it overhangs the bunk
    assert op._collision_ahead(over, down) is None
    # the control: the same view watched as before, with no support taking the load
    blind = op._support
    op._support = None
    assert op._collision_ahead(over, down) == "rear_frame"
    op._support = blind
    # the watch still sees what stands on the bunk: the same descent onto a stake's top
    stake = next(b for b in scene.obstacles if b.name == "stake_1")
    above_stake = (stake.center[0], stake.center[1], stake.center[2] + stake.half_size[2] + 0.2)
    assert op._collision_ahead(_held_log_view(scene, above_stake, 0.0), down) == "stake_1"
    # ... and a load lowered onto the frames where no bunk takes it (in front of the gate)
    gate = next(b for b in scene.obstacles if b.name == "gate")
    ahead_of_gate = (gate.center[0] + 0.45 + 0.5 * length, 0.0, frame.center[2] + 0.6)
    seen = op._collision_ahead(_held_log_view(scene, ahead_of_gate, 0.0), down)
    assert seen in ("rear_frame", "front_frame")
