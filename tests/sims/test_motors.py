"""Motor models: thesis fig. 5.7 values, symmetry, saturation, and the hydraulic variant."""

import math

import numpy as np
import pytest

from sims import motors
from sims.motors import (
    HingeMotorParams,
    HydraulicDrive,
    HydraulicParams,
    LinearMotorParams,
    MotorDrive,
    hinge_torque,
    linear_force,
)

LIN = LinearMotorParams(f_max=1000.0, u_lin=5.0)
HINGE = HingeMotorParams(tau_max=500.0, omega_opt=0.5, omega_width=1.0, u_lin=2.0)


def test_linear_motor_fig_5_7b_value():
    # Fig. 5.7b: u_lin = 5, f_max = 1000 → f(5) = 1000·(1 − e⁻¹) = 632.12 N
    assert float(linear_force(5.0, LIN)) == pytest.approx(632.1205588, abs=1e-6)


def test_linear_motor_odd_and_saturating():
    u = np.linspace(-40, 40, 81)
    f = linear_force(u, LIN)
    np.testing.assert_allclose(f, -linear_force(-u, LIN), atol=1e-12)
    assert float(linear_force(0.0, LIN)) == 0.0
    assert np.all(np.diff(f) >= 0)
    assert float(linear_force(200.0, LIN)) == pytest.approx(1000.0, rel=1e-12)


def test_hinge_motor_peaks_at_optimal_speed():
    omega = np.linspace(-3, 3, 6001)
    tau = hinge_torque(1.0, omega, HINGE)
    peaks = omega[np.isclose(tau, tau.max(), rtol=0, atol=1e-12)]
    np.testing.assert_allclose(np.abs(peaks), 0.5, atol=1e-3)
    expected = 500.0 * (1 - math.exp(-0.5))  # δ = 0 at ω_opt
    assert float(hinge_torque(1.0, 0.5, HINGE)) == pytest.approx(expected, rel=1e-12)
    # One width away the torque falls by e⁻¹.
    assert float(hinge_torque(1.0, 1.5, HINGE)) == pytest.approx(expected / math.e, rel=1e-12)


def test_hinge_motor_odd_in_u_and_even_in_speed():
    u = np.linspace(-10, 10, 41)
    np.testing.assert_allclose(hinge_torque(u, 0.3, HINGE), -hinge_torque(-u, 0.3, HINGE))
    np.testing.assert_allclose(hinge_torque(u, 0.3, HINGE), hinge_torque(u, -0.3, HINGE))
    assert float(hinge_torque(1e3, 0.5, HINGE)) == pytest.approx(500.0, rel=1e-12)


