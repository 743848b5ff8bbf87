"""Stick layouts: logical axes to joint-velocity references, and back (thesis §5.2.2, §7.2).

Two layouts, chosen by the mode parameter ``control``:

``joint``  each axis drives one joint, as on the real machine's two joysticks. Which
           axis drives which joint is the machine's own (`SystemSpec.joint_sticks`):
           on the forwarder left x = slew, left y = main boom, right y = outer boom
           (arm), right x = telescope, right twist = rotator — the usual Scandinavian
           two-lever pattern; on the loader right x = trolley, right y = hoist,
           left x = rotator — the same hand positions as its boom-tip layout, since a
           gantry's joints *are* the tip's x and z.

           A protocol may override any of it with ``joint_axes``, e.g.
           ``"boom=-left_y,rotator=left_twist"`` (a leading ``-`` flips the sign).
``tip``    boom-tip control through the weighted pseudo-inverse IK (§5.2.2): right x and
           right y move the tip along world x and z, left y along world y (forwarder),
           left x turns the rotator. Full deflection is ``tip_speed`` m/s; by default (0) the
           machine's: the speed a straight tip move keeps with every joint within its
           speed limit at the middle of the joint ranges, what a coordinated joint move
           reaches (`atvs_study.operators.sticks.coordinated_tip_speed`).

In both, the claws are worked by buttons (``grip_close`` → −, ``grip_open`` → +, at the
claw's speed limit), steering and wheels are not on the crane sticks (the machine is
parked while the crane works), and an axis inside ``deadband`` is zero; outside it the
deflection is rescaled so that the response starts at zero (no jump at the dead-band).

Joint references are ``deflection × JointSpec.speed_limit``; tip references that would
ask a joint for more than its limit are scaled down as a whole, keeping the direction.

`StickLayout.input_for` is the inverse: the stick input that would produce given joint or tip
velocities. Simulated operators use it to turn an intention into stick positions; the
guidance mode uses it to express a desired motion as a force on the sticks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from atvs_study.control.tip import TipKinematics
from atvs_study.operators.base import AXES, BUTTONS, N_AXES, N_BUTTONS, OperatorInput
from atvs_study.operators.sticks import coordinated_tip_speed
from sims.base import JointRole, Observation, SystemSpec
from sims.jit import jitable, kernel

# Boom-tip layout: world x, y, z velocity from these axes; rotator from ROT_AXIS.
TIP_AXES: tuple[str, str, str] = ("right_x", "left_y", "right_y")
TIP_ROTATOR_AXIS = "left_x"

_CLOSE = BUTTONS.index("grip_close")
_OPEN = BUTTONS.index("grip_open")
# `StickLayout.guidance`: the axes of (left x, left y), (right x, right y)
_GUIDE_AXES = np.array([AXES.index(a) for a in ("left_x", "left_y", "right_x", "right_y")])


@dataclass(frozen=True, kw_only=True)
class OperatorRef:
    """What the operator asks for this period, in both joint and tip space."""

    qd: np.ndarray  # (n,) joint velocity references, spec order
    v_tip: np.ndarray  # (3,) the tip velocity those references mean (m/s)
    deflection: float  # 0..1, the largest motion-axis deflection after the dead-band


@jitable
def _dead(x, db):
    """One axis of `_deadband`."""
    m = (abs(x) - db) / (1.0 - db)
    m = m if m > 0.0 or m != m else 0.0  # np.maximum(m, 0.0); |a| − db is never −0
    m = m if m < 1.0 or m != m else 1.0  # np.minimum(m, 1.0)
    sign = 1.0 if x > 0.0 else (-1.0 if x < 0.0 else (0.0 if x == 0.0 else x))  # np.sign
    return sign * m


@kernel("f8[::1](f8[:], f8)")
def _deadband(a, db):
    """Each axis with the dead-band ``db`` taken out and rescaled to 0..1, its sign
    kept: sign(a)·clip((|a| − db) / (1 − db), 0, 1), compiled (issue 21: every control
    period) in numpy's operations, NaN kept as np.maximum/np.minimum keep it."""
    out = np.empty(a.size)
    for i in range(a.size):
        out[i] = _dead(a[i], db)
    return out


# (axes, db, qd, on, on_axis, on_sign, on_limit, claw, direction, limits, motion_axes)
@kernel("Tuple((f8[::1], f8))(f8[::1], f8, f8[::1], i8[::1], i8[::1], f8[::1], f8[::1], i8[::1], f8, f8[::1], i8[::1])")  # fmt: skip # noqa: E501
def _joint_refs(axes, db, qd, on, on_axis, on_sign, on_limit, claw, direction, limits, motion_axes):  # fmt: skip # noqa: E501
    """`StickLayout.refs` past the tip layout's IK, compiled (issue 21: every control
    period): the raw ``axes`` dead-banded by ``db`` (`_deadband`'s, in the kernel: the
    joint layout needs them nowhere else), each joint ``on`` a stick into ``qd`` at its
    axis's dead-banded deflection × sign × speed limit (the joint layout; none in the
    tip layout), and returned: those
    references plus the claws' (``direction`` × their speed limits, added to every joint
    as numpy's ``qd + claws`` adds, so a −0 comes out +0), and the largest |deflection|
    over the motion axes, 0 at least (a NaN kept, as numpy's max keeps it)."""
    a = np.empty(axes.size)
    for i in range(axes.size):
        a[i] = _dead(axes[i], db)
    for k in range(on.size):
        qd[on[k]] = a[on_axis[k]] * on_sign[k] * on_limit[k]
    claws = np.zeros(qd.size)
    for k in range(claw.size):
        claws[claw[k]] = direction * limits[claw[k]]
    out = np.empty(qd.size)
    for i in range(qd.size):
        out[i] = qd[i] + claws[i]
    deflection = 0.0
    for k in range(motion_axes.size):
        x = abs(a[motion_axes[k]])
        if deflection == deflection and (x > deflection or x != x):
            deflection = x
    return out, deflection


