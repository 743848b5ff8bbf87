"""Forwarder crane kinematics (thesis §4.3) and boom-tip velocity control (§5.2.2).

Joint vector q = [θ1, θ2, θ3, d] (slew, boom, arm, telescope), in the ``crane_base``
frame of fig. 4.4: z up the slewing axis, x along the boom at θ1 = 0. With
c23 = cos(θ2+θ3), s23 = sin(θ2+θ3) and ℓ = L3 + d, the tip is p = [c1·r, s1·r, h] with

    r = L2·c2 − D1·s2 + ℓ·c23 − D2·s23
    h = L1 + L2·s2 + D1·c2 + ℓ·s23 + D2·c23        (eq. 4.24 with DESIGN.md's erratum)

Differentiating directly (rather than through eq. 4.30, which carries the thesis's sign
slips) gives the columns

    ∂p/∂θ1 = [−s1·r, c1·r, 0]
    ∂p/∂θ2 = [c1·∂r2, s1·∂r2, r]            ∂r2 = −(h − L1)
    ∂p/∂θ3 = [c1·∂r3, s1·∂r3, ∂h3]          ∂r3 = −ℓ·s23 − D2·c23,  ∂h3 = ℓ·c23 − D2·s23
    ∂p/∂d  = [c1·c23, s1·c23, s23]          (v4 of eq. 4.28, corrected)

Inverse velocity: the weighted pseudo-inverse of eq. 4.36, J⁺ = W·Jᵀ·(J·W·Jᵀ)⁻¹, with
the joint-limit protection of algorithms 1–2: a joint within δ = ε·(range) of a limit
whose unprotected velocity points into that limit gets weight 0 and the others take over.

The dimensions come from any object with ``L1 L2 L3 D1 D2`` attributes — in practice
the `sims.base.SlewingCrane` a system declares, copied from its one geometry source
(`sims.forwarder.ForwarderGeometry`, which the MuJoCo model is built from).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from sims.jit import jitable, kernel, objmode


class CraneDimensions(Protocol):
    L1: float
    L2: float
    L3: float
    D1: float
    D2: float


def _jac_rows(q: Sequence[float], g: CraneDimensions) -> tuple[tuple[float, ...], ...]:
    """Tip (3) and Jacobian rows (3 × 4) as plain floats: the IK runs every control
    period, and on 3×4 matrices Python arithmetic beats numpy's per-call overhead."""
    t1, t2, t3, d = (float(x) for x in q)
    return _tip_rows(t1, t2, t3, d, g.L1, g.L2, g.L3, g.D1, g.D2)


@jitable
def _tip_rows(t1, t2, t3, d, L1, L2, L3, D1, D2):
    """`_jac_rows` on scalars, shared with the kernels (`_walk`, `_joint_velocities`,
    `_jacobian`)."""
    s1, c1 = math.sin(t1), math.cos(t1)
    s2, c2 = math.sin(t2), math.cos(t2)
    s23, c23 = math.sin(t2 + t3), math.cos(t2 + t3)
    ell = L3 + d
    r = L2 * c2 - D1 * s2 + ell * c23 - D2 * s23
    h_rel = L2 * s2 + D1 * c2 + ell * s23 + D2 * c23  # h − L1
    dr3 = -ell * s23 - D2 * c23
    dh3 = ell * c23 - D2 * s23
    return (
        (c1 * r, s1 * r, L1 + h_rel),
        (-s1 * r, -c1 * h_rel, c1 * dr3, c1 * c23),
        (c1 * r, -s1 * h_rel, s1 * dr3, s1 * c23),
        (0.0, r, dh3, s23),
    )


def tip_position(q: np.ndarray, geometry: CraneDimensions) -> np.ndarray:
    """Boom tip in the ``crane_base`` frame for q = [θ1, θ2, θ3, d] (eq. 4.24, corrected)."""
    return np.array(_jac_rows(q, geometry)[0])


def jacobian(q: np.ndarray, geometry: CraneDimensions) -> np.ndarray:
    """3×4 d tip / d q in the ``crane_base`` frame (eq. 4.25; columns derived above)."""
    return np.array(_jac_rows(q, geometry)[1:])


def tip_positions(q: np.ndarray, geometry: CraneDimensions) -> np.ndarray:
    """(n, 3) `tip_position` of each row of ``q`` (n, 4), vectorised over the rows."""
    tip, _ = _batch(np.asarray(q, dtype=float), geometry)
    return tip