def test_motor_drive_bank_equals_scalar_models():
    drive = MotorDrive([HINGE, LIN, HINGE], dt=1e-3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        u = rng.uniform(-20, 20, 3)
        w = rng.uniform(-2, 2, 3)
        expected = [hinge_torque(u[0], w[0], HINGE), linear_force(u[1], LIN)]
        expected.append(hinge_torque(u[2], w[2], HINGE))
        np.testing.assert_allclose(drive.effort(u, w), expected, rtol=1e-14)


HYD = HydraulicParams(dead_time=0.06, valve_lag=0.05, speed_limit=0.3, effort_max=8e4, u_max=1.0)


def test_dead_time_delays_a_step_by_exactly_its_length():
    dt = 1e-3
    drive = HydraulicDrive([HYD], dt=dt)
    spools = []
    for k in range(200):
        drive.effort(np.array([1.0 if k >= 10 else 0.0]), np.zeros(1))
        spools.append(drive.spool[0])
    spools = np.array(spools)
    first = int(np.argmax(spools > 0))
    assert first == 10 + round(0.06 / dt)  # 60 substeps after the step
    # After the dead time the spool follows the exact first-order lag.
    k = np.arange(1, 100)
    np.testing.assert_allclose(spools[first - 1 + k], 1 - np.exp(-k * dt / 0.05), rtol=1e-12)


def test_hydraulic_speed_is_flow_limited():
    # A free boom-like inertia (kg·m²) driven at full spool settles at the speed limit,
    # never above it.
    dt, inertia = 1e-3, 3000.0
    drive = HydraulicDrive([HYD], dt=dt)
    w, peak = 0.0, 0.0
    for _ in range(3000):
        w += float(drive.effort(np.array([5.0]), np.array([w]))[0]) / inertia * dt
        peak = max(peak, w)
    assert w == pytest.approx(0.3, rel=1e-3)
    assert peak <= 0.3 * 1.001


def test_hydraulic_reset_clears_the_line():
    drive = HydraulicDrive([HYD], dt=1e-3)
    for _ in range(100):
        drive.effort(np.array([1.0]), np.zeros(1))
    drive.reset()
    assert drive.spool[0] == 0.0
    assert float(drive.effort(np.array([0.0]), np.zeros(1))[0]) == 0.0


class _NumpyDrive:
    """The drive's valve line, spool and velocity source as numpy ran them before the
    kernels (`sims.motors._valve_line`, `velocity_source`): the reference they must
    equal bit for bit, so recorded trials re-simulate exactly."""

    def __init__(self, params, dt):
        n = len(params)
        self.delay_steps = np.array([round(p.dead_time / dt) for p in params], dtype=int)
        self.buffer = np.zeros((int(self.delay_steps.max(initial=0)) + 1, n))
        self.head = 0
        self.alpha = np.array([1.0 - np.exp(-dt / p.valve_lag) for p in params])
        self.speed_limit = np.array([p.speed_limit for p in params])
        self.effort_max = np.array([p.effort_max for p in params])
        self.u_max = np.array([p.u_max for p in params])
        self.band = np.array([p.stiffness_band * p.speed_limit for p in params])
        self.columns = np.arange(n)
        self.spool = np.zeros(n)

    def advance(self, u, substeps):
        k = np.arange(substeps)[:, None]
        size = len(self.buffer)
        rows = (self.head + k - self.delay_steps) % size
        delayed = np.where(k >= self.delay_steps, u, self.buffer[rows, self.columns])
        self.buffer[(self.head + k[:, 0]) % size] = u
        self.head = (self.head + substeps) % size
        command = np.minimum(np.maximum(delayed / self.u_max, -1.0), 1.0)
        out = np.empty_like(command)
        prev = self.spool
        for row, c in zip(out, command, strict=True):
            np.subtract(c, prev, out=row)
            row *= self.alpha
            row += prev
            prev = row
        self.spool[:] = prev
        return out * self.speed_limit

    def effort_toward(self, target, speed):
        e = (target - speed) / self.band
        np.minimum(e, 1.0, out=e)
        np.maximum(e, -1.0, out=e)
        return e * self.effort_max


def _awkward(rng, n, scale):
    # values around the clip bounds and beyond, exact ±0 and ±1 after scaling, a NaN
    x = rng.normal(0.0, scale, n)
    pick = rng.random(n)
    x[pick < 0.1] = 0.0
    x[(pick >= 0.1) & (pick < 0.15)] = -0.0
    x[(pick >= 0.15) & (pick < 0.2)] = scale * rng.choice([-1.0, 1.0])
    x[(pick >= 0.2) & (pick < 0.21)] = np.nan
    return x


def test_hydraulic_kernels_equal_the_numpy_drive_bit_for_bit():
    rng = np.random.default_rng(21)
    for case in range(120):
        n = int(rng.integers(1, 8))
        dt = float(rng.choice([1e-3, 2e-3, 4e-3, 0.01]))
        params = [
            HydraulicParams(
                dead_time=float(rng.choice([0.0, dt, rng.uniform(0.0, 0.12)])),
                valve_lag=float(rng.uniform(0.005, 0.2)),
                speed_limit=float(rng.uniform(0.1, 2.0)),
                effort_max=float(rng.uniform(1e2, 1e5)),
                u_max=float(rng.uniform(0.2, 3.0)),
                stiffness_band=float(rng.uniform(0.05, 1.0)),
            )
            for _ in range(n)
        ]
        drive, ref = HydraulicDrive(params, dt), _NumpyDrive(params, dt)
        poisoned = case % 10 == 0  # a NaN in the line stays there: only some cases
        for _ in range(40):
            u = _awkward(rng, n, 2.0) if poisoned else rng.normal(0.0, 2.0, n)
            substeps = int(rng.choice([1, 2, 5, 8, int(rng.integers(1, 60))]))
            got, want = drive.advance(u, substeps), ref.advance(u, substeps)
            assert got.tobytes() == want.tobytes(), case
            assert drive.spool.tobytes() == ref.spool.tobytes(), case
            speed = _awkward(rng, n, 1.5)
            for target in got:
                e = drive.effort_toward(target, speed)
                assert e.tobytes() == ref.effort_toward(target, speed).tobytes(), case
        assert drive._buffer.tobytes() == ref.buffer.tobytes() and drive._head == ref.head


def test_the_in_place_law_over_sparse_dofs_equals_the_numpy_drive():
    """The forwarder's own call: `velocity_source` reads the drive's joints out of a longer
    ``qvel`` at scattered dof indices and writes the efforts into ``ctrl`` in place."""
    rng = np.random.default_rng(7)
    n, dt = 5, 2e-3
    params = [HYD] * n
    drive, ref = HydraulicDrive(params, dt), _NumpyDrive(params, dt)
    dof = np.array([9, 2, 14, 3, 7], dtype=np.int64)
    for _ in range(30):
        qvel = _awkward(rng, 16, 0.1)  # near the targets: the law unsaturated too
        ctrl = np.full(n, 123.0)
        u = rng.normal(0.0, 2.0, n)
        for target, want_t in zip(drive.advance(u, 4), ref.advance(u, 4), strict=True):
            motors.velocity_source(target, qvel, dof, drive._band, drive.effort_max, ctrl)
            want = ref.effort_toward(want_t, qvel[dof])
            assert ctrl.tobytes() == want.tobytes()


def test_the_drive_refuses_arrays_of_another_size():
    """The kernels do no bounds checks: a wrong-sized input is refused before them."""
    params = [HYD] * 3
    drive = HydraulicDrive(params, 1e-3)
    with pytest.raises(ValueError, match="shape"):
        drive.advance(np.zeros(4), 2)
    with pytest.raises(ValueError, match="shape"):
        drive.effort_toward(np.zeros(3), np.zeros(2))