def _undeadband(x: np.ndarray, db: float) -> np.ndarray:
    x = np.minimum(np.maximum(x, -1.0), 1.0)  # np.clip(x, -1, 1) without its wrapper
    return np.where(x == 0, 0.0, np.sign(x) * (db + np.abs(x) * (1.0 - db)))


def parse_joint_axes(text: str, spec: SystemSpec) -> dict[int, tuple[int, float]]:
    """``"boom=-left_y,rotator=left_twist"`` → {joint index: (axis index, sign)}."""
    out: dict[int, tuple[int, float]] = {}
    for item in filter(None, (x.strip() for x in text.split(","))):
        joint, _, axis = item.partition("=")
        joint, axis = joint.strip(), axis.strip()
        sign = -1.0 if axis.startswith("-") else 1.0
        axis = axis.lstrip("+-")
        if joint not in spec.joint_names:
            raise ValueError(f"joint_axes: no joint {joint!r}; joints: {spec.joint_names}")
        if axis not in AXES:
            raise ValueError(f"joint_axes: no axis {axis!r}; axes: {AXES}")
        out[spec.index(joint)] = (AXES.index(axis), sign)
    return out


class StickLayout:
    """One stick layout for one system (see the module docstring)."""

    def __init__(
        self,
        spec: SystemSpec,
        kin: TipKinematics,
        *,
        control: str = "joint",
        tip_speed: float = 0.0,
        deadband: float = 0.05,
        joint_axes: str = "",
    ) -> None:
        if control not in ("joint", "tip"):
            raise ValueError(f"control must be 'joint' or 'tip', got {control!r}")
        if not 0 <= deadband < 1:
            raise ValueError("deadband must be in 0..1")
        self.spec = spec
        self.kin = kin
        self.control = control
        # 0: what the machine's joint speed limits give a coordinated straight move
        self.tip_speed = float(tip_speed) if tip_speed > 0 else coordinated_tip_speed(spec, kin)
        self.deadband = float(deadband)
        n = len(spec.joints)
        self.limits = np.array([j.speed_limit for j in spec.joints])
        self.tip = spec.indices(JointRole.TIP)
        self.rot = spec.indices(JointRole.ROTATOR)
        self.claw = spec.indices(JointRole.CLAW)
        # joint control: each joint's (axis, sign); -1 = not on the sticks
        self.axis_of = np.full(n, -1)
        self.sign_of = np.ones(n)
        tip_axes, rot_axis = spec.joint_sticks.tip, spec.joint_sticks.rotator
        for k, i in enumerate(self.tip):
            if k < len(tip_axes):
                self.axis_of[i] = AXES.index(tip_axes[k])
        for i in self.rot[:1]:
            self.axis_of[i] = AXES.index(rot_axis)
        for i, (a, sgn) in parse_joint_axes(joint_axes, spec).items():
            self.axis_of[self.axis_of == a] = -1  # an axis drives one joint only
            self.axis_of[i], self.sign_of[i] = a, sgn
        self._tip_axes = np.array([AXES.index(a) for a in TIP_AXES])
        self._tip_rot_axis = AXES.index(TIP_ROTATOR_AXIS)
        if control == "joint":
            self.motion_axes = np.unique(self.axis_of[self.axis_of >= 0])
        else:
            self.motion_axes = np.unique([*self._tip_axes, self._tip_rot_axis])
        # per-step constants of `refs`: the joints on the sticks and their axes
        self._on = np.flatnonzero(self.axis_of >= 0)
        self._on_axis = self.axis_of[self._on]
        self._on_sign = self.sign_of[self._on]
        self._on_limit = self.limits[self._on]
        self._on_scale = self._on_sign * self._on_limit
        self._off = np.zeros(0, dtype=np.int64)  # the tip layout: no joint on an axis
        self.motion_axes = np.ascontiguousarray(self.motion_axes, dtype=np.int64)

    # -- forward: sticks to references -------------------------------------------------
    def refs(self, inp: OperatorInput, obs: Observation) -> OperatorRef:
        axes = np.ascontiguousarray(inp.axes, dtype=float)
        qd = np.zeros(len(self.spec.joints))
        q_tip = obs.q[self.tip]
        buttons = inp.buttons
        claw = float(bool(buttons[_OPEN])) - float(bool(buttons[_CLOSE]))  # open +, close −
        if self.control == "joint":
            on = self._on  # each its axis's joint: `_joint_refs` places them
        else:
            on = self._off
            a = _deadband(axes, self.deadband)  # (`_joint_refs` dead-bands them again)
            v_tip = a[self._tip_axes] * self.tip_speed
            qd[self.tip] = self.kin.joint_velocities(q_tip, v_tip)
            qd = scale_tip(qd, self.tip, self.limits)
            for i in self.rot[:1]:
                qd[i] = a[self._tip_rot_axis] * self.limits[i]
        out, deflection = _joint_refs(
            axes, self.deadband, qd, on, self._on_axis, self._on_sign, self._on_limit,
            self.claw, claw, self.limits, self.motion_axes,
        )  # fmt: skip
        if self.control == "joint":
            v_tip = self.kin.tip_velocity(q_tip, qd[self.tip])  # the sticks' joints, no claws
        return OperatorRef(qd=out, v_tip=np.asarray(v_tip, dtype=float), deflection=deflection)

    # -- inverse: references to sticks -------------------------------------------------
    def axes_for(
        self,
        obs: Observation,
        *,
        qd: np.ndarray | None = None,
        v_tip: np.ndarray | None = None,
        raw: bool = False,
    ) -> np.ndarray:
        """The axes (AXES order, −1..1) that would ask for ``qd`` and/or ``v_tip``.

        ``v_tip`` (m/s) takes precedence over the TIP joints of ``qd``; the other joints
        of ``qd`` (the rotator) are read from ``qd``. Values beyond full deflection clip.
        ``raw`` skips the dead-band compensation: a direction on the sticks (guidance
        forces) rather than a stick position to hold.
        """
        n = len(self.spec.joints)
        qd = np.zeros(n) if qd is None else np.asarray(qd, dtype=float)
        x = np.zeros(N_AXES)
        q_tip = obs.q[self.tip]
        if self.control == "joint":
            qd = qd.copy()
            if v_tip is not None:
                qd[self.tip] = self.kin.joint_velocities(q_tip, np.asarray(v_tip, dtype=float))
            x[self._on_axis] = qd[self._on] / self._on_scale
        else:
            if v_tip is None:
                v_tip = self.kin.tip_velocity(q_tip, qd[self.tip])
            x[self._tip_axes] = np.asarray(v_tip, dtype=float) / self.tip_speed
            for i in self.rot[:1]:
                x[self._tip_rot_axis] = qd[i] / self.limits[i]
        if raw:
            return np.minimum(np.maximum(x, -1.0), 1.0)  # np.clip(x, -1, 1)
        return _undeadband(x, self.deadband)

    def input_for(
        self,
        obs: Observation,
        *,
        qd: np.ndarray | None = None,
        v_tip: np.ndarray | None = None,
    ) -> OperatorInput:
        """`axes_for` plus the claw buttons for the sign of the CLAW joints in ``qd``."""
        buttons = np.zeros(N_BUTTONS, dtype=bool)
        if qd is not None and self.claw.size:
            c = float(np.asarray(qd)[self.claw[0]])
            buttons[_CLOSE] = c < 0
            buttons[_OPEN] = c > 0
        return OperatorInput(self.axes_for(obs, qd=qd, v_tip=v_tip), buttons)

    def guidance(self, axes: np.ndarray) -> np.ndarray:
        """Per-stick (left, right) x/y force from an axes vector, shape (2, 2)."""
        return np.asarray(axes, dtype=float)[_GUIDE_AXES].reshape(2, 2)


