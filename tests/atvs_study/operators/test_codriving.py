"""Co-driving in the shared modes: a sharing operator's sticks follow its own intent and
what it sees the automation do, scaled by its reliance; the mode's interaction
parameter then shapes the motion; a haptic cue enters the plan by the compliance."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from atvs_study.goal import TaskGoal
from atvs_study.operators.base import AXIS_COUNTS
from atvs_study.operators.brief import InputLaw, OperatorRole
from atvs_study.operators.motor import OperatorParams
from atvs_study.operators.population import draw_population, params_for_skill
from atvs_study.operators.simulated import SimulatedOperator
from atvs_study.operators.sticks import TipStickLayout
from atvs_study.operators.task_model import Decision, Percept
from sims.base import Observation

GOAL = TaskGoal(source="store_a", target="store_b", logs=1)
SHARED = ("blending", "trajectory", "replanning")
MOVING = {"approach", "descend", "lift", "transport", "lower", "retreat"}
# each shared mode's parameter for how the operator's input enters (not the automation's)
INTERACTION = {
    "blending": ("deflection_full", 0.8, 0.3),  # deflection of full operator authority
    # the carrot's reach after a push moved the tip off the path ("tip" and "reference"
    # interaction are one law on the loader's gantry, whose IK is linear)
    "trajectory": ("lookahead_gain", 1.5, 6.0),
    "replanning": ("along_gain", 2.0, 0.5),  # progress speed per along-path push
}


def _loader():
    try:
        import sims
        from atvs_study.modes import brief_for, make_arbiter
    except ImportError as exc:  # pragma: no cover - the platform's own packages
        pytest.skip(f"needs sims and atvs_study.modes: {exc}")
    return sims.make("loader2d-v1"), brief_for, make_arbiter


def _run(mode: str, params: OperatorParams, mode_params=None, *, seed=0, seconds=20.0):
    """Sticks (per step), whether the step was a move phase without an intervention,
    and the tip path of one seeded loader trial's first ``seconds``."""
    from atvs_study.loop import Loop
    from atvs_study.operators.simulated import make_simulated_operator

    system, brief_for, make_arbiter = _loader()
    system.reset(seed=seed)
    brief = brief_for(system, mode, mode_params)
    op = make_simulated_operator(
        system, goal=GOAL, brief=brief, params=params, rng=np.random.default_rng(seed)
    )
    loop = Loop(system, op, make_arbiter(system, mode, mode_params, goal=GOAL, seed=seed))
    sticks, moving, tips, phases = [], [], [], []
    for _ in range(round(seconds * 100)):
        rec = loop.step()
        sticks.append(np.abs(rec.inp.axes).sum())
        moving.append(op.task.phase in MOVING and op.intervening is None)
        tips.append(rec.obs.tip.copy())
        phases.append(str(op.task.phase))
    op.phase_log = np.array(phases)  # the plan's phase per step
    return np.array(sticks), np.array(moving), np.array(tips), op


def test_the_registry_gives_the_shared_modes_the_sharing_role():
    system, brief_for, _ = _loader()
    roles = {m: brief_for(system, m).role for m in (*SHARED, "autonomous", "manual")}
    assert {m for m, r in roles.items() if r is OperatorRole.SHARE} == set(SHARED)
    assert roles["autonomous"] is OperatorRole.SUPERVISE


def test_the_registry_tells_the_operator_what_its_stick_does_in_each_shared_mode():
    system, brief_for, _ = _loader()
    laws = {m: brief_for(system, m).input_law for m in SHARED}
    assert laws == {
        "blending": InputLaw.VELOCITY,  # references added before the PIDs
        "trajectory": InputLaw.OFFSET,  # the carrot tracker pulls a push back
        "replanning": InputLaw.REPLAN,  # the stick re-plans, the tracker moves the tip
    }


