"""One checker run over every `System` (in the spirit of an environment checker).

`check_system(make)` asserts interface conformance, reset/seed determinism, finite state
and no energy blow-up under random bounded control. ``make`` builds a fresh system.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sims.base import (
    Gantry,
    GrappleAxes,
    JointKind,
    JointRole,
    JointSticks,
    MujocoEngine,
    Observation,
    PymunkEngine,
    Scene,
    SlewingCrane,
    System,
)

# TIP joints each kinematic structure moves
TIP_JOINTS = {Gantry: 2, SlewingCrane: 4}


def _obs_arrays(obs: Observation) -> list[np.ndarray]:
    return [
        np.asarray(obs.t),
        obs.q,
        obs.qd,
        obs.tip,
        obs.grapple_pos,
        obs.grapple_quat,
        np.asarray(obs.claw_opening),
        obs.log_pos,
        obs.log_quat,
    ]


def check_spec(system: System) -> None:
    spec = system.spec
    assert isinstance(system, System), "does not implement sims.base.System"
    assert spec.joints, "a system has actuated joints"
    assert len(set(spec.joint_names)) == len(spec.joint_names), "joint names are unique"
    for j in spec.joints:
        assert j.lower < j.upper, f"{j.name}: lower < upper"
        assert j.u_limit > 0 and j.speed_limit > 0, f"{j.name}: positive limits"
        assert isinstance(j.kind, JointKind)
        assert j.gains.ki > 0, f"{j.name}: the differential PID needs integral action"
    assert spec.indices(JointRole.TIP).size > 0, "a system has TIP joints"
    assert isinstance(system.scene(), Scene)
    check_description(system)


def check_description(system: System) -> None:
    """What the machine is, complete: structure, joint sticks, grapple axes, and the
    declared capabilities (scenario, base pose, engine) answer with the declared types."""
    spec = system.spec
    n_tip = spec.indices(JointRole.TIP).size
    assert type(spec.structure) in TIP_JOINTS, f"unknown structure {spec.structure!r}"
    assert n_tip == TIP_JOINTS[type(spec.structure)], "the structure moves the TIP joints"
    if isinstance(spec.structure, SlewingCrane):
        links = [spec.structure.L1, spec.structure.L2, spec.structure.L3]
        assert all(np.isfinite(x) and x > 0 for x in links), "link lengths are positive"
    sticks = spec.joint_sticks
    assert isinstance(sticks, JointSticks)
    assert len(sticks.tip) == n_tip, "one stick axis per TIP joint"
    axes = [*sticks.tip, sticks.rotator]
    assert len(set(axes)) == len(axes), "each stick axis drives one joint"
    assert isinstance(spec.grapple, GrappleAxes)
    for axis in (spec.grapple.rotator_axis, spec.grapple.grip_axis, spec.grapple.log_axis):
        np.testing.assert_allclose(np.linalg.norm(axis), 1.0, atol=1e-12)
    pos, rot = system.base_pose()
    assert np.shape(pos) == (3,) and np.shape(rot) == (3, 3)
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-9)
    assert isinstance(system.engine(), MujocoEngine | PymunkEngine | None)
    assert system.scenario is not None, "a system starts from its default scenario"


def check_observation(system: System, obs: Observation) -> None:
    n = len(system.spec.joints)
    assert obs.q.shape == (n,) and obs.qd.shape == (n,)
    assert obs.tip.shape == (3,) and obs.grapple_pos.shape == (3,)
    assert obs.grapple_quat.shape == (4,)
    np.testing.assert_allclose(np.linalg.norm(obs.grapple_quat), 1.0, atol=1e-6)
    assert obs.log_pos.ndim == 2 and obs.log_pos.shape[1] == 3
    assert obs.log_quat.shape == (len(obs.log_pos), 4)
    assert 0.0 <= obs.claw_opening <= 1.0 + 1e-6
    for a in _obs_arrays(obs):
        assert np.all(np.isfinite(a)), "observation is finite"


def random_control(
    system: System, seconds: float, seed: int, *, hold: float = 0.5, rate: float = 100.0
) -> list[Observation]:
    """Random control signals within ±u_limit, each held for ``hold`` seconds."""
    rng = np.random.default_rng(seed)
    u_limit = np.array([j.u_limit for j in system.spec.joints])
    steps_per_hold = max(1, round(hold * rate))
    substeps = round(system.spec.physics_rate / rate)
    out = []
    u = np.zeros_like(u_limit)
    for k in range(round(seconds * rate)):
        if k % steps_per_hold == 0:
            u = rng.uniform(-1.0, 1.0, size=u_limit.shape) * u_limit
        system.actuate(u)
        system.step(1.0 / rate, substeps)
        out.append(system.read())
    return out


def check_determinism(make: Callable[[], System], seconds: float = 3.0) -> None:
    runs = []
    for _ in range(2):
        system = make()
        first = system.reset(seed=7)
        runs.append([first, *random_control(system, seconds, seed=3)])
    for a, b in zip(runs[0], runs[1], strict=True):
        for x, y in zip(_obs_arrays(a), _obs_arrays(b), strict=True):
            np.testing.assert_array_equal(x, y)
    # Reset on the same object must give the same start as a fresh object.
    system = make()
    system.reset(seed=7)
    random_control(system, 0.5, seed=5)
    again = system.reset(seed=7)
    for x, y in zip(_obs_arrays(again), _obs_arrays(runs[0][0]), strict=True):
        np.testing.assert_array_equal(x, y)


def check_stability(
    make: Callable[[], System], seconds: float = 60.0, speed_factor: float = 10.0
) -> None:
    """Random bounded control for ``seconds``: finite, and no body speeds up without bound.

    Random control rams the grapple into stops and the ground; light parts then spike
    briefly above their nominal speed. A blow-up is an order of magnitude beyond it, so
    the bound is ``speed_factor`` (10) times the nominal speed plus 1.
    """
    system = make()
    obs0 = system.reset(seed=1)
    check_observation(system, obs0)
    limits = np.array([j.speed_limit for j in system.spec.joints])
    prev = obs0
    rate = 100.0
    worst_log_speed = 0.0
    for obs in random_control(system, seconds, seed=11, rate=rate):
        check_observation(system, obs)
        assert np.all(np.abs(obs.qd) <= speed_factor * limits + 1.0), (
            f"joint speeds {obs.qd} beyond {speed_factor}× limits {limits}"
        )
        if len(obs.log_pos):
            v = np.linalg.norm(obs.log_pos - prev.log_pos, axis=1) * rate
            worst_log_speed = max(worst_log_speed, float(v.max()))
        prev = obs
    assert worst_log_speed < 25.0, f"a log reached {worst_log_speed:.1f} m/s"
    assert system.time > seconds - 1e-6


def check_system(make: Callable[[], System], *, seconds: float = 60.0) -> None:
    system = make()
    check_spec(system)
    check_observation(system, system.reset(seed=0))
    check_determinism(make)
    check_stability(make, seconds=seconds)