def scale_tip(qd: np.ndarray, tip: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Scale the TIP joints together so none exceeds its speed limit (keeps the direction);
    clip every other joint to its own limit. ``qd`` and ``limits`` (> 0) float64, ``tip``
    int64 indices (`SystemSpec.indices`)."""
    return _scale_tip(qd, tip, limits)


@kernel("f8[::1](f8[:], i8[:], f8[:])")
def _scale_tip(qd, tip, limits):
    """`scale_tip` compiled (issue 21: every mode, every control period): each joint
    clipped to ±its limit as np.clip would (NaN kept), then the TIP joints divided by
    the largest of |qdᵢ| / limitᵢ over them when it is past 1 (any NaN: NaN, as numpy's
    max and then Python's ``max(ratio, 1.0)``)."""
    n = qd.size
    out = np.empty(n)
    for i in range(n):
        x, hi = qd[i], limits[i]
        x = x if x > -hi or x != x else -hi  # np.maximum(qd, -limits)
        out[i] = x if x < hi or x != x else hi  # np.minimum(·, limits)
    if tip.size:
        ratio = abs(qd[tip[0]]) / limits[tip[0]]
        for k in range(1, tip.size):
            r = abs(qd[tip[k]]) / limits[tip[k]]
            if ratio == ratio and (r > ratio or r != r):  # a NaN stays
                ratio = r
        ratio = 1.0 if 1.0 > ratio else ratio  # Python's max(ratio, 1.0)
        for k in range(tip.size):
            out[tip[k]] = qd[tip[k]] / ratio
    return out
