"""loader2d-v1: the System checker, a scripted log transfer, pole contacts, PID tracking."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import sims
from atvs_study.command import Command
from atvs_study.loop import Loop, velocity_controller
from atvs_study.operators.base import NullOperator, OperatorInput
from sims import jit
from sims.base import Observation
from sims.loader2d import LOG_DENSITY, SKID_TOP, Loader2D, LoaderScenario
from sims.loader2d.system import DIRECT_CALLS, _speed_term
from sims.motors import MotorDrive
from tests.sims.checker import check_determinism, check_stability, check_system

PERIOD = 0.01
SUBSTEPS = 10


@pytest.mark.slow  # the checker's 60 s random-control run
def test_checker_passes():
    check_system(lambda: sims.make("loader2d-v1"))


def test_hydraulic_drive_is_deterministic_and_stable():
    make = lambda: sims.make("loader2d-v1", actuators="hydraulic")  # noqa: E731
    check_determinism(make, seconds=2.0)
    check_stability(make, seconds=10.0)


def test_spec_and_scenario():
    system = Loader2D()
    assert system.spec.joint_names == ("trolley", "hoist", "rotator", "claw")
    obs = system.reset(LoaderScenario(n_logs=4), seed=3)
    np.testing.assert_array_equal(obs.tip, [obs.q[0], 0.0, obs.q[1]])
    assert obs.log_pos.shape == (4, 3) and np.all(obs.log_pos[:, 1] == 0.0)
    assert system.logs_in("store_a") == (0, 1, 2, 3) and system.logs_in("store_b") == ()
    assert obs.claw_opening == pytest.approx(1.0)
    scene = system.scene()
    assert {r.name for r in scene.regions} == {"store_a", "store_b"}
    assert len(scene.obstacles) == 4 and len(scene.log_length) == 4
    for body, length, r in zip(system._logs, scene.log_length, scene.log_radius, strict=True):
        assert body.mass == pytest.approx(LOG_DENSITY * math.pi * r * r * length)
    with pytest.raises(ValueError, match=r"start and \.target"):
        LoaderScenario(start="store_b", target="store_b")


def test_fast_motor_path_equals_motor_drive():
    system = Loader2D()
    system.reset(seed=0)
    drive = MotorDrive([j.motor for j in system.spec.joints], 1e-3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        u = rng.uniform(-1, 1, 4)
        system.actuate(u)
        system.step(PERIOD, SUBSTEPS)
        np.testing.assert_allclose(
            system.efforts(), drive.effort(u, system.read().qd), rtol=1e-12, atol=1e-9
        )


class Script:
    """A scripted arbiter: each phase drives some joints to position targets."""

    def __init__(self, system: Loader2D, phases: list[tuple[list[float | None], float, float]]):
        self.system = system
        self.phases = phases
        self.i = 0
        self.t_phase = 0.0
        self.vmax = np.array([j.speed_limit for j in system.spec.joints])
        self.trace: list[Observation] = []

    @property
    def done(self) -> bool:
        return self.i >= len(self.phases)

    def command(self, inp: OperatorInput, obs: Observation, t: float) -> Command:
        self.trace.append(obs)
        ref = np.zeros(4)
        if self.done:
            return Command.direct(ref)
        targets, claw, duration = self.phases[self.i]
        reached = True
        for j, target in enumerate(targets):
            if target is not None:
                ref[j] = np.clip(2.0 * (target - obs.q[j]), -self.vmax[j], self.vmax[j])
                reached &= abs(target - obs.q[j]) < 0.01
        ref[3] = claw
        self.t_phase += PERIOD
        has_target = any(x is not None for x in targets)
        if self.t_phase >= duration or (has_target and reached and self.t_phase > 0.2):
            self.i += 1
            self.t_phase = 0.0
        return Command.direct(ref)


def transfer(offset: float, seed: int = 0) -> tuple[Loader2D, Script]:
    """Lower, grasp, lift, move, rotate (level the log), lower, release, lift."""
    system = Loader2D()
    obs = system.reset(LoaderScenario(n_logs=3), seed=seed)
    k = 2  # the top log
    r = system.scene().log_radius[k]
    x, z = obs.log_pos[k, 0] + offset, obs.log_pos[k, 2]
    open_, close, hold = 0.15, -0.15, -0.05
    phases = [
        ([x, 3.0, 0.0, None], open_, 6.0),  # over the log
        ([x, z + r + 0.29, 0.0, None], open_, 8.0),  # lower onto it
        ([None, None, None, None], close, 2.0),  # grasp
        ([None, 3.5, None, None], hold, 8.0),  # lift
        ([7.5, 3.5, None, None], hold, 10.0),  # move over store B
        (["rotate"], hold, 4.0),  # placeholder, filled in by the arbiter below
        ([None, SKID_TOP + 2 * r + 0.33, None, None], hold, 8.0),  # lower into B
        ([None, None, None, None], open_, 1.5),  # release
        ([None, 3.5, None, None], 0.0, 8.0),  # lift clear
    ]
    script = Script(system, phases)  # type: ignore[arg-type]

    class Levelling:
        # the rotate phase targets the rotator angle that makes the held log level
        def command(self, inp: OperatorInput, o: Observation, t: float) -> Command:
            if not script.done and script.phases[script.i][0] == ["rotate"]:
                tilt = 2.0 * math.atan2(-o.log_quat[k, 2], o.log_quat[k, 0])
                script.phases[script.i] = ([None, None, o.q[2] - tilt, None], hold, 4.0)
            return script.command(inp, o, t)

    loop = Loop(system, NullOperator(), Levelling())
    while not script.done:
        loop.step()
    return system, script


def test_scripted_transfer_moves_one_log_from_a_to_b():
    system, script = transfer(offset=0.0)
    assert system.logs_in("store_b") == (2,)
    assert system.logs_in("store_a") == (0, 1)
    held = [o for o in script.trace if 2 in o.held]
    assert len(held) > 100, "the log is held during lift and move"
    lifted = max(o.log_pos[2, 2] for o in held)
    assert lifted > 2.5
    # a centred grasp keeps the log level (quaternion about y: tilt = 2·asin(|q_y|))
    tilt = max(2 * math.degrees(math.asin(abs(o.log_quat[2, 2]))) for o in held)
    assert tilt < 1.0
    final = script.trace[-1]
    assert final.held == () and final.claw_opening > 0.9
    assert final.log_pos[2, 2] < 0.5  # lying on the skids of store B
    assert abs(final.log_pos[2, 0] - 7.5) < 0.1
    # the held sensor does not flicker: one transfer is one grasp and one release
    flags = [2 in o.held for o in script.trace]
    ons = sum(b and not a for a, b in itertools.pairwise(flags))
    offs = sum(a and not b for a, b in itertools.pairwise(flags))
    assert (flags[0], ons, offs) == (False, 1, 1)


def test_badly_centred_grasp_tilts_log_and_pole_contact_is_reported():
    _, script = transfer(offset=0.9)
    held = [o for o in script.trace if 2 in o.held]
    tilt = max(2 * math.degrees(math.asin(abs(o.log_quat[2, 2]))) for o in held)
    assert tilt > 3.0, "a grasp 0.9 m off the centre of mass tilts the log"
    contacts = [c for o in script.trace for c in o.contacts]
    pole = [c for c in contacts if c.a == "log2" and c.b.startswith("pole_b")]
    assert pole, "the off-centre log hits a pole of store B on the way down"
    assert all(c.impulse > 0.0 and c.t > 10.0 for c in pole)
    times = [c.t for c in contacts]
    assert times == sorted(times)


def test_grapple_pole_collision_has_time_and_impulse():
    system = Loader2D()
    obs = system.reset(LoaderScenario(n_logs=0), seed=0)
    pid = velocity_controller(system.spec, PERIOD)
    contacts = []
    for _ in range(1000):  # hoist down to pole height, then the trolley into pole_a_right
        ref = np.array([0.5 if obs.q[1] < 2.0 else 0.0, -0.5 if obs.q[1] > 1.9 else 0.0, 0, 0])
        system.actuate(pid.update(ref, obs.qd))
        system.step(PERIOD, SUBSTEPS)
        obs = system.read()
        contacts += obs.contacts
    hits = [c for c in contacts if c.a == "grapple" and c.b == "pole_a_right"]
    assert hits
    first = hits[0]
    assert 0.0 < first.t <= obs.t and first.impulse > 0.0
    assert obs.q[0] < 4.5 - 0.7  # the pole (at x = 4.5) stops the grapple head


# Documented step responses of the velocity loops (tuned gains in the spec; 100 Hz
# control, 1 kHz physics, grapple empty, a step to half the speed limit from rest; the
# claw closes). rise = 10→90 % time, overshoot and steady-state error as fractions of the
# step, error averaged over the last 0.3 s.
STEP_RESPONSE = {
    "trolley": dict(rise=0.18, overshoot=0.0, sse=0.0001),
    "hoist": dict(rise=0.14, overshoot=0.0, sse=0.0),
    "rotator": dict(rise=0.05, overshoot=0.0, sse=0.0019),
    "claw": dict(rise=0.09, overshoot=0.0, sse=0.0001),
}


def step_response(joint: int, seconds: float) -> dict[str, float]:
    system = Loader2D()
    obs = system.reset(seed=0)
    pid = velocity_controller(system.spec, PERIOD)
    ref = np.zeros(4)
    for _ in range(50):  # settle at rest under control
        system.actuate(pid.update(ref, obs.qd))
        system.step(PERIOD, SUBSTEPS)
        obs = system.read()
    target = 0.5 * system.spec.joints[joint].speed_limit * (-1.0 if joint == 3 else 1.0)
    ref[joint] = target
    y = []
    for _ in range(round(seconds / PERIOD)):
        system.actuate(pid.update(ref, obs.qd))
        system.step(PERIOD, SUBSTEPS)
        obs = system.read()
        y.append(obs.qd[joint] / target)
    y = np.array(y)
    t = np.arange(1, len(y) + 1) * PERIOD
    rise = t[np.argmax(y >= 0.9)] - t[np.argmax(y >= 0.1)]
    overshoot = max(0.0, float(y.max()) - 1.0)
    sse = abs(1.0 - float(y[-30:].mean()))
    return dict(rise=float(rise), overshoot=overshoot, sse=sse)


@pytest.mark.parametrize("name", list(STEP_RESPONSE))
def test_velocity_tracking_step_response(name):
    joint = ("trolley", "hoist", "rotator", "claw").index(name)
    got = step_response(joint, seconds=1.0 if name == "claw" else 2.0)
    want = STEP_RESPONSE[name]
    assert got["rise"] == pytest.approx(want["rise"], abs=0.02)
    assert got["overshoot"] <= want["overshoot"] + 0.02
    assert got["sse"] <= max(2 * want["sse"], 0.005)


@pytest.mark.parametrize("open_claws", ["hold", "drop"])
def test_claws_opened_in_the_air_let_the_log_go(open_claws):
    # A real grapple opened with its log in the air drops it: the claws spread wider
    # than the log. In 2D the claws open along the log and their tips stayed under it
    # ("hold", what records without the option ran): the log rose with the open grapple
    # (a dry run's "release jam", issue 15). The reference is the store's skids: the
    # log opened on 1.5 m up must come to rest on them.
    system = Loader2D(open_claws=open_claws)
    obs = system.reset(LoaderScenario(n_logs=1), seed=0)
    r = system.scene().log_radius[0]
    x, z = obs.log_pos[0, 0], obs.log_pos[0, 2]
    open_, close, hold = 0.15, -0.15, -0.05
    phases = [
        ([x, 3.0, 0.0, None], open_, 6.0),  # over the log
        ([x, z + r + 0.29, 0.0, None], open_, 8.0),  # lower onto it
        ([None, None, None, None], close, 2.0),  # grasp
        ([None, 2.5, None, None], hold, 8.0),  # lift: the log in the air
        ([None, None, None, None], open_, 3.0),  # open the claws there
        ([None, 3.5, None, None], open_, 8.0),  # rise
    ]
    script = Script(system, phases)  # type: ignore[arg-type]
    loop = Loop(system, NullOperator(), script)
    while not script.done:
        loop.step()
    lifted = max(o.log_pos[0, 2] for o in script.trace if 0 in o.held)
    assert lifted > z + 1.0  # it was carried up in the closed claws
    final = script.trace[-1]
    assert final.claw_opening > 0.9 and final.held == ()
    resting = SKID_TOP + r
    if open_claws == "drop":
        assert abs(final.log_pos[0, 2] - resting) < 0.05  # back on the skids
    else:
        assert final.log_pos[0, 2] > final.grapple_pos[2] - 0.2  # still on the open tips


def _on_ground_by_arbiters(system: Loader2D) -> list[bool]:
    """What `Loader2D._held` asked before it counted contacts: does any shape touching a
    log's body, walking its arbiters now, have the ground's collision type."""
    from sims.loader2d.dimensions import GROUND

    out = []
    for body in system._logs:
        touching: list[bool] = []

        def visit(arb, body=body, touching=touching) -> None:
            a, b = arb.shapes
            touching.append((b if a.body is body else a).collision_type == GROUND)

        body.each_arbiter(visit)
        out.append(any(touching))
    return out


@pytest.mark.parametrize("offset", [0.0, 0.9])
def test_counted_ground_contacts_equal_the_arbiters_on_every_substep(offset, monkeypatch):
    # `_held` counts (log, ground) contacts from begin/separate instead of walking each
    # held log's arbiters at every read; the two must agree after every substep of a
    # transfer (three stacked logs: the lower ones on the skids, the top one lifted off
    # them, carried, and laid down in store B; off centre it also hits a pole).
    step = Loader2D.step
    checked = [0, 0]  # substeps, substeps with a log on the ground
    top = set()  # what the last log (the top one) was seen as: on the ground or not

    def step_checked(self: Loader2D, period: float, substeps: int) -> None:
        for _ in range(substeps):
            step(self, period / substeps, 1)
            want = _on_ground_by_arbiters(self)
            assert [n > 0 for n in self._grounded] == want, self.time
            assert min(self._grounded) >= 0
            checked[0] += 1
            checked[1] += any(want)
            top.add(want[-1])

    monkeypatch.setattr(Loader2D, "step", step_checked)
    system, script = transfer(offset=offset)
    assert checked[0] > 30_000 and checked[1] > 0.99 * checked[0]
    assert top == {False, True}  # on the lower logs, then on store B's skids
    assert any(2 in o.held for o in script.trace)
    # a reset tears the world down (separate callbacks of the old space): a fresh count
    system.reset(LoaderScenario(n_logs=2), seed=1)
    assert system._grounded == [0, 0]
    system.step(PERIOD, SUBSTEPS)
    assert [n > 0 for n in system._grounded] == _on_ground_by_arbiters(system)


def _bodies_state(system: Loader2D) -> list[tuple[float, ...]]:
    return [
        (*b.position, b.angle, *b.velocity, b.angular_velocity, *b.force, b.torque)
        for b in system.space.bodies
    ]


def _twins(**kwargs) -> tuple[Loader2D, Loader2D]:
    """The substep kernel's system and one stepping in Python (its reference)."""
    fast, slow = Loader2D(**kwargs), Loader2D(**kwargs)
    slow.direct_calls = False
    return fast, slow


