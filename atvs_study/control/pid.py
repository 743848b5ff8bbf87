"""The thesis's differential (velocity-form) PID controller, vectorised over joints.

Thesis §5.2.1, eqs. 5.1–5.3, with two deliberate choices:

* the integral increment uses the current error, ``k_i·h·e(t)`` (the backward-difference
  integral; §5.2.1 writes ``e(t−1)``, which adds a sample of delay for no gain);
* the derivative acts on the measurement through the first-order filter
  ``T_f = (k_d/k_p)/N``. Eq. 4.21 in §4.2.5 has a typo (``e(t)+e(t−2)``); the correct
  second difference is ``e(t) − 2e(t−1) + e(t−2)``, used here on ``y``.

In the differential form the state is the previous output ``u(t−1)``. That gives, for
free, the two properties the thesis chose it for: clamping ``u`` to the actuator range
is the anti-windup (§4.2.2, eq. 5.3), and changing gains online changes only the next
increment, so ``u`` stays continuous (bumpless).

Initial state: the plant was at rest with zero error, i.e. ``e(−1) = 0`` and
``y(−1) = y(−2) = y(0)``. So a P controller gives exactly ``u = k_p·e`` and a set-point
step at ``t = 0`` gives no derivative kick.
"""

from __future__ import annotations

import math

import numpy as np

from sims import jit

ArrayLike = float | np.ndarray

# Rows of a bank's constants (`PID._consts`) and state (`PID._state`), see `_bank_update`
_KP, _KI_DT, _D_DECAY, _D_GAIN, _U_MIN, _U_MAX = range(6)
_U, _E1, _Y1, _Y2, _DU_D = range(5)