def jacobians(q: np.ndarray, geometry: CraneDimensions) -> np.ndarray:
    """(n, 3, 4) `jacobian` of each row of ``q`` (n, 4), vectorised over the rows."""
    _, jac = _batch(np.asarray(q, dtype=float), geometry)
    return jac


def _batch(q: np.ndarray, g: CraneDimensions) -> tuple[np.ndarray, np.ndarray]:
    """`_jac_rows` over the rows of ``q``: tips (n, 3) and Jacobians (n, 3, 4)."""
    t1, t2, t3, d = q.T
    s1, c1 = np.sin(t1), np.cos(t1)
    s2, c2 = np.sin(t2), np.cos(t2)
    s23, c23 = np.sin(t2 + t3), np.cos(t2 + t3)
    ell = g.L3 + d
    r = g.L2 * c2 - g.D1 * s2 + ell * c23 - g.D2 * s23
    h_rel = g.L2 * s2 + g.D1 * c2 + ell * s23 + g.D2 * c23
    dr3 = -ell * s23 - g.D2 * c23
    dh3 = ell * c23 - g.D2 * s23
    tip = np.column_stack([c1 * r, s1 * r, g.L1 + h_rel])
    zero = np.zeros_like(r)
    jac = np.stack(
        [
            np.column_stack([-s1 * r, -c1 * h_rel, c1 * dr3, c1 * c23]),
            np.column_stack([c1 * r, -s1 * h_rel, s1 * dr3, s1 * c23]),
            np.column_stack([zero, r, dh3, s23]),
        ],
        axis=1,
    )
    return tip, jac


