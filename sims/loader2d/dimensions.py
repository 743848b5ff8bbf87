"""The loader's dimensions, masses, friction and damping, and its `SystemSpec`: one place
that the world's build (`sims.loader2d.build`), `Loader2D.scene` and the tests read."""

from __future__ import annotations

import math

from sims.base import (
    Gantry,
    GrappleAxes,
    JointKind,
    JointRole,
    JointSpec,
    JointSticks,
    PidGains,
    SystemSpec,
)
from sims.motors import HingeMotorParams, HydraulicParams, LinearMotorParams

NAME = "loader2d-v1"

# Geometry (metres, world frame). One place; scene(), reset() and the tests read it.
GRAVITY = 9.81
RAIL_Z = 6.5  # trolley rail height
TROLLEY_RANGE = (0.8, 9.2)  # hook x limits (rail stops)
HOIST_RANGE = (0.7, 5.5)  # hook z limits (mast stops)
ROTATOR_RANGE = (-math.pi / 2, math.pi / 2)
STORE_CENTER = {"store_a": 2.5, "store_b": 7.5}
STORE_HALF_WIDTH = 2.0  # poles at centre ± this (inner faces ± this − POLE_HALF_WIDTH)
POLE_HALF_WIDTH = 0.06
POLE_HEIGHT = 1.8
SKID_OFFSET = 1.3  # skids at centre ± this, clear of the open claw tips
SKID_HALF = (0.12, 0.125)  # half width, half height: skid top at 0.25 m
SKID_TOP = 2 * SKID_HALF[1]

# Grapple head frame: origin at the rotator hinge (the hook), y up along the head axis.
HEAD_PLATE = (0.25, -0.30, -0.15)  # half width, bottom, top of the pressure plate
HEAD_BAR = (0.75, -0.15, -0.05)  # crossbar carrying the claw hinges
CLAW_HINGE = (0.70, -0.15)  # right claw hinge; the left one is mirrored
CLAW_LENGTH = 0.60  # hinge to tip centre
CLAW_TIP_RADIUS = 0.05
CLAW_LEVER = 0.16  # hinge to link pin
CLAW_LEVER_MID = math.radians(15.0)  # claw angle at which the lever is horizontal
CLAW_OPEN_ANGLE = math.radians(-20.0)  # claw angle (tip inward positive) at the open stop
ROD_OPEN_Y = 0.0  # cylinder crosshead height in the head frame at the open stop
CLAW_STROKE = 0.18  # crosshead travel from open to closed stop (it moves up to close)
CROSSHEAD_PIN = CLAW_HINGE[0] - CLAW_LEVER  # link pins on the crosshead at ± this
GRIP_Y = -0.44  # the grapple centre (a gripped log's axis) in the head frame

MASS = {"trolley": 600.0, "mast": 250.0, "head": 120.0, "claw": 35.0, "rod": 15.0}
LOG_DENSITY = 900.0  # kg/m³, fresh softwood
FRICTION = {"log": 0.5, "tip": 0.8, "ground": 0.7, "pole": 0.4, "head": 0.6}

# Joint damping (N·s/m, N·m·s/rad): terminal speed at full force ≈ 1.5× the speed limit.
DAMPING = {"trolley": 2600.0, "hoist": 20000.0, "rotator": 1500.0, "claw": 14000.0}

# collision types (build sets them, the system's contact handlers read them)
GROUND, POLE, LOG, HEAD, FINGER, TIP = 1, 2, 3, 4, 5, 6
GRAPPLE_GROUP = 1  # grapple parts never collide with each other
CAT_LOG = 0b10
CAT_OTHER = 0b01

U_LIN = 0.3  # control-signal units of eqs. 5.5/5.6; u = 1 gives 96 % of full effort
# The hydraulic drive's transport delay, command to spool: assumption, no published
# value found (sims/README.md, "Hydraulic values"; `sims.motors.HydraulicParams`)
DEAD_TIME = 0.06  # s


def make_spec(*, hydraulic: bool = False) -> SystemSpec:
    """The loader's spec: what this machine is (joints, kinematic structure, sticks, grapple).

    ``hydraulic`` gives each joint its valve-drive parameters (`JointSpec.hydraulic`);
    the PID gains are the direct motors' either way."""
    return SystemSpec(
        name=NAME,
        structure=Gantry(),
        # the same hand positions as boom-tip control: a gantry's joints *are* the tip's x, z
        joint_sticks=JointSticks(tip=("right_x", "right_y"), rotator="left_x"),
        # the head turns in the x–z picture, about world −y; a gripped log lies along its x;
        # the rotator's hinge is the only one the head could swing about, and its motor
        # holds it (the bench: 0.15° of swing over the pilot's cycle)
        grapple=GrappleAxes(
            rotator_axis=(0.0, -1.0, 0.0), grip_axis=(1.0, 0.0, 0.0), hangs_free=False
        ),
        control_rate=100.0,
        physics_rate=1000.0,
        joints=_joints(hydraulic),
    )


def _joints(hydraulic: bool) -> tuple[JointSpec, ...]:
    prismatic, hinge = JointKind.PRISMATIC, JointKind.HINGE
    rotator_motor = HingeMotorParams(tau_max=2000.0, omega_opt=0.0, omega_width=2.0, u_lin=U_LIN)
    # name, kind, role, (lower, upper), speed limit, motor, (kp, ki),
    # and the hydraulic drive's (speed limit, effort, valve lag); the valve lags are an
    # assumption, no published value found (`sims.motors.HydraulicParams`)
    rows = [
        ("trolley", prismatic, JointRole.TIP, TROLLEY_RANGE, 1.0,
         LinearMotorParams(f_max=4000.0, u_lin=U_LIN), (2.5, 8.0), (1.2, 4000.0, 0.05)),
        ("hoist", prismatic, JointRole.TIP, HOIST_RANGE, 0.6,
         LinearMotorParams(f_max=18000.0, u_lin=U_LIN), (0.6, 12.0), (0.8, 18000.0, 0.05)),
        ("rotator", hinge, JointRole.ROTATOR, ROTATOR_RANGE, 0.8,
         rotator_motor, (0.5, 10.0), (1.0, 2000.0, 0.04)),
        ("claw", prismatic, JointRole.CLAW, (0.0, CLAW_STROKE), 0.15,
         LinearMotorParams(f_max=6000.0, u_lin=U_LIN), (1.0, 40.0), (0.2, 6000.0, 0.03)),
    ]  # fmt: skip
    return tuple(
        JointSpec(
            name=name,
            kind=kind,
            role=role,
            lower=lower,
            upper=upper,
            speed_limit=speed,
            u_limit=1.0,
            motor=motor,
            gains=PidGains(kp=kp, ki=ki),
            hydraulic=HydraulicParams(
                dead_time=DEAD_TIME, valve_lag=lag, speed_limit=v_max, effort_max=effort, u_max=1.0
            )
            if hydraulic
            else None,
        )
        for name, kind, role, (lower, upper), speed, motor, (kp, ki), (v_max, effort, lag) in rows
    )