@pytest.mark.parametrize("mode", SHARED)
def test_a_co_driver_works_the_sticks_in_the_move_phases_and_a_supervisor_does_not(mode):
    person = params_for_skill(0.5)
    driver, moving_d, _, _ = _run(mode, replace(person, reliance=0.0))
    watcher, moving_w, _, supervisor = _run(mode, replace(person, reliance=1.0))
    assert moving_d.sum() > 300 and moving_w.sum() > 300  # seconds of move phases
    assert np.mean(driver[moving_d]) > 0.1  # pushing: a tenth of full deflection on average
    # hands off between interventions — but for the release, which is its own work in
    # every role that works the claws (the ease-up of pinned claws), whose stick its hand
    # lets go of with its neuromuscular lag in the first second and a half after
    released = np.convolve(supervisor.phase_log == "release", np.ones(150))[: len(watcher)] > 0
    assert np.max(watcher[moving_w & ~released]) < 1e-9
    assert np.max(watcher[moving_w & released], initial=0.0) < 0.05
    assert np.mean(driver[moving_d] > 0.05) > 0.3  # and not in one short burst


@pytest.mark.parametrize("mode", SHARED)
def test_the_modes_interaction_parameter_changes_a_co_drivers_trajectory(mode):
    name, default, other = INTERACTION[mode]
    person = replace(params_for_skill(0.5), reliance=0.2)
    _, _, a, _ = _run(mode, person, {name: default})
    _, _, b, _ = _run(mode, person, {name: other})
    _, _, again, _ = _run(mode, person, {name: default})
    np.testing.assert_array_equal(a, again)  # same seed, same parameter: the same path
    assert np.max(np.linalg.norm(a - b, axis=1)) > 0.05  # metres apart somewhere


def test_a_supervisors_trajectory_does_not_depend_on_the_operator_interaction_law():
    # without stick input the blending gain law has nothing to act on (an independent
    # check that the previous test's difference comes through the operator's input)
    person = replace(params_for_skill(0.5), reliance=1.0)
    _, _, a, op = _run("blending", person, {"deflection_full": 0.8}, seconds=8.0)
    _, _, b, _ = _run("blending", person, {"deflection_full": 0.3}, seconds=8.0)
    assert not op.interventions
    np.testing.assert_array_equal(a, b)


# --- the co-driving law on a still picture -----------------------------------------------

LAYOUT = TipStickLayout(tip_speed=1.0, rotator_speed=1.0)


class _Wants:
    """A task model that always wants ``v`` (m/s) in a move phase."""

    def __init__(self, v):
        self.v = np.asarray(v, dtype=float)

    def decide(self, p: Percept) -> Decision:
        return Decision(v_tip=self.v.copy(), phase="transport", moving=True)


class _Brief:
    role = OperatorRole.SHARE
    sticks = None
    works_grapple = True
    chains_legs = True


def _view(t: float, x: float) -> Observation:
    tip = np.array([x, 0.0, 1.0])
    return Observation(
        t=t,
        q=np.zeros(4),
        qd=np.zeros(4),
        tip=tip,
        grapple_pos=tip - [0.0, 0.0, 0.5],
        grapple_quat=np.array([1.0, 0.0, 0.0, 0.0]),
        claw_opening=1.0,
        log_pos=np.zeros((0, 3)),
        log_quat=np.zeros((0, 4)),
    )


def _settled_sticks(
    reliance: float, crane_speed: float, want, law: InputLaw = InputLaw.VELOCITY
) -> tuple[float, float]:
    """(right_x, left_y) — the tip's x and y — after 6 s of a crane moving at
    ``crane_speed`` (m/s along x) by itself, seen by an operator who wants the tip
    velocity ``want`` (noise off) in a mode whose input law is ``law``."""
    params = OperatorParams(reliance=reliance, noise=0.0, tremor=0.0, dead_zone=0.0)
    op = SimulatedOperator(_Wants(want), params, LAYOUT, np.random.default_rng(0))
    op.role, op.share, op.press_start = OperatorRole.SHARE, 1.0 - reliance, True
    op.input_law = law
    x = 0.0
    for k in range(600):
        t = k * 0.01
        inp = op.act(_view(t, x), np.zeros((2, 2)), t)
        x += 0.01 * crane_speed  # the automation alone moves the crane (stick ignored)
    return float(inp.axis("right_x")), float(inp.axis("left_y"))