def weighted_pinv(jac: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Eq. 4.36: W·Jᵀ·(J·W·Jᵀ)⁻¹, W = diag(weights).

    When the weighted rows lose rank (a singular pose, or too many joints protected),
    the Moore–Penrose inverse of J·W·Jᵀ gives the least-squares tip motion instead of
    blowing up.
    """
    wjt = np.asarray(weights, dtype=float)[:, None] * jac.T
    return wjt @ np.linalg.pinv(jac @ wjt, rcond=1e-10)


@jitable
def _weighted_solve(rows, w, v):
    """J⁺·v of eq. 4.36 with the 3×3 inverse written out (as the thesis suggests, §4.3.2).

    Returns ``(ok, qd)``: ok is False when J·W·Jᵀ is near singular; the caller then
    takes the pseudo-inverse.
    ``rows``: three 4-tuples; ``w``: four weights, ``v``: three components (any
    sequences in Python, a tuple and arrays in `_walk`).
    """
    (a0, a1, a2, a3), (b0, b1, b2, b3), (c0, c1, c2, c3) = rows
    w0, w1, w2, w3 = w
    # J·W·Jᵀ written out: `sum(w[i]·a[i]·b[i] for i in range(4))` term for term (the
    # leading 0.0 is sum's start), without a generator per entry, six times a solve.
    m00 = 0.0 + w0 * a0 * a0 + w1 * a1 * a1 + w2 * a2 * a2 + w3 * a3 * a3
    m01 = 0.0 + w0 * a0 * b0 + w1 * a1 * b1 + w2 * a2 * b2 + w3 * a3 * b3
    m02 = 0.0 + w0 * a0 * c0 + w1 * a1 * c1 + w2 * a2 * c2 + w3 * a3 * c3
    m11 = 0.0 + w0 * b0 * b0 + w1 * b1 * b1 + w2 * b2 * b2 + w3 * b3 * b3
    m12 = 0.0 + w0 * b0 * c0 + w1 * b1 * c1 + w2 * b2 * c2 + w3 * b3 * c3
    m22 = 0.0 + w0 * c0 * c0 + w1 * c1 * c1 + w2 * c2 * c2 + w3 * c3 * c3
    k00 = m11 * m22 - m12 * m12
    k01 = m02 * m12 - m01 * m22
    k02 = m01 * m12 - m02 * m11
    det = m00 * k00 + m01 * k01 + m02 * k02
    scale = (m00 + m11 + m22) ** 3.0  # C pow, as CPython computes ** 3 (numba would multiply)
    if not scale > 0 or abs(det) < 1e-12 * scale:
        return False, (0.0, 0.0, 0.0, 0.0)
    k11 = m00 * m22 - m02 * m02
    k12 = m01 * m02 - m00 * m12
    k22 = m00 * m11 - m01 * m01
    x0 = (k00 * v[0] + k01 * v[1] + k02 * v[2]) / det
    x1 = (k01 * v[0] + k11 * v[1] + k12 * v[2]) / det
    x2 = (k02 * v[0] + k12 * v[1] + k22 * v[2]) / det
    return True, (
        w0 * (a0 * x0 + b0 * x1 + c0 * x2),
        w1 * (a1 * x0 + b1 * x1 + c1 * x2),
        w2 * (a2 * x0 + b2 * x1 + c2 * x2),
        w3 * (a3 * x0 + b3 * x1 + c3 * x2),
    )


def protection(
    q: np.ndarray, qd: np.ndarray, lower: np.ndarray, upper: np.ndarray, eps: float
) -> np.ndarray:
    """Algorithm 1's ρ: 0 for a joint within ε·(range) of a limit and moving into it, else 1."""
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    span = np.where(np.isfinite(upper - lower), upper - lower, 0.0)
    delta = eps * span
    into = ((upper - q < delta) & (qd > 0)) | ((q - lower < delta) & (qd < 0))
    return np.where(into, 0.0, 1.0)


def ik_velocity(
    q: np.ndarray,
    tip_velocity: np.ndarray,
    geometry: CraneDimensions,
    weights: Sequence[float] | np.ndarray = (1.0, 1.0, 1.0, 1.0),
    limits: tuple[np.ndarray, np.ndarray] | None = None,
    *,
    eps: float = 0.02,
) -> np.ndarray:
    """Joint velocities [θ̇1, θ̇2, θ̇3, ḋ] moving the tip at ``tip_velocity`` (crane_base frame).

    Six parameters on purpose: the inputs of the thesis's algorithms (pose, tip
    velocity, dimensions, weights, limits, ε) as plain values, so the tests can check
    the solver against references without building a crane.

    Algorithms 1–2 of §5.2.2 with ``limits = (lower, upper)``: δᵢ = ε·(θᵢmax − θᵢmin).
    The thesis re-solves once; here the re-solve repeats while it drives a further
    joint into its limit (at most four passes, each only adds protected joints), so no
    returned velocity points into a limit the joint is within δ of. Without ``limits``
    this is eq. 4.37.
    """
    rows = _jac_rows(q, geometry)[1:]
    v = [float(x) for x in tip_velocity]
    w = [float(x) for x in weights]
    if limits is None:
        return np.array(_solve(rows, w, v))
    qs = [float(x) for x in q]
    lower = [float(x) for x in limits[0]]
    upper = [float(x) for x in limits[1]]
    return np.array(_protected_solve(rows, w, v, qs, lower, upper, eps))


@jitable
def _protected_solve(rows, w, v, q, lower, upper, eps):
    """Algorithms 1–2 (see `ik_velocity`): J⁺·v with the joints moving into a limit they
    are within δ of protected (their weight in ``w``, which it changes, set to 0)."""
    qd = _solve(rows, w, v)
    for _ in range(4):
        grew = False
        for i in range(4):
            if w[i] == 0.0:
                continue
            delta = eps * (upper[i] - lower[i])
            if not math.isfinite(delta):
                continue  # an unlimited joint is never protected
            if (upper[i] - q[i] < delta and qd[i] > 0) or (q[i] - lower[i] < delta and qd[i] < 0):
                w[i] = 0.0  # ρᵢ = 0 (algorithm 1)
                grew = True
        if not grew:
            break
        qd = _solve(rows, w, v)  # algorithm 2 with W·ρ
        qd = (  # a protected joint exactly zero
            0.0 if w[0] == 0.0 else qd[0],
            0.0 if w[1] == 0.0 else qd[1],
            0.0 if w[2] == 0.0 else qd[2],
            0.0 if w[3] == 0.0 else qd[3],
        )
    return qd


@jitable
def _solve(rows, w, v):
    ok, qd = _weighted_solve(rows, w, v)
    if ok:
        return qd
    with objmode(out="UniTuple(float64, 4)"):  # numpy's pinv, also inside `_walk`
        out = _pinv_solve(rows, w, v)
    return out


def _pinv_solve(rows, w, v) -> tuple[float, ...]:
    """`weighted_pinv`·v for a near-singular J·W·Jᵀ."""
    return tuple(weighted_pinv(np.array(rows), np.array(w)) @ np.array(v))


@jitable
def _ik_step(rows, local, q, w, lower, upper, speed, eps):
    """One `CraneKinematics.joint_velocities` at Jacobian ``rows`` for the crane-frame tip
    velocity ``local``: `_protected_solve` with the weights ``w`` (which it changes), and
    all four joints scaled down together past a speed limit, as Python's ``max`` and
    numpy's division would."""
    qd = _protected_solve(rows, w, local, q, lower, upper, eps)
    over = abs(qd[0]) / speed[0]  # Python's max(): the first of equal maxima
    for i in range(1, 4):
        x = abs(qd[i]) / speed[i]
        if x > over:
            over = x
    if over > 1.0:
        qd = (qd[0] / over, qd[1] / over, qd[2] / over, qd[3] / over)
    return qd


# (q, v, rot, dims, weights, lower, upper, speed, eps) -> (4,)
@kernel("f8[::1](f8[:], f8[:], f8[:, :], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8)")
def _joint_velocities(q, v, rot, dims, weights, lower, upper, speed, eps):
    """`CraneKinematics.joint_velocities` compiled (issue 21: the modes solve it up to
    three times a control period): the Jacobian rows at ``q`` (`_tip_rows`), the world
    tip velocity ``v`` rotated into the crane frame, `_ik_step` with a copy of
    ``weights``; ``dims`` = (L1, L2, L3, D1, D2). ``rot``ᵀ·v is summed as numpy sums a
    transposed 3×3 times a vector here: from zero, row by row (so −0 products give +0)."""
    L1, L2, L3, D1, D2 = dims[0], dims[1], dims[2], dims[3], dims[4]
    _, r0, r1, r2 = _tip_rows(q[0], q[1], q[2], q[3], L1, L2, L3, D1, D2)
    local = (
        0.0 + rot[0, 0] * v[0] + rot[1, 0] * v[1] + rot[2, 0] * v[2],
        0.0 + rot[0, 1] * v[0] + rot[1, 1] * v[1] + rot[2, 1] * v[2],
        0.0 + rot[0, 2] * v[0] + rot[1, 2] * v[1] + rot[2, 2] * v[2],
    )
    qs = (q[0], q[1], q[2], q[3])
    qd = _ik_step((r0, r1, r2), local, qs, weights.copy(), lower, upper, speed, eps)
    out = np.empty(4)
    out[0], out[1], out[2], out[3] = qd[0], qd[1], qd[2], qd[3]
    return out


@kernel("f8[:, ::1](f8[:], f8[::1])")
def _jacobian(q, dims):
    """`jacobian` (crane frame, 3×4) at ``q`` from the compiled `_tip_rows`: the same
    floats as `_jac_rows`; ``dims`` = (L1, L2, L3, D1, D2)."""
    L1, L2, L3, D1, D2 = dims[0], dims[1], dims[2], dims[3], dims[4]
    _, r0, r1, r2 = _tip_rows(q[0], q[1], q[2], q[3], L1, L2, L3, D1, D2)
    out = np.empty((3, 4))
    for j in range(4):
        out[0, j], out[1, j], out[2, j] = r0[j], r1[j], r2[j]
    return out


# (pos, rot, q0, targets, dims, weights, lower, upper, speed, eps) -> (n, 4)
@kernel("f8[:, ::1](f8[::1], f8[:, ::1], f8[::1], f8[:, ::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8)")  # fmt: skip # noqa: E501
def _walk(pos, rot, q0, targets, dims, weights, lower, upper, speed, eps):
    """`CraneKinematics.walk` compiled: from ``q0``, one corrective `_ik_step` (limits
    protected, all joints scaled down together past a speed limit) on the world-frame
    error rotated into the crane frame, toward each row of ``targets`` after the first;
    ``dims`` = (L1, L2, L3, D1, D2). The arithmetic, term for term, of the Python loop it
    replaced (`tests/atvs_study/control/test_kinematics.py` holds it to that)."""
    L1, L2, L3, D1, D2 = dims[0], dims[1], dims[2], dims[3], dims[4]
    n = targets.shape[0]
    out = np.empty((n, 4))
    c0, c1, c2, c3 = q0[0], q0[1], q0[2], q0[3]
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = c0, c1, c2, c3
    w = np.empty(4)
    for k in range(1, n):
        tip, r0, r1, r2 = _tip_rows(c0, c1, c2, c3, L1, L2, L3, D1, D2)
        t0, t1, t2 = tip
        ex = targets[k, 0] - (pos[0] + (rot[0, 0] * t0 + rot[0, 1] * t1 + rot[0, 2] * t2))
        ey = targets[k, 1] - (pos[1] + (rot[1, 0] * t0 + rot[1, 1] * t1 + rot[1, 2] * t2))
        ez = targets[k, 2] - (pos[2] + (rot[2, 0] * t0 + rot[2, 1] * t1 + rot[2, 2] * t2))
        if not (ex == 0.0 and ey == 0.0 and ez == 0.0):
            local = (
                rot[0, 0] * ex + rot[1, 0] * ey + rot[2, 0] * ez,
                rot[0, 1] * ex + rot[1, 1] * ey + rot[2, 1] * ez,
                rot[0, 2] * ex + rot[1, 2] * ey + rot[2, 2] * ez,
            )
            w[:] = weights
            qd = _ik_step((r0, r1, r2), local, (c0, c1, c2, c3), w, lower, upper, speed, eps)
            c0, c1, c2, c3 = c0 + qd[0], c1 + qd[1], c2 + qd[2], c3 + qd[3]
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = c0, c1, c2, c3
    return out


Pose = Callable[[], tuple[np.ndarray, np.ndarray]]


class CraneKinematics:
    """`TipKinematics` for the forwarder crane, in world coordinates.

    ``pose()`` returns the current world position and rotation of ``crane_base`` (the
    machine may drive and pitch); tip velocities are rotated into that frame before the
    IK. Default weights are the squared nominal joint speeds, so the pseudo-inverse
    minimises Σ(θ̇ᵢ/θ̇ᵢ_max)² — the unit mismatch eq. 4.35 is there to fix. If the IK asks
    for more than a joint's nominal speed, all four are scaled down together so the
    tip keeps its direction.

    The constructor's eight parameters are plain arrays on purpose: the system's
    description is turned into them in one place (`atvs_study.control.tip`), and a test
    can build the kinematics without a system.
    """

    # Eight parameters: the thesis's model is the geometry, the joint vector and its limits
    # (eq. 4.30, §5.2.2); the base pose, the IK weights and ε are keyword options.
    def __init__(
        self,
        geometry: CraneDimensions,
        joints: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        speed_limit: np.ndarray,
        *,
        pose: Pose | None = None,
        weights: np.ndarray | None = None,
        eps: float = 0.02,
    ) -> None:
        self.geometry = geometry
        self.joints = np.asarray(joints, dtype=int)
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.speed_limit = np.asarray(speed_limit, dtype=float)
        self.weights = self.speed_limit**2 if weights is None else np.asarray(weights, float)
        self.eps = eps
        self._limits = (self.lower.tolist(), self.upper.tolist())
        self._weights = self.weights.tolist()
        self._speed = self.speed_limit.tolist()
        self._pose = pose or (lambda: (np.zeros(3), np.eye(3)))
        g = geometry
        self._dims = np.array([g.L1, g.L2, g.L3, g.D1, g.D2], dtype=float)
        self._w, self._v = np.array(self._weights), np.array(self._speed)
        self._lo, self._hi = np.array(self._limits[0]), np.array(self._limits[1])

    def tip(self, q_tip: np.ndarray) -> np.ndarray:
        pos, rot = self._pose()
        return pos + rot @ np.array(_jac_rows(q_tip, self.geometry)[0])

    def jacobian(self, q_tip: np.ndarray) -> np.ndarray:
        # the crane-frame rows compiled (`_jacobian`, once a control period in the joint
        # layout); the rotation stays numpy's product, which sums with fused multiply-adds
        _, rot = self._pose()
        return rot @ _jacobian(np.asarray(q_tip, dtype=float), self._dims)

    def tip_velocity(self, q_tip: np.ndarray, qd_tip: np.ndarray) -> np.ndarray:
        return self.jacobian(q_tip) @ qd_tip

    def tips(self, q_tips: np.ndarray) -> np.ndarray:
        pos, rot = self._pose()
        return pos + tip_positions(q_tips, self.geometry) @ rot.T

    def walk(self, q0: np.ndarray, targets: np.ndarray) -> np.ndarray:
        # `joint_velocities` step by step, compiled (`_walk`): a re-plan walks its whole
        # path within a control period, every period while an operator co-drives
        pos, rot = self._pose()
        f = lambda x: np.ascontiguousarray(x, dtype=float)  # noqa: E731
        return _walk(f(pos), f(rot), f(q0), f(targets), self._dims, self._w, self._lo,
                     self._hi, self._v, float(self.eps))  # fmt: skip

    def joint_velocities(self, q_tip: np.ndarray, v_tip: np.ndarray) -> np.ndarray:
        v_tip = np.asarray(v_tip, dtype=float)
        if not v_tip.any():
            # J⁺·0 = 0 whatever the pose and protections: hands-off operators and idle
            # automation ask for this several times a period
            return np.zeros(len(self._speed))
        _, rot = self._pose()
        q_tip = np.asarray(q_tip, dtype=float)
        return _joint_velocities(q_tip, v_tip, rot, self._dims, self._w, self._lo, self._hi,
                                 self._v, float(self.eps))  # fmt: skip