@pytest.mark.skipif(not DIRECT_CALLS, reason="the kernel's direct Chipmunk calls")
@pytest.mark.parametrize("seed", range(4))
def test_substep_kernel_equals_python_substeps_bit_for_bit(seed):
    # `_motor_substeps` against `Loader2D._step_python` on random signals with edge
    # values (±0, tiny, ±inf: the efforts saturate, huge) held for random substep counts,
    # three stacked logs knocked about: every body's state after every period and every
    # contact (time, impulse) the same
    rng = np.random.default_rng(seed)
    fast, slow = _twins(open_claws="drop" if seed % 2 else "hold")
    for s in (fast, slow):
        s.reset(LoaderScenario(n_logs=3), seed=seed)
    edges = np.array([0.0, -0.0, 1e-300, -5e-324, np.inf, -np.inf, 1e6])
    contacts = 0
    for k in range(1500):
        u = rng.normal(0.0, 1.0, 4) * rng.choice([0.0, 0.01, 1.0, 30.0], 4)
        if rng.random() < 0.1:
            u[rng.integers(4)] = rng.choice(edges)
        n = int(rng.choice([1, 2, 5, 10]))
        for s in (fast, slow):
            s.actuate(u)
            s.step(0.01, n)
        a, b = fast.read(), slow.read()
        assert _bodies_state(fast) == _bodies_state(slow), k
        assert a.contacts == b.contacts and a.t == b.t and a.held == b.held, k
        contacts += len(a.contacts)
    assert contacts > 0  # the kernel handed back to Python for them (more: the transfer)