class PID:
    """Differential PID for a vector of joints: ``update(reference, measurement) -> u``."""

    # Seven parameters: the three gains, the period, the output clamp (the anti-windup of
    # §4.2.5) and the derivative filter's N — the controller's own constants, no more.
    def __init__(
        self,
        kp: ArrayLike,
        ki: ArrayLike,
        kd: ArrayLike,
        *,
        dt: float,
        u_min: ArrayLike,
        u_max: ArrayLike,
        n_filter: ArrayLike = 10.0,
    ) -> None:
        if not dt > 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        self.dt = float(dt)
        self.u_min = np.asarray(u_min, dtype=float)
        self.u_max = np.asarray(u_max, dtype=float)
        if np.any(self.u_min > self.u_max):
            raise ValueError("u_min must not exceed u_max")
        self.set_gains(kp, ki, kd, n_filter=n_filter)
        self.reset()

    def set_gains(
        self, kp: ArrayLike, ki: ArrayLike, kd: ArrayLike, *, n_filter: ArrayLike = 10.0
    ) -> None:
        """Change gains online; the output continues from its current value (no bump)."""
        kp, ki, kd = (np.asarray(g, dtype=float) for g in (kp, ki, kd))
        n = np.asarray(n_filter, dtype=float)
        if np.any(n < 2) or np.any(n > 20):
            raise ValueError(f"n_filter must be in 2..20 (thesis §5.2.1), got {n_filter}")
        if np.any((kd > 0) & (kp <= 0)):
            raise ValueError("a derivative gain needs kp > 0 (the filter is T_f = (kd/kp)/N)")
        self.kp, self.ki, self.kd, self.n_filter = kp, ki, kd, n
        with np.errstate(divide="ignore", invalid="ignore"):
            t_f = np.where(kd > 0, (kd / np.where(kp > 0, kp, 1.0)) / n, 0.0)
        self._d_decay = t_f / (t_f + self.dt)
        self._d_gain = kd / (t_f + self.dt)
        self._consts = self._bank_consts()

    def _bank_consts(self) -> np.ndarray | None:
        """The constants `_bank_update` reads, one row each (``_KP`` …), or None unless
        every gain and limit is one vector of one length (the loop's bank of joints)."""
        parts = (self.kp, self.ki, self._d_decay, self._d_gain, self.u_min, self.u_max)
        shape = self.kp.shape
        if len(shape) != 1 or any(x.shape != shape for x in parts):
            return None
        # ki·dt is what `update` multiplies the error by: numpy forms it first too
        return np.ascontiguousarray(
            [self.kp, self.ki * self.dt, self._d_decay, self._d_gain, self.u_min, self.u_max]
        )

    def reset(self) -> None:
        """Forget history: the next update starts from rest with ``u = 0``."""
        self.u: np.ndarray | None = None
        self._e1: np.ndarray | None = None
        self._y1: np.ndarray | None = None
        self._y2: np.ndarray | None = None
        self._du_d: np.ndarray | float = 0.0
        self._state: np.ndarray | None = None  # `_bank_update`'s rows (``_U`` …) once started

    def update(self, reference: ArrayLike, measurement: ArrayLike) -> np.ndarray:
        """One control period: returns the clamped control signal ``u(t)``."""
        state, consts = self._state, self._consts
        if state is not None:
            r = np.asarray(reference, dtype=float)
            y = np.asarray(measurement, dtype=float)
            if consts is not None and r.shape == y.shape == consts.shape[1:]:
                u = np.empty(consts.shape[1])
                _bank_update(r, y, consts, state, u)
                self.u = u
                return u
            self._unpack_state()  # other shapes (or gains): numpy's broadcasting takes over
        r = np.asarray(reference, dtype=float)
        y = np.array(measurement, dtype=float)
        e = r - y
        if self.u is None:
            self.u = np.zeros(np.broadcast_shapes(e.shape, self.u_min.shape, self.kp.shape))
            self._e1 = np.zeros_like(e)
            self._y1 = y.copy()
            self._y2 = y.copy()
        du_p = self.kp * (e - self._e1)
        du_i = self.ki * self.dt * e
        self._du_d = self._d_decay * self._du_d - self._d_gain * (y - 2.0 * self._y1 + self._y2)
        self.u = np.clip(self.u + du_p + du_i + self._du_d, self.u_min, self.u_max)
        self._e1 = e
        self._y2 = self._y1
        self._y1 = y
        if consts is not None and self.u.shape == consts.shape[1:]:
            # from the second period on the bank's kernel carries the state
            self._state = np.ascontiguousarray(
                np.broadcast_arrays(self.u, self._e1, self._y1, self._y2, self._du_d)
            )
        return self.u

    def _unpack_state(self) -> None:
        """The kernel's state back into the attributes numpy's path reads."""
        st = self._state
        assert st is not None
        self.u, self._e1, self._y1, self._y2, self._du_d = (row.copy() for row in st)
        self._state = None


# The bank's update as one kernel (`sims.jit`): on four or seven joints numpy's per-call
# cost was the whole cost (≈ 7 µs a period, 15 array operations and np.clip's Python).
# Element by element it does numpy's operations in numpy's order, and clamps as np.clip
# does (the lower bound first; a NaN stays NaN), so the floats are the same.


@jit.kernel(f"void({jit.IN_1D}, {jit.IN_1D}, f8[:, ::1], f8[:, ::1], f8[::1])")
def _bank_update(r, y, consts, state, u):
    """One period of `PID.update` on a bank of joints: ``state`` (rows ``_U`` …, the
    previous output, error, two measurements and derivative increment) is advanced in
    place and the clamped output written to ``u``."""
    for j in range(u.shape[0]):
        e = r[j] - y[j]
        du_p = consts[_KP, j] * (e - state[_E1, j])
        du_i = consts[_KI_DT, j] * e
        du_d = consts[_D_DECAY, j] * state[_DU_D, j] - consts[_D_GAIN, j] * (
            y[j] - 2.0 * state[_Y1, j] + state[_Y2, j]
        )
        v = state[_U, j] + du_p + du_i + du_d
        lo, hi = consts[_U_MIN, j], consts[_U_MAX, j]
        if not (math.isnan(v) or v > lo):
            v = lo
        if not (math.isnan(v) or v < hi):
            v = hi
        u[j] = v
        state[_U, j] = v
        state[_E1, j] = e
        state[_Y2, j] = state[_Y1, j]
        state[_Y1, j] = y[j]
        state[_DU_D, j] = du_d
