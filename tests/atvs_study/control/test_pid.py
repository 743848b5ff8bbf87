"""The differential PID against closed-form discrete responses and naive references."""

import numpy as np
import pytest

from atvs_study.control.pid import PID

H = 0.01  # control period
TAU, K = 0.3, 2.0  # first-order plant y' = (K·u − y)/τ
A = np.exp(-H / TAU)  # exact zero-order-hold discretisation
B = K * (1.0 - A)


def simulate(pid: PID, r: float, steps: int, y0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    y, ys, us = y0, [], []
    for _ in range(steps):
        u = float(pid.update(r, y))
        ys.append(y)
        us.append(u)
        y = A * y + B * u
    return np.array(ys), np.array(us)


def test_p_loop_matches_closed_form_step_response():
    kp, r, n = 1.5, 1.0, 200
    ys, _ = simulate(PID(kp, 0.0, 0.0, dt=H, u_min=-1e9, u_max=1e9), r, n)
    pole = A - B * kp
    y_ss = B * kp * r / (1.0 - pole)
    k = np.arange(n)
    np.testing.assert_allclose(ys, y_ss * (1.0 - pole**k), rtol=0, atol=1e-12)


def test_pi_loop_matches_closed_form_step_response():
    kp, ki, r, n = 0.8, 3.0, 1.0, 300
    ys, _ = simulate(PID(kp, ki, 0.0, dt=H, u_min=-1e9, u_max=1e9), r, n)
    # u(k) = kp·e(k) + ki·h·S(k), S(k) = S(k−1) + e(k). State x = [y, S(k−1)]:
    #   e = r − y;  y⁺ = a·y + b·(kp·e + ki·h·(S + e));  S⁺ = S + e
    g = kp + ki * H
    m = np.array([[A - B * g, B * ki * H], [-1.0, 1.0]])
    c = np.array([B * g * r, r])
    x_ss = np.linalg.solve(np.eye(2) - m, c)
    lam, v = np.linalg.eig(m)
    coef = np.linalg.solve(v, np.array([0.0, 0.0]) - x_ss)
    k = np.arange(n)
    closed = x_ss[0] + np.real((v[0] * coef) @ (lam[:, None] ** k))
    np.testing.assert_allclose(ys, closed, rtol=0, atol=1e-12)
    assert x_ss[0] == pytest.approx(r, abs=1e-12)  # integral action removes the offset
    assert ys[-1] == pytest.approx(r, abs=1e-4)


def test_setpoint_step_gives_no_derivative_kick():
    pid = PID(1.0, 0.5, 0.2, dt=H, u_min=-100, u_max=100, n_filter=10)
    u0 = pid.update(0.0, 0.0)
    u1 = pid.update(5.0, 0.0)  # the reference jumps, the measurement does not move
    # Only P and I react: Δu = kp·Δe + ki·h·e; the derivative acts on y only.
    assert float(u1 - u0) == pytest.approx(1.0 * 5.0 + 0.5 * H * 5.0, abs=1e-12)


def test_derivative_on_measurement_matches_filtered_difference():
    kp, kd, n = 2.0, 0.3, 8.0
    pid = PID(kp, 1e-9, kd, dt=H, u_min=-1e9, u_max=1e9, n_filter=n)
    t_f = (kd / kp) / n
    ys = np.sin(np.arange(50) * 0.2)
    ud, ud_prev = [], 0.0
    for i, y in enumerate(ys):
        pid.update(0.0, y)
        y1 = ys[i - 1] if i >= 1 else ys[0]
        # Filtered derivative of eq. 5.1: u_d = T_f/(T_f+h)·u_d⁻ − k_d/(T_f+h)·(y − y⁻)
        ud_prev = t_f / (t_f + H) * ud_prev - kd / (t_f + H) * (y - y1)
        ud.append(ud_prev)
    # u = kp·e + u_i + u_d with e = −y and u_i ≈ 0, so u + kp·y recovers u_d.
    pid2 = PID(kp, 1e-9, kd, dt=H, u_min=-1e9, u_max=1e9, n_filter=n)
    got = [float(pid2.update(0.0, y)) + kp * y for y in ys]
    np.testing.assert_allclose(got, ud, atol=1e-6)


class NaivePositionalPID:
    """u = kp·e + ki·∫e, output clipped but the integral keeps accumulating (windup)."""

    def __init__(self, kp, ki, dt, lo, hi):
        self.kp, self.ki, self.dt, self.lo, self.hi, self.i = kp, ki, dt, lo, hi, 0.0

    def update(self, r, y):
        e = r - y
        self.i += self.ki * self.dt * e
        return float(np.clip(self.kp * e + self.i, self.lo, self.hi))


def test_anti_windup_leaves_limit_when_error_changes_sign():
    pid = PID(1.0, 5.0, 0.0, dt=H, u_min=-1.0, u_max=1.0)
    naive = NaivePositionalPID(1.0, 5.0, H, -1.0, 1.0)
    for _ in range(1000):  # 10 s of positive error the actuator cannot remove
        assert float(pid.update(10.0, 0.0)) == 1.0
        assert naive.update(10.0, 0.0) == 1.0
    # The error changes sign: reference now below the measurement.
    u_diff = float(pid.update(-1.0, 0.0))
    assert u_diff < 1.0  # leaves the limit at once
    steps_naive = 0
    while naive.update(-1.0, 0.0) >= 1.0:
        steps_naive += 1
    assert steps_naive > 500  # the wound-up integral holds the naive output saturated


def test_gain_change_mid_run_keeps_output_continuous():
    pid = PID(1.0, 2.0, 0.1, dt=H, u_min=-10, u_max=10)
    y, us = 0.0, []
    for k in range(400):
        if k == 200:
            pid.set_gains(4.0, 0.5, 0.0)
        u = float(pid.update(1.0, y))
        us.append(u)
        y = A * y + B * u
    jumps = np.abs(np.diff(us))
    # At the change the increment is an ordinary one, no larger than early transients.
    assert jumps[199] <= jumps[:50].max()
    assert jumps[199] < 0.05


def test_vector_gains_and_limits_per_joint():
    pid = PID(np.array([1.0, 2.0]), np.array([0.0, 0.0]), 0.0, dt=H, u_min=[-1, -5], u_max=[1, 5])
    u = pid.update(np.array([3.0, 2.0]), np.zeros(2))
    np.testing.assert_array_equal(u, [1.0, 4.0])
    pid.reset()
    np.testing.assert_array_equal(pid.update(np.array([0.5, 0.5]), np.zeros(2)), [0.5, 1.0])


def test_rejects_bad_filter_constant():
    with pytest.raises(ValueError, match=r"2\.\.20"):
        PID(1.0, 1.0, 0.1, dt=H, u_min=-1, u_max=1, n_filter=50)


class NumpyPID:
    """`PID.update` as it was before the bank's kernel (stop 34), the reference for it."""

    def __init__(self, pid: PID) -> None:
        self.p = pid
        self.u = None
        self.du_d = 0.0

    def update(self, reference, measurement):
        p = self.p
        r = np.asarray(reference, dtype=float)
        y = np.array(measurement, dtype=float)
        e = r - y
        if self.u is None:
            self.u = np.zeros(np.broadcast_shapes(e.shape, p.u_min.shape, p.kp.shape))
            self.e1 = np.zeros_like(e)
            self.y1 = y.copy()
            self.y2 = y.copy()
        du_p = p.kp * (e - self.e1)
        du_i = p.ki * p.dt * e
        self.du_d = p._d_decay * self.du_d - p._d_gain * (y - 2.0 * self.y1 + self.y2)
        self.u = np.clip(self.u + du_p + du_i + self.du_d, p.u_min, p.u_max)
        self.e1 = e
        self.y2 = self.y1
        self.y1 = y
        return self.u


def _bank(rng: np.random.Generator, n: int) -> PID:
    kp = rng.uniform(0.0, 50.0, n)
    kd = np.where(rng.random(n) < 0.5, rng.uniform(0.0, 2.0, n), 0.0)
    limit = rng.uniform(0.5, 500.0, n)
    return PID(
        kp,
        rng.uniform(0.0, 200.0, n),
        np.where(kp > 0, kd, 0.0),
        dt=float(rng.choice([0.01, 0.005, 1 / 30])),
        u_min=-limit,
        u_max=limit,
        n_filter=rng.uniform(2.0, 20.0, n),
    )


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Bit for bit, signed zeros included; a NaN equals any NaN (which operand's payload
    an addition of two NaNs keeps is the compiler's choice, in numpy's loops as well)."""
    nan = np.isnan(a)
    return (
        a.shape == b.shape
        and np.array_equal(nan, np.isnan(b))
        and a[~nan].tobytes() == b[~nan].tobytes()
    )


@pytest.mark.parametrize("seed", range(40))
def test_bank_kernel_equals_numpy_bit_for_bit(seed):
    # the loop's bank (every gain and limit a vector) runs `_bank_update` from its
    # second period on; it must give numpy's floats on random banks and inputs, with
    # edge values mixed in (±0, ±inf, NaN, exact limits, huge errors that saturate),
    # through a gain change and a reset
    rng = np.random.default_rng(seed)
    n = int(rng.choice([1, 4, 7]))
    pid = _bank(rng, n)
    ref = NumpyPID(pid)
    edges = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 1e300, -1e300, 5e-324])
    for k in range(300):
        r, y = rng.normal(0.0, 2.0, n), rng.normal(0.0, 2.0, n)
        if rng.random() < 0.1:
            r[rng.integers(n)] = rng.choice(edges)
        if rng.random() < 0.05:
            y[rng.integers(n)] = rng.choice(np.r_[edges, pid.u_max[0]])
        if k == 150:
            pid.set_gains(pid.kp * 2.0, pid.ki * 0.5, pid.kd, n_filter=pid.n_filter)
        if k == 220:
            pid.reset()
            ref = NumpyPID(pid)
        with np.errstate(all="ignore"):  # inf − inf: numpy warns, the kernel does not
            got = pid.update(list(r) if k % 7 == 0 else r, y)
            want = ref.update(r, y)
        assert _same(got, want), (k, got, want)
    assert pid._state is not None  # the kernel ran


def test_bank_falls_back_to_numpy_on_other_shapes():
    # a scalar reference broadcasts over the bank in numpy; the kernel's state is handed
    # back first, so the switch is seamless (and the kernel resumes after it)
    rng = np.random.default_rng(5)
    pid = _bank(rng, 4)
    ref = NumpyPID(pid)
    for k in range(60):
        r = 0.3 if k in (20, 21) else rng.normal(0.0, 1.0, 4)
        y = rng.normal(0.0, 1.0, 4)
        assert _same(pid.update(r, y), ref.update(r, y)), k
    assert pid._state is not None


def test_bank_outputs_are_fresh_arrays():
    # the loop records each period's u: a later update must not change it
    pid = _bank(np.random.default_rng(1), 4)
    outs = [pid.update(np.full(4, 0.1 * k), np.zeros(4)) for k in range(5)]
    assert len({id(u) for u in outs}) == 5
    assert not np.array_equal(outs[2], outs[4])
