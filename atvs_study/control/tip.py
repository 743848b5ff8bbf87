"""Tip kinematics behind one interface, built from the structure the system declares.

Modes and tasks command the boom tip (forwarder) or the hoist hanging point (loader) in
world coordinates; a `TipKinematics` turns that into joint velocity references for the
system's TIP joints (thesis §5.2.2). Each kinematic structure the systems can declare
(`sims.base.TipStructure`: `Gantry`, `SlewingCrane`) is one small class here, so no loop
ever asks which system it is; a new machine of a known structure needs nothing here.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from sims.base import Gantry, JointRole, SlewingCrane, System


class TipKinematics(Protocol):
    """Position, Jacobian and inverse velocity kinematics of the TIP joints."""

    joints: np.ndarray  # indices of the TIP joints in the system's joint order
    lower: np.ndarray  # their ranges
    upper: np.ndarray

    def tip(self, q_tip: np.ndarray) -> np.ndarray:
        """(3,) tip position for TIP-joint positions ``q_tip``."""
        ...

    def jacobian(self, q_tip: np.ndarray) -> np.ndarray:
        """(3, n_tip) d tip / d q_tip."""
        ...

    def joint_velocities(self, q_tip: np.ndarray, v_tip: np.ndarray) -> np.ndarray:
        """TIP-joint velocities that move the tip at ``v_tip`` (m/s), with limit protection."""
        ...

    def tip_velocity(self, q_tip: np.ndarray, qd_tip: np.ndarray) -> np.ndarray:
        """(3,) the tip velocity TIP-joint velocities ``qd_tip`` give: ``jacobian(q) @ qd``."""
        ...

    def tips(self, q_tips: np.ndarray) -> np.ndarray:
        """(n, 3) `tip` of each row of ``q_tips`` (n, n_tip), vectorised."""
        ...

    def walk(self, q0: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """(n, n_tip): joint positions from ``q0`` (row 0) through the tip points
        ``targets`` (n, 3), one corrective `joint_velocities` step per point from the
        last reached configuration, ``q += joint_velocities(q, target − tip(q))``: a
        joint path with the redundancy resolved as the tracker resolves it."""
        ...


class GantryKinematics:
    """The loader: trolley position is the tip's x, hoist position is the tip's z.

    The Jacobian is constant; a joint at a limit is not driven further into it.
    """

    def __init__(self, joints: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        self.joints = joints
        self.lower = lower
        self.upper = upper
        self._jac = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
        # the two TIP joints' ranges as floats (`joint_velocities`), if there are two
        self._ranges = (
            tuple(
                zip(
                    np.asarray(lower, float).tolist(),
                    np.asarray(upper, float).tolist(),
                    strict=True,
                )
            )
            if np.shape(lower) == np.shape(upper) == (2,)
            else None
        )

    def tip(self, q_tip: np.ndarray) -> np.ndarray:
        return np.array([q_tip[0], 0.0, q_tip[1]])

    def jacobian(self, q_tip: np.ndarray) -> np.ndarray:
        return self._jac.copy()

    def tip_velocity(self, q_tip: np.ndarray, qd_tip: np.ndarray) -> np.ndarray:
        """``jacobian(q) @ qd`` on plain floats (the stick layout's, every period): the
        Jacobian's entries are 0 and 1, so every product is exact and the sums are too,
        in any order; numpy's product sums each row from zero (a −0 comes out +0), and a
        NaN or an infinite speed times 0 is NaN, as here."""
        x, z = np.asarray(qd_tip, dtype=float).tolist()
        return np.array([0.0 + x * 1.0 + z * 0.0, 0.0 + x * 0.0 + z * 0.0, 0.0 + x * 0.0 + z * 1.0])

    def tips(self, q_tips: np.ndarray) -> np.ndarray:
        q = np.asarray(q_tips, dtype=float)
        return np.column_stack([q[:, 0], np.zeros(len(q)), q[:, 1]])

    def walk(self, q0: np.ndarray, targets: np.ndarray) -> np.ndarray:
        q = np.empty((len(targets), len(q0)))
        q[0] = cur = np.asarray(q0, dtype=float)
        for k in range(1, len(targets)):
            cur = cur + self.joint_velocities(cur, targets[k] - self.tip(cur))
            q[k] = cur
        return q

    def joint_velocities(self, q_tip: np.ndarray, v_tip: np.ndarray) -> np.ndarray:
        ranges = self._ranges
        if ranges is not None and len(q_tip) == 2:
            # the gantry's two joints on plain floats (the masks' comparisons, without
            # their numpy calls); another joint count broadcasts through numpy below
            (lo_x, hi_x), (lo_z, hi_z) = ranges
            q_x, q_z = np.asarray(q_tip, float).tolist()
            v_x, v_z = float(v_tip[0]), float(v_tip[2])
            if (q_x >= hi_x and v_x > 0) or (q_x <= lo_x and v_x < 0):
                v_x = 0.0
            if (q_z >= hi_z and v_z > 0) or (q_z <= lo_z and v_z < 0):
                v_z = 0.0
            return np.array([v_x, v_z])
        qd = np.array([v_tip[0], v_tip[2]], dtype=float)
        blocked = ((q_tip >= self.upper) & (qd > 0)) | ((q_tip <= self.lower) & (qd < 0))
        qd[blocked] = 0.0
        return qd


def make_kinematics(system: System) -> TipKinematics:
    """The tip kinematics for ``system``, from the structure its spec declares."""
    spec = system.spec
    structure = spec.structure
    idx = spec.indices(JointRole.TIP)
    joints = [spec.joints[i] for i in idx]
    lower = np.array([j.lower for j in joints])
    upper = np.array([j.upper for j in joints])
    if isinstance(structure, Gantry):
        return GantryKinematics(idx, lower, upper)
    if isinstance(structure, SlewingCrane):
        from atvs_study.control.kinematics import CraneKinematics

        names = tuple(j.name for j in joints)
        if len(names) != 4:
            raise ValueError(f"{spec.name}: a slewing crane has four TIP joints (slew, boom, "
                             f"arm, telescope), got {names}")  # fmt: skip
        speed = np.array([j.speed_limit for j in joints])
        return CraneKinematics(structure, idx, lower, upper, speed, pose=system.base_pose)
    raise TypeError(f"{spec.name}: no tip kinematics for structure {structure!r}")
