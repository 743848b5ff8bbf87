"""`make_spec`: the forwarder's `SystemSpec`, from `ForwarderGeometry` (the one source of
its dimensions, limits, speeds and efforts)."""

from __future__ import annotations

import math

from sims.base import (
    GrappleAxes,
    JointKind,
    JointRole,
    JointSpec,
    JointSticks,
    PidGains,
    SlewingCrane,
    SystemSpec,
)
from sims.forwarder.geometry import ForwarderGeometry
from sims.forwarder.machine_mjcf import WHEELS, claw_sweep
from sims.motors import HingeMotorParams, HydraulicParams, LinearMotorParams, simc_pi

NAME = "forwarder830-v1"
# The lean contact model (`sims.forwarder.model`: sphere treads, sleeping logs, rolling
# stakes) changes the machine's dynamics, so it is a system of its own: data recorded on
# v1 re-simulate on v1.
LEAN_NAME = "forwarder830-v2"

PHYSICS_RATE = 500.0  # Hz; implicitfast is stable here with the damped, armatured joints
CONTROL_RATE = 100.0
U_LIMIT = 1.0  # control signals are normalised: ±1 is a full valve / full motor
U_LIN = 0.25  # eqs. 5.5/5.6 slope: 98 % of peak effort at |u| = 1
# The hydraulic drive's velocity-loop gains (`make_spec`'s ``tuning``): "crossover", one
# PI for every joint, what every trial before "simc" recorded (and re-simulates on);
# "simc", per joint from its spool lag and dead time (`sims.motors.simc_pi`).
TUNINGS = ("crossover", "simc")
RECORDED_TUNING = "crossover"


def system_name(*, lean: bool) -> str:
    """The registered name of the forwarder on this contact model (`sims._REGISTRY`)."""
    return LEAN_NAME if lean else NAME


def make_spec(
    g: ForwarderGeometry,
    *,
    hydraulic: bool = False,
    tuning: str = RECORDED_TUNING,
    name: str = NAME,
) -> SystemSpec:
    """Joints in the data contract's order: slew boom arm telescope rotator claw steer wheels.

    Hinge motors use ω_opt = 0 and ω_width = 2·(nominal speed), so the effort is nearly
    flat over the working speeds and vanishes well beyond them. Gains were tuned on the
    model with step responses (see the README); the hydraulic variant gets its own,
    lower-bandwidth gains because of the 60 ms dead time and the valve lag, by ``tuning``
    (`TUNINGS`; the gains follow the class values, not a protocol's per-joint overrides).
    """
    if tuning not in TUNINGS:
        raise ValueError(f"tuning must be one of {TUNINGS}, got {tuning!r}")
    inf = math.inf
    # name, kind, role, range, speed, effort, (kp, ki) of the direct motor, valve lag.
    # Speeds and valve lags are class estimates — assumption, no published value found
    # (the search and what it did find: `sims.motors.HydraulicParams`, sims/README.md)
    rows = [
        ("slew", "h", JointRole.TIP, g.slew_range, g.slew_speed, g.slew_torque,
         (2.0, 4.0), 0.08),
        ("boom", "h", JointRole.TIP, g.boom_range, g.boom_speed, g.boom_torque,
         (0.6, 8.0), 0.1),
        ("arm", "h", JointRole.TIP, g.arm_range, g.arm_speed, g.arm_torque,
         (0.6, 8.0), 0.1),
        ("telescope", "p", JointRole.TIP, g.telescope_range, g.telescope_speed,
         g.telescope_force, (0.08, 6.0), 0.06),
        ("rotator", "h", JointRole.ROTATOR, (-inf, inf), g.rotator_speed, g.rotator_torque,
         (0.05, 4.0), 0.03),
        ("claw", "h", JointRole.CLAW, g.claw_range, g.claw_speed, g.claw_torque,
         (0.05, 5.0), 0.03),
        ("steer", "h", JointRole.STEER, g.steer_range, g.steer_speed, g.steer_torque,
         (2.0, 8.0), 0.08),
    ]  # fmt: skip
    rows += [
        (w, "h", JointRole.WHEEL, (-inf, inf), g.wheel_speed, g.wheel_torque,
         (0.1, 1.5), 0.05)
        for w in WHEELS
    ]  # fmt: skip
    joints = [_joint(row, hydraulic, tuning) for row in rows]
    return SystemSpec(
        name=name,
        joints=tuple(joints),
        structure=SlewingCrane(L1=g.L1, L2=g.L2, L3=g.L3, D1=g.D1, D2=g.D2),
        # the usual Scandinavian two-lever pattern: left x slew, left y main boom, right y
        # outer boom (arm), right x telescope, right twist rotator
        joint_sticks=JointSticks(
            tip=("left_x", "left_y", "right_y", "right_x"), rotator="right_twist"
        ),
        # the rotator turns the hanging grapple about its own z; the claws (hinged about
        # the grapple's x) hold a log along the grapple's x
        grapple=GrappleAxes(
            rotator_axis=(0.0, 0.0, 1.0), grip_axis=(1.0, 0.0, 0.0), claw_sweep=claw_sweep(g)
        ),
        control_rate=CONTROL_RATE,
        physics_rate=PHYSICS_RATE,
    )


