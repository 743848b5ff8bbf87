"""Motor models that turn a control signal into a joint torque or force.

The thesis's virtual-environment actuators (§5.2.5):

* hinge motor, eq. 5.5: ``sign(u)·τ_max·exp(−(|ω|−ω_opt)²/ω_width²)·(1−exp(−|u|/u_lin))``
* linear motor, eq. 5.6: ``sign(u)·f_max·(1−exp(−|u|/u_lin))``

The thesis notes that β(u) and δ(ω) may be replaced by functions identified on a
real machine. :class:`HydraulicDrive` is such a replacement for a timber crane's
valve-controlled cylinders: a transport dead time, a first-order valve (spool) lag and
a flow limit on joint speed.

Everything is vectorised over joints so that one call per physics substep serves a
whole machine; the hydraulic drive's per-substep laws are compiled kernels (`sims.jit`),
since on a few joints numpy's cost per call was the whole cost. A drive is evaluated on
every substep from the current joint speed while the control signal is held for the
control period (DESIGN.md, one step).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sims import jit


@dataclass(frozen=True, kw_only=True)
class HingeMotorParams:
    """Eq. 5.5. ``tau_max`` in N·m, speeds in rad/s, ``u_lin`` in control-signal units."""

    tau_max: float
    omega_opt: float
    omega_width: float
    u_lin: float

    def __post_init__(self) -> None:
        _require_positive(self, "tau_max", "omega_width", "u_lin")
        if self.omega_opt < 0:
            raise ValueError(f"omega_opt must be >= 0, got {self.omega_opt}")


@dataclass(frozen=True, kw_only=True)
class LinearMotorParams:
    """Eq. 5.6. ``f_max`` in N, ``u_lin`` in control-signal units."""

    f_max: float
    u_lin: float

    def __post_init__(self) -> None:
        _require_positive(self, "f_max", "u_lin")


MotorParams = HingeMotorParams | LinearMotorParams


@dataclass(frozen=True, kw_only=True)
class HydraulicParams:
    """A valve-controlled hydraulic actuator, per joint.

    ``dead_time`` (s) is the transport delay from command to spool; ``valve_lag`` (s) the
    spool's first-order time constant; ``speed_limit`` (rad/s or m/s) the speed the pump
    flow allows at full spool opening; ``effort_max`` the relief-limited torque/force;
    ``u_max`` the control signal that opens the spool fully. Within the speed band
    ``stiffness_band`` (a fraction of ``speed_limit``) the actuator behaves like a stiff
    velocity source, outside it the effort saturates — so speed never exceeds the flow
    limit while the load is within the relief pressure. The effort is applied
    explicitly each substep, so the band sets a damping ``c = effort_max/(band·speed_limit)``
    that must satisfy ``c·dt/inertia < 2`` for the joint's effective inertia; a machine
    raises the default 0.25 where its joints need it (`stable_band`).

    The values each machine gives (sims/README.md, "Hydraulic values") and where they
    come from — a search of documentation, manuals, papers and code (issue 18) found:

    * ``dead_time`` (60 ms on every joint): assumption, no published value found for a
      forestry crane's valve and its driver.
    * ``valve_lag`` (forwarder 30–100 ms, loader 30–50 ms): assumption, no published
      value found for a forestry crane. Found: the valve class — a Kesla 2008 timber
      crane is plumbed with a Danfoss PVG 32 group (Kesla, *2008/2008T operation,
      service, spare parts*, contents: "Hydraulic schemes (F130, PVG 32)"); Danfoss's
      PVE actuator technical information lists reaction times per variant (*PVE Series 7
      Technical Information*, BC00000378, contents "PVEO Reaction Times" …) but the
      figures were not in the stored text. The first-order form itself is the one the
      simulation tools use (MathWorks Simscape *Proportional Valve Actuator*: a first-
      order lag of time constant τ; Wolfram SystemModeler ``Hydraulic.Utilities.SpoolH``:
      first order, default ``t1`` = 0.1 s; Project Chrono
      ``ChHydraulicDirectionalValve4x3``: −45° at 35 Hz by default, τ ≈ 4.5 ms) — tool
      defaults, not measurements of a crane valve.
    * ``speed_limit`` (1.2 × the nominal joint speeds): the nominal speeds are class
      estimates (assumption, no data sheet of a named crane with joint speeds found);
      the 20 % is headroom for the PID. The pump flow is not modelled apart from this
      per-joint limit (assumption: no flow sharing between joints).
    * ``effort_max`` (the motor's peak): consistent with the published lifting moments
      of forwarder cranes (below about 60 kN·m gross, Cranes Today, "Fruits of the
      forest"; 68 kN·m for a Tajfun DOT 50 ZK, forstpraxis.de, Interforst 2018).
    """

    dead_time: float
    valve_lag: float
    speed_limit: float
    effort_max: float
    u_max: float
    stiffness_band: float = 0.25

    def __post_init__(self) -> None:
        _require_positive(self, "valve_lag", "speed_limit", "effort_max", "u_max")
        _require_positive(self, "stiffness_band")
        if self.dead_time < 0:
            raise ValueError(f"dead_time must be >= 0, got {self.dead_time}")


def simc_pi(p: HydraulicParams, control_rate: float) -> tuple[float, float]:
    """PI gains ``(kp, ki)`` of a velocity loop around the valve drive ``p`` by the SIMC
    rule (Skogestad, 2003, Journal of Process Control; summarised in his note
    folk.ntnu.no/skoge/publications/2003/tuningPID/smooth_tunings/README.txt): for a
    first-order plant with delay — gain ``k``, delay ``θ``, time constant ``τ`` —
    ``Kc = τ/(k·(τc + θ))`` and ``τI = min(τ, 4·(τc + θ))``, with ``τc = θ`` the "tight"
    choice (gain margin about 3).

    Here ``k = speed_limit/u_max`` (speed per unit of control signal), ``τ`` the spool
    lag, ``θ`` the dead time plus half a control period (the hold of the signal). The
    velocity source's own mechanical lag (a few ms, `stable_band`) is left out. Unlike a
    crossover fixed in rad/s for every joint, the proportional gain falls with the
    joint's spool lag: with kp·k = 0.8 on a 30 ms spool the loop's gain stayed near 0.6
    up to where the delay turns its phase past −180°, and the rotator rang at 5 Hz."""
    k = p.speed_limit / p.u_max
    theta = p.dead_time + 0.5 / control_rate
    tau_c = theta
    kc = p.valve_lag / (k * (tau_c + theta))
    return kc, kc / min(p.valve_lag, 4.0 * (tau_c + theta))


def stable_band(p: HydraulicParams, inertia: float, dt: float) -> float:
    """The smallest ``stiffness_band`` at which the explicit velocity-source law is well
    damped on a joint of effective inertia ``inertia`` (kg·m² or kg, the inverse of the
    joint's diagonal entry of M⁻¹, so the bodies it carries and its coupling count) at
    substep ``dt``: the law's damping c = effort_max/(band·speed_limit) must keep
    c·dt/inertia ≤ 1, half the bound 2 where the discrete loop turns unstable. Below it a
    light joint at rest chatters at half the physics rate (the forwarder's claw and
    telescope did, by 1.3 rad/s and 0.47 m/s, with the old 0.25 everywhere)."""
    return p.effort_max * dt / (inertia * p.speed_limit)


def _require_positive(obj: object, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not value > 0:
            raise ValueError(f"{type(obj).__name__}.{name} must be > 0, got {value}")


def hinge_torque(u: np.ndarray | float, omega: np.ndarray | float, p: HingeMotorParams):
    """Eq. 5.5: torque of the hinge motor for control signal ``u`` at joint speed ``omega``."""
    u = np.asarray(u, dtype=float)
    delta = (np.abs(omega) - p.omega_opt) ** 2 / p.omega_width**2
    return np.sign(u) * p.tau_max * np.exp(-delta) * (1.0 - np.exp(-np.abs(u) / p.u_lin))


def linear_force(u: np.ndarray | float, p: LinearMotorParams):
    """Eq. 5.6: force of the linear motor for control signal ``u``."""
    u = np.asarray(u, dtype=float)
    return np.sign(u) * p.f_max * (1.0 - np.exp(-np.abs(u) / p.u_lin))


class Drive(Protocol):
    """A bank of actuators, one per actuated joint, evaluated once per physics substep."""

    def effort(self, u: np.ndarray, speed: np.ndarray) -> np.ndarray:
        """Torques/forces for the held control signals ``u`` at joint speeds ``speed``."""
        ...

    def reset(self) -> None: ...


class MotorDrive:
    """Eqs. 5.5/5.6 for a mixed set of hinge and linear motors, in one vector expression.

    A linear motor is a hinge motor whose speed term is 1 (ω_width → ∞), so the bank
    stores per-joint arrays and evaluates both kinds together.
    """

    def __init__(self, params: Sequence[MotorParams], dt: float) -> None:
        del dt  # the direct motor models have no internal state
        n = len(params)
        self.effort_max = np.empty(n)
        self.u_lin = np.empty(n)
        self.omega_opt = np.zeros(n)
        self.inv_width_sq = np.zeros(n)
        for i, p in enumerate(params):
            self.u_lin[i] = p.u_lin
            if isinstance(p, HingeMotorParams):
                self.effort_max[i] = p.tau_max
                self.omega_opt[i] = p.omega_opt
                self.inv_width_sq[i] = 1.0 / p.omega_width**2
            else:
                self.effort_max[i] = p.f_max
        self._speed_term = self.inv_width_sq > 0

    def effort(self, u: np.ndarray, speed: np.ndarray) -> np.ndarray:
        gain = self.effort_max * (1.0 - np.exp(-np.abs(u) / self.u_lin))
        if self._speed_term.any():
            gain = gain * np.exp(-((np.abs(speed) - self.omega_opt) ** 2) * self.inv_width_sq)
        return np.sign(u) * gain

    def reset(self) -> None:
        pass


class HydraulicDrive:
    """Dead time → first-order spool lag → flow-limited, relief-limited effort.

    The dead time is a ring buffer of whole substeps (``round(dead_time/dt)``), so a step
    in ``u`` reaches the spool exactly that many substeps later. The spool follows with
    the exact discretisation of a first-order lag. The effort is that of a stiff
    velocity source: it pushes the joint toward ``spool·speed_limit`` and saturates at
    ``effort_max``.
    """

    def __init__(self, params: Sequence[HydraulicParams], dt: float) -> None:
        n = len(params)
        self.dt = dt
        self.delay_steps = np.array([round(p.dead_time / dt) for p in params], dtype=np.int64)
        self._buffer = np.zeros((int(self.delay_steps.max(initial=0)) + 1, n))
        self._head = 0
        self._alpha = np.array([1.0 - np.exp(-dt / p.valve_lag) for p in params])
        self.speed_limit = np.array([p.speed_limit for p in params])
        self.effort_max = np.array([p.effort_max for p in params])
        self.u_max = np.array([p.u_max for p in params])
        self._band = np.array([p.stiffness_band * p.speed_limit for p in params])
        # joint j's speed is speed[j] in `effort_toward` (a machine's own index elsewhere)
        self._columns = np.arange(n, dtype=np.int64)
        self.spool = np.zeros(n)

    def advance(self, u: np.ndarray, substeps: int) -> np.ndarray:
        """Hold ``u`` for ``substeps`` substeps; return each substep's speed target.

        The dead-time line and the spool do not depend on the joint speed, so a whole
        control period is run ahead in one call (`_valve_line`). Row ``k`` of the result
        (shape ``(substeps, n)``) is ``spool·speed_limit`` after substep ``k``;
        `effort_toward` (or `velocity_source` in place) turns it and the then-current
        speed into the effort. The state afterwards, and every effort, equal
        ``substeps`` calls of `effort` bit for bit.
        """
        u = np.ascontiguousarray(u, dtype=float)
        if u.shape != self.spool.shape:  # the kernel does no bounds checks
            raise ValueError(f"u has shape {u.shape}, the drive {self.spool.shape}")
        out = np.empty((substeps, len(u)))
        self._head = _valve_line(
            u,
            self._buffer,
            self._head,
            self.delay_steps,
            self.u_max,
            self._alpha,
            self.speed_limit,
            self.spool,
            out,
        )
        return out

    def effort_toward(self, target: np.ndarray, speed: np.ndarray) -> np.ndarray:
        """The stiff velocity source: push ``speed`` toward ``target``, saturate at the relief."""
        speed = np.ascontiguousarray(speed, dtype=float)
        target = np.ascontiguousarray(target, dtype=float)
        if speed.shape != self.spool.shape or target.shape != speed.shape:
            raise ValueError(  # the kernel does no bounds checks
                f"target has shape {target.shape}, speed {speed.shape}, drive {self.spool.shape}"
            )
        e = np.empty(len(speed))
        velocity_source(
            target,
            speed,
            self._columns,
            self._band,
            self.effort_max,
            e,
        )
        return e

    def effort(self, u: np.ndarray, speed: np.ndarray) -> np.ndarray:
        return self.effort_toward(self.advance(u, 1)[0], speed)

    def reset(self) -> None:
        self._buffer[:] = 0.0
        self._head = 0
        self.spool[:] = 0.0


# The drive's two per-substep laws as kernels (`sims.jit`): on a machine's handful of
# joints numpy's per-call cost was the whole cost, ≈ 30 µs a control period on the
# forwarder. Both are written element by element in numpy's order of operations, and
# clip as np.minimum/np.maximum do (a NaN stays NaN), so they give the same floats.


@jit.kernel(
    "int64(float64[::1], float64[:, ::1], int64, int64[::1], float64[::1], float64[::1],"
    " float64[::1], float64[::1], float64[:, ::1])"
)
def _valve_line(u, buffer, head, delay_steps, u_max, alpha, speed_limit, spool, out):
    """Run the dead-time line and the spool lag ``len(out)`` substeps with ``u`` held:
    row ``k`` of ``out`` is the speed target ``spool·speed_limit`` after substep ``k``;
    ``buffer`` (the line, one row a substep) and ``spool`` are updated in place, and
    the line's next head is returned.

    Per substep ``u`` enters the line at ``head`` and the spool is commanded with what
    entered ``delay_steps`` substeps before (this substep's ``u`` when the delay is 0),
    as a fraction of the full opening ``u_max``, clipped to ±1; the spool follows by the
    exact discretisation of its first-order lag, ``s ← s + α·(c − s)``."""
    size = buffer.shape[0]
    n = u.shape[0]
    for k in range(out.shape[0]):
        for j in range(n):
            buffer[head, j] = u[j]
        for j in range(n):
            c = buffer[(head - delay_steps[j]) % size, j] / u_max[j]
            if c < -1.0:
                c = -1.0
            if c > 1.0:
                c = 1.0
            s = spool[j]
            s = (c - s) * alpha[j] + s
            spool[j] = s
            out[k, j] = s * speed_limit[j]
        head = (head + 1) % size
    return head


@jit.kernel(
    "void(float64[::1], float64[::1], int64[::1], float64[::1], float64[::1], float64[::1])"
)
def velocity_source(target, qvel, dof, band, effort_max, effort):
    """The stiff velocity source into ``effort``: joint ``j`` (speed ``qvel[dof[j]]``) is
    pushed toward ``target[j]`` with ``(target − speed)/band``, saturated at ±1 of its
    relief-limited ``effort_max``."""
    for j in range(target.shape[0]):
        e = (target[j] - qvel[dof[j]]) / band[j]
        if e > 1.0:
            e = 1.0
        if e < -1.0:
            e = -1.0
        effort[j] = e * effort_max[j]