def _settled_stick(reliance: float, crane_speed: float, want: float = 0.4) -> float:
    """right_x of `_settled_sticks` for an operator who wants ``want`` m/s along x."""
    return _settled_sticks(reliance, crane_speed, [want, 0.0, 0.0])[0]


@pytest.mark.parametrize("reliance", [0.0, 0.5, 0.7, 0.9])
def test_the_co_driver_makes_up_its_share_of_the_gap_to_its_intent(reliance):
    # the crane's motion does not answer the stick here, so the efference copy says the
    # operator's own part is its held command, and the automation's part is what is seen
    # minus it: the stick settles at (1 − reliance)·(want − seen + own) — solved for own
    want, seen = 0.4, 0.1
    stick = _settled_stick(reliance, seen, want)
    share = 1.0 - reliance
    expected = share * (want - seen) / (1.0 - share) if share < 1 else np.nan
    if reliance == 0.0:
        # nothing is left to the automation: the push grows until the speed cap
        assert stick == pytest.approx(OperatorParams().speed, abs=0.02)
    else:
        assert stick == pytest.approx(expected, abs=0.01)


@pytest.mark.parametrize("reliance", [0.0, 0.5, 0.7])
def test_where_the_stick_re_plans_the_co_driver_counts_all_it_sees_as_the_automations(
    reliance,
):
    # replanning: the stick does not move the tip, so nothing of what the operator sees
    # is its own; the stick settles at (1 − reliance)·(want − seen), where the velocity
    # law's efference copy winds it up to share·(want − seen)/(1 − share), at
    # reliance 0 to the speed cap (fails before the input law: 0.7, the cap, for 0.3)
    want, seen = 0.4, 0.1
    stick, _ = _settled_sticks(reliance, seen, [want, 0.0, 0.0], InputLaw.REPLAN)
    assert stick == pytest.approx((1.0 - reliance) * (want - seen), abs=0.01)


def test_where_a_push_buys_an_offset_the_co_driver_counts_only_its_part_along_the_motion():
    # trajectory: along the automation's motion (x) its push adds speed, as a velocity;
    # across it (y) the tracker takes a push back, so the tip's motion there is not its
    # own and the stick settles at share·want_y — the velocity law's efference copy saw
    # the automation hold it back and pushed share·want_y/(1 − share) (0.2 here, not 0.1)
    share, want = 0.5, [0.5, 0.2, 0.0]
    along, across = _settled_sticks(1.0 - share, 0.3, want, InputLaw.OFFSET)
    assert across == pytest.approx(share * want[1], abs=0.01)
    # along the motion: the efference copy as under the velocity law
    v_along, _ = _settled_sticks(1.0 - share, 0.3, want, InputLaw.VELOCITY)
    assert along == pytest.approx(v_along, abs=0.01)
    assert along == pytest.approx(share * (want[0] - 0.3) / (1.0 - share), abs=0.01)


def test_the_co_driver_eases_off_when_the_crane_already_goes_its_way():
    assert abs(_settled_stick(0.3, 0.4, 0.4)) < 0.02
    assert _settled_stick(0.3, 0.0, 0.4) > 0.2  # and pushes when it stands still
    assert _settled_stick(0.3, 0.7, 0.4) < -0.1  # and holds back when it runs ahead


class _RisesFirst:
    """A plan that goes up before going across: it holds the horizontal at zero only to
    sequence its own moves (`Decision.free_xy`, as `PickAndPlace` rising first)."""

    def decide(self, p: Percept) -> Decision:
        return Decision(
            v_tip=np.array([0.0, 0.0, 0.4]), phase="transport", moving=True, free_xy=True
        )


