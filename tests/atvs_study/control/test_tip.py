"""The gantry's tip kinematics: its two-joint path on floats against the numpy masks."""

import numpy as np
import pytest

from atvs_study.control.tip import GantryKinematics


def masks_reference(kin: GantryKinematics, q_tip, v_tip) -> np.ndarray:
    """`GantryKinematics.joint_velocities` as it was before its float path (stop 34)."""
    qd = np.array([v_tip[0], v_tip[2]], dtype=float)
    blocked = ((q_tip >= kin.upper) & (qd > 0)) | ((q_tip <= kin.lower) & (qd < 0))
    qd[blocked] = 0.0
    return qd


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    nan = np.isnan(a)
    return (
        a.shape == b.shape
        and np.array_equal(nan, np.isnan(b))
        and a[~nan].tobytes() == b[~nan].tobytes()
    )


@pytest.mark.parametrize("seed", range(5))
def test_two_joint_float_path_equals_the_masks(seed):
    # random joint positions around and exactly at the limits, tip velocities with ±0,
    # ±inf and NaN: the same floats (signed zeros included) as the numpy masks
    rng = np.random.default_rng(seed)
    lower, upper = np.array([-1.0, 0.2]), np.array([9.0, 4.0])
    kin = GantryKinematics(np.array([0, 1]), lower, upper)
    edges = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 1e-300])
    for _ in range(5000):
        q = rng.uniform(lower - 1.0, upper + 1.0)
        pick = rng.random(2)
        q = np.where(pick < 0.2, lower, np.where(pick > 0.8, upper, q))
        v = rng.normal(0.0, 1.0, 3)
        if rng.random() < 0.3:
            v[rng.integers(3)] = rng.choice(edges)
        if rng.random() < 0.05:
            q[rng.integers(2)] = rng.choice(edges)
        got = kin.joint_velocities(q, v)
        assert _same(got, masks_reference(kin, q, v)), (q, v, got)
        assert _same(kin.joint_velocities(list(q), list(v)), got)


def test_other_joint_counts_broadcast_as_before():
    # a one-joint stand-in (the runner tests' shuttle) still goes through the masks
    kin = GantryKinematics(np.array([0]), np.array([0.0]), np.array([1.0]))
    q, v = np.array([1.0]), np.array([0.5, 0.0, -0.25])
    assert _same(kin.joint_velocities(q, v), masks_reference(kin, q, v))


def test_tip_velocity_on_floats_is_the_jacobian_product():
    # every pair of special and random speeds: the same floats (signed zeros included,
    # NaN where numpy's product gives NaN) as ``jacobian(q) @ qd``
    kin = GantryKinematics(np.array([0, 1]), np.array([0.0, 0.0]), np.array([9.0, 5.0]))
    rng = np.random.default_rng(7)
    special = [0.0, -0.0, 1.0, -2.5, np.inf, -np.inf, np.nan, 5e-324, -1e308]
    values = special + rng.normal(size=8).tolist()
    q = np.array([1.0, 2.0])
    plain = 0
    for x in values:
        for z in values:
            qd = np.array([x, z])
            with np.errstate(invalid="ignore"):
                want = kin.jacobian(q) @ qd
            got = kin.tip_velocity(q, qd)
            assert _same(got, want), (x, z, got, want)
            # the variant summed without numpy's leading zero keeps −0 where it gives +0
            v = np.array([x * 1.0 + z * 0.0, x * 0.0 + z * 0.0, x * 0.0 + z * 1.0])
            plain += not _same(v, want)
    assert plain > 0