def _joint(row: tuple, hydraulic: bool, tuning: str) -> JointSpec:
    """One joint of `make_spec`'s table, with the direct or the hydraulic drive's gains."""
    name, kind, role, (lo, hi), speed, effort, direct, lag = row
    valve = HydraulicParams(
        dead_time=0.06,  # assumption, no published value found
        valve_lag=lag,
        # The flow limit sits 20 % above the nominal speed so the PID has headroom.
        speed_limit=1.2 * speed,
        effort_max=effort,
        u_max=U_LIMIT,
    )
    if kind == "h":
        motor = HingeMotorParams(
            tau_max=effort, omega_opt=0.0, omega_width=2.0 * speed, u_lin=U_LIN
        )
    else:
        motor = LinearMotorParams(f_max=effort, u_lin=U_LIN)
    if hydraulic:
        # The valve drive is a lagged, delayed velocity source of gain G = speed/u. PI
        # with the zero at ki/kp = 7.5 rad/s and the crossover near 6.5 rad/s: against
        # the 60 ms dead time and a 0.1 s spool lag that leaves about 70° of phase
        # margin. (The first tuning, a 3 rad/s crossover, let the tip drift 5–6 cm off
        # a 2 m straight line under resolved-rate control: the joints lagged their
        # changing references.)
        # It overshoots and rings on the joints with a fast spool (telescope 60 ms,
        # rotator 30 ms: kp·k = 0.8 leaves the loop's gain near 0.6 where the delay's
        # phase passes −180°), which "simc" does not (docs/figures, the step tests).
        plant_gain = 1.2 * speed / U_LIMIT
        kp, ki = 0.8 / plant_gain, 6.0 / plant_gain
        if tuning == "simc":
            kp, ki = simc_pi(valve, CONTROL_RATE)
    else:
        kp, ki = direct
    return JointSpec(
        name=name,
        kind=JointKind.HINGE if kind == "h" else JointKind.PRISMATIC,
        role=role,
        lower=lo,
        upper=hi,
        speed_limit=speed,
        u_limit=U_LIMIT,
        motor=motor,
        gains=PidGains(kp=kp, ki=ki),
        hydraulic=valve if hydraulic else None,
    )


def default_spec(*, hydraulic: bool = False, lean: bool = False) -> SystemSpec:
    """The spec of the default geometry (what `Forwarder830()` is built with), without
    building the MuJoCo model: for checking options before a machine is made."""
    return make_spec(ForwarderGeometry(), hydraulic=hydraulic, name=system_name(lean=lean))