def test_a_co_driver_rising_first_does_not_brake_the_automations_swing():
    # the automation carries the load across at 0.5 m/s while the operator's plan would
    # first rise: its stick stays off the horizontal axes, where a plan that wants the
    # crane to stand still (no free_xy; before the flag, rising first was read so) holds
    # it back: right_x −0.50, share·0.5/(1 − share) after the efference copy's wind-up
    params = OperatorParams(reliance=0.5, noise=0.0, tremor=0.0, dead_zone=0.0)
    op = SimulatedOperator(_RisesFirst(), params, LAYOUT, np.random.default_rng(0))
    op.role, op.share, op.press_start = OperatorRole.SHARE, 0.5, True
    x = 0.0
    for k in range(600):
        t = k * 0.01
        inp = op.act(_view(t, x), np.zeros((2, 2)), t)
        x += 0.01 * 0.5
    assert abs(inp.axis("right_x")) < 0.01 and abs(inp.axis("left_y")) < 0.01
    assert _settled_sticks(0.5, 0.5, [0.0, 0.0, 0.4])[0] == pytest.approx(-0.5, abs=0.01)


def test_a_compliant_hand_lets_the_cue_into_its_plan():
    from atvs_study.operators.task_model import GoToPoint

    finals = {}
    for compliance in (0.0, 1.0):
        params = OperatorParams(compliance=compliance, stiffness=2.0, noise=0.0, tremor=0.0)
        op = SimulatedOperator(
            GoToPoint(lambda t: np.zeros(3), params, LAYOUT),
            params,
            LAYOUT,
            np.random.default_rng(0),
        )
        force = np.array([[0.0, 0.0], [0.4, 0.0]])  # right stick pushed along x
        for k in range(300):
            inp = op.act(_view(k * 0.01, 0.0), force, k * 0.01)
        finals[compliance] = inp.axis("right_x")
    assert finals[0.0] == pytest.approx(0.4 / 2.0, abs=0.5 / AXIS_COUNTS)  # only the passive give
    assert finals[1.0] == pytest.approx(2 * 0.4 / 2.0, abs=0.01)  # and the adopted cue


def test_reliance_and_compliance_are_drawn_per_person_without_moving_other_traits():
    people = draw_population(200, seed=5)
    rel = np.array([p.params.reliance for p in people])
    com = np.array([p.params.compliance for p in people])
    assert 0.0 <= rel.min() and rel.max() <= 1.0 and rel.min() < 0.15 and rel.max() > 0.85
    assert rel.mean() == pytest.approx(0.5, abs=0.05)
    assert abs(np.corrcoef(rel, com)[0, 1]) < 0.2
    assert abs(np.corrcoef(rel, [p.skill for p in people])[0, 1]) < 0.2


def _co_driver_on(crane_x, seconds: float = 8.0) -> tuple[SimulatedOperator, list[float]]:
    """A co-driver who wants 0.4 m/s along x, watching a crane at ``crane_x(t)`` that the
    automation moves by itself; its right_x stick per step."""
    params = OperatorParams(reliance=0.3, noise=0.0, tremor=0.0, stall_time=1.0)
    op = SimulatedOperator(_Wants([0.4, 0.0, 0.0]), params, LAYOUT, np.random.default_rng(0))
    op.role, op.share, op.press_start = OperatorRole.SHARE, 0.7, True
    sticks = []
    for k in range(round(seconds * 100)):
        t = k * 0.01
        sticks.append(float(op.act(_view(t, crane_x(t)), np.zeros((2, 2)), t).axis("right_x")))
    return op, sticks