@pytest.mark.skipif(not DIRECT_CALLS, reason="the kernel's direct Chipmunk calls")
def test_substep_kernel_scripted_transfer_equals_python(monkeypatch):
    # the off-centre transfer (grasp, carry, a pole hit in store B, release) with the
    # kernel and with Python substeps: the same trace, observation by observation
    traces = []
    for direct in (True, False):
        monkeypatch.setattr(Loader2D, "direct_calls", direct, raising=False)
        monkeypatch.setattr("sims.loader2d.system.DIRECT_CALLS", direct)
        system, script = transfer(offset=0.9)
        assert system.direct_calls is direct
        traces.append(script.trace)
    assert len(traces[0]) == len(traces[1]) > 1000
    for a, b in zip(*traces, strict=True):
        assert a.t == b.t and a.contacts == b.contacts and a.held == b.held
        for name in ("q", "qd", "tip", "grapple_pos", "grapple_quat", "log_pos", "log_quat"):
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), (a.t, name)


def _speed_terms(w, w_opt, inv_w2, two, out):
    for i in range(w.shape[0]):
        out[i] = _speed_term(w[i], w_opt, inv_w2, two)


def test_compiled_speed_term_equals_python_pow():
    # eq. 5.5's speed factor as the substep kernel compiles it against the Python
    # substeps' expression, on the rotator's speeds and edge values; a product in place
    # of C pow (LLVM's rewrite of a constant exponent 2) differs for ~1 in 8000 here
    import numba

    jit.load()  # `_speed_term` is registered for kernels
    kernel = numba.njit(_speed_terms)
    rng = np.random.default_rng(3)
    w = np.r_[rng.uniform(-1.2, 1.2, 400_000), [0.0, -0.0, np.inf, -np.inf, np.nan, 1e150]]
    for w_opt, inv_w2 in ((0.0, 0.25), (0.4, 1.0 / 0.7**2)):
        got = np.empty_like(w)
        kernel(w, w_opt, inv_w2, 2.0, got)
        want = np.array([math.exp(-((abs(x) - w_opt) ** 2) * inv_w2) for x in w.tolist()])
        nan = np.isnan(want)
        assert np.array_equal(nan, np.isnan(got))
        assert got[~nan].tobytes() == want[~nan].tobytes()


@pytest.mark.skipif(not DIRECT_CALLS, reason="the kernel's direct Chipmunk calls")
def test_substep_kernel_speed_term_equals_python():
    # the hinge motor's speed term (eq. 5.5) over the rotator's speed range: Python
    # squares with C pow, which differs from a product for about one value in a thousand
    rng = np.random.default_rng(11)
    fast, slow = _twins()
    for s in (fast, slow):
        s.reset(LoaderScenario(n_logs=0), seed=0)
    limit = fast.spec.joints[2].speed_limit
    for k in range(20_000):
        w = float(rng.uniform(-1.5, 1.5) * limit)
        u = np.array([0.0, 0.0, rng.normal(0.0, 1.0), 0.0])
        for s in (fast, slow):
            s._head.angular_velocity = w
            s.actuate(u)
            s.step(0.001, 1)
        assert _bodies_state(fast) == _bodies_state(slow), (k, w)