def test_a_co_driver_gives_way_when_the_crane_hunts_in_place():
    # operator and automation at odds: the crane swings ±0.1 m about one spot at 0.5 Hz
    # (0.2 m/s on average, but no net progress); after the stalemate window (2 × the
    # stall time) and a choice reaction time the co-driver takes its hands off
    op, sticks = _co_driver_on(lambda t: 0.1 * np.sin(np.pi * t))
    assert [h.kind for _, h in op.interventions][:1] == ["stalemate"]
    t0 = op.interventions[0][0]
    window = 2.0 * op.params.stall_time
    assert window <= t0 <= window + op.params.delay + 1.0
    assert max(abs(s) for s in sticks[round((t0 + 1.0) * 100) : round((t0 + window) * 100)]) < 0.01
    # a crane that makes headway, even slowly, is no stalemate: the co-driver keeps on
    op, sticks = _co_driver_on(lambda t: 0.05 * t)
    assert not op.interventions and abs(sticks[-1]) > 0.1
    # and one standing still is the stall rule's (it takes the leg over)
    op, _ = _co_driver_on(lambda t: 0.0)
    assert [h.kind for _, h in op.interventions] == ["stall"]


def test_a_co_driver_takes_the_leg_over_when_the_crane_it_gave_way_to_gets_nowhere():
    # the crane hunts on about one spot after the co-driver gave way (the automation it
    # left the leg to hovers: a replanning load over the bunk did for 150 s, issue 15):
    # a stalemate window later it takes the leg over as from a stall and drives again
    # (before: it kept its hands off to the end)
    op, sticks = _co_driver_on(lambda t: 0.1 * np.sin(np.pi * t), seconds=10.0)
    kinds = [h.kind for _, h in op.interventions]
    assert kinds == ["stalemate", "stall"]
    (t0, _), (t1, _) = op.interventions
    window = 2.0 * op.params.stall_time
    assert window - 0.1 <= t1 - t0 <= window + 0.2
    assert max(abs(s) for s in sticks[round((t1 + 0.5) * 100) :]) > 0.1  # it drives
    # an automation that gets on with the leg after the give-way is left to it
    op, _ = _co_driver_on(lambda t: 0.1 * np.sin(np.pi * t) if t < 3.0 else 0.5 * (t - 3.0))
    assert [h.kind for _, h in op.interventions] == ["stalemate"]


class _Releases:
    """A task model releasing a log whose claws are pinned: it holds ``grip_open`` and
    wants the grapple eased up at 0.1 m/s (`PickAndPlace._release`)."""

    def decide(self, p: Percept) -> Decision:
        return Decision(
            v_tip=np.array([0.0, 0.0, 0.1]), buttons=frozenset({"grip_open"}), phase="release"
        )


@pytest.mark.parametrize("law", [InputLaw.VELOCITY, InputLaw.OFFSET, InputLaw.REPLAN])
@pytest.mark.parametrize("reliance", [0.3, 0.7, 0.9])
def test_a_co_driver_eases_a_pinned_grapple_up_as_fast_as_a_driver_does(reliance, law):
    # Between legs (grab, release) the automation waits for the claws and the mode passes
    # the sticks through, so the crane moves as the stick says. The co-driver works the
    # claws and eases the grapple up as a driver does, whatever its reliance and the
    # mode's input law: right_y (the tip's z) settles at 0.1 m/s of a 1 m/s full
    # deflection. Before, it co-drove a gap against an automation that was not driving:
    # (1 − reliance)·0.1 under the velocity law, less where it judged its own motion
    # the automation's (issue 15: the claws jammed on the bunk until the release timed out).
    params = OperatorParams(reliance=reliance, noise=0.0, tremor=0.0, dead_zone=0.0)
    op = SimulatedOperator(_Releases(), params, LAYOUT, np.random.default_rng(0))
    op.role, op.share, op.press_start = OperatorRole.SHARE, 1.0 - reliance, True
    op.input_law = law
    z = 1.0
    for k in range(300):
        t = k * 0.01
        view = replace(_view(t, 0.0), tip=np.array([0.0, 0.0, z]))
        inp = op.act(view, np.zeros((2, 2)), t)
        z += 0.01 * LAYOUT.tip_speed * inp.axis("right_y")  # the stick alone moves the crane
    assert inp.axis("right_y") == pytest.approx(0.1, abs=0.005)
    assert inp.button("grip_open")
    assert not op.interventions
