"""What every shared-control mode sees and returns, and the parameters they share.

A mode is one object with one method (DESIGN.md)::

    arbitrate(op: OperatorRef, obs: Observation, auto: Automation) -> Blend

``op`` is the operator's request through the stick layout (joint and tip space),
``auto`` the automation side (the running task's leg and its rotator/claw references),
and the `Blend` the joint-velocity references for the PID controllers with the
shared-control telemetry (both contributions, the operator's authority share 0..1,
the guidance force for the sticks, path points). `SharedControl` does everything around
it (buttons, task updates, events), so a new mode is one file plus a registry line.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Protocol

import numpy as np

from atvs_study.control.tip import TipKinematics
from atvs_study.control.trajectory import Carrot, SpeedProfile, follow_the_carrot, vnorm
from atvs_study.modes.params import ParamSpec, ParamValue
from atvs_study.modes.stick_layout import OperatorRef, scale_tip
from atvs_study.tasks.base import Leg, Task
from sims.base import JointRole, Observation, SystemSpec


@dataclass(frozen=True, kw_only=True)
class Automation:
    """The automation side for one control period."""

    task: Task
    running: bool  # a transport leg is active (not interrupted): the automation drives
    leg: Leg | None
    # (n,) references the task adds: the rotator's, the TIP joints' of the swing damping
    # while a log is lowered (`Task.tip_extra`), the claws' when it automates them
    extra: np.ndarray
    t: float
    dt: float


@dataclass(frozen=True, kw_only=True)
class Blend:
    """A mode's result: references for the PIDs plus telemetry."""

    qd_ref: np.ndarray
    operator_ref: np.ndarray
    automation_ref: np.ndarray
    authority: float
    guidance: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    closest: np.ndarray | None = None
    carrot: np.ndarray | None = None


class Mode(Protocol):
    def arbitrate(self, op: OperatorRef, obs: Observation, auto: Automation) -> Blend: ...


class CraneJoints:
    """The crane's joints as every mode sees them: groups, limits, tip kinematics."""

    def __init__(self, spec: SystemSpec, kin: TipKinematics) -> None:
        self.spec = spec
        self.kin = kin
        self.n = len(spec.joints)
        self.limits = np.array([j.speed_limit for j in spec.joints])
        self.tip = spec.indices(JointRole.TIP)
        self.rot = spec.indices(JointRole.ROTATOR)
        self.claw = spec.indices(JointRole.CLAW)

    def ik(self, obs: Observation, v_tip: np.ndarray) -> np.ndarray:
        """Joint references (spec order, zeros off the TIP joints) for a tip velocity."""
        qd = np.zeros(self.n)
        qd[self.tip] = self.kin.joint_velocities(obs.q[self.tip], np.asarray(v_tip, float))
        return qd

    def tip_velocity(self, obs: Observation, qd: np.ndarray) -> np.ndarray:
        return self.kin.tip_velocity(obs.q[self.tip], np.asarray(qd)[self.tip])

    def limit(self, qd: np.ndarray) -> np.ndarray:
        return scale_tip(qd, self.tip, self.limits)

    def normalised(self, qd: np.ndarray) -> float:
        """Size of a joint-velocity vector in units of full deflection (max over joints)."""
        return float(np.max(np.abs(qd) / self.limits, initial=0.0))


def authority_share(machine: CraneJoints, op: np.ndarray, auto: np.ndarray) -> float:
    """The operator's share of an additive blend: |op| / (|op| + |auto|), speeds normalised
    by the joints' limits; 1 when nobody asks for anything (the operator has the machine)."""
    a = vnorm(op / machine.limits)
    b = vnorm(auto / machine.limits)
    return 1.0 if a + b < 1e-9 else a / (a + b)


# -- parameters every mode shares ---------------------------------------------------------
COMMON: tuple[ParamSpec, ...] = (
    ParamSpec(
        name="control",
        default="joint",
        choices=("joint", "tip"),
        doc="stick layout: each axis one joint (the real machine), or boom-tip control by IK",
    ),
    ParamSpec(
        name="tip_speed",
        default=0.0,
        unit="m/s",
        minimum=0.0,
        maximum=3.0,
        doc="tip speed at full deflection in boom-tip control; 0: the machine's, the "
        "speed a straight tip move keeps with every joint within its speed limit at the "
        "middle of the joint ranges (as a coordinated joint move reaches)",
    ),
    ParamSpec(
        name="deadband", default=0.05, minimum=0.0, maximum=0.5, doc="stick dead-band (0..1)"
    ),
    ParamSpec(
        name="joint_axes",
        default="",
        doc='override the joint layout, e.g. "boom=-left_y,rotator=left_twist"',
    ),
)

AUTOMATION: tuple[ParamSpec, ...] = (
    ParamSpec(
        name="speed",
        default=1.5,
        unit="m/s",
        minimum=0.05,
        maximum=3.0,
        doc="cap on the automation's tip speed along a path; the joints' speed limits "
        "cap it further where they allow less (`atvs_study.control.timing`)",
    ),
    ParamSpec(
        name="accel",
        default=0.8,
        unit="m/s²",
        minimum=0.05,
        maximum=5.0,
        doc="cap on the tip's acceleration and braking along a path (the joints' "
        "actuators may allow less; the jerk ramps it over one swing period of the grapple)",
    ),
    ParamSpec(
        name="clearance",
        default=0.15,
        unit="m",
        minimum=0.0,
        maximum=1.0,
        doc="planner clearance between grapple/load and every obstacle",
    ),
    ParamSpec(
        name="planner",
        default="smooth",
        choices=("smooth", "lift", "shortest"),
        doc="one blended move over the obstacles (lift, slew, reach and lower together), "
        "up–across–down (thesis §7.1.1 states), or shortest around obstacles",
    ),
    ParamSpec(
        name="pick_offset",
        default=0.0,
        unit="m",
        minimum=-0.5,
        maximum=1.0,
        doc="grapple centre above the log's axis where the automation grabs (claw reach)",
    ),
    ParamSpec(
        name="arrive_tol",
        default=0.08,
        unit="m",
        minimum=0.01,
        maximum=1.0,
        doc="tip this close to a leg's end counts as arrived",
    ),
    ParamSpec(
        name="chain",
        default=True,
        doc="after a grab or release the next leg starts without pressing start",
    ),
    ParamSpec(
        name="cycle_version",
        default=11,
        minimum=1,
        maximum=11,
        recorded=1,
        doc="11 (the default): as 10, and where the grapple does not hang free (the "
        "loader's, which its rotator holds) a leg is timed with no swing period to shape "
        "for and a held log is planned pitched by the rotator's tolerance, not a free "
        "grip's (the loader's pilot cycle 18.6 s instead of 18.8; the forwarder as 10); "
        "10: on the direct motors more swing is left at the release, "
        "0.71 against 8's 0.26 deg, on the pilot's hydraulic drive less, 0.33 against "
        "1.81; as 9, and every leg changes speed over one swing period "
        "instead of ramping its acceleration over one, and a held log is counted inside "
        "the claws' reach instead of under it (the pilot's forwarder 23.4 s instead of "
        "26.6, 1.18x its bound; direct motors 24.3 s, 1.24x); "
        "9 (0.01-0.03 s slower): as 8, and the swing damping acts about the "
        "angle the load rests at (a log gripped off its middle hangs leaning) instead of "
        "plumb, so the tip stays on the path's end; "
        "8: as 7, and grabbing by itself the automation fetches a log with no other log "
        "within the open grapple's reach of its middle before one with; "
        "7: as 6, and while the held log is lowered into place the boom tip follows "
        "the grapple's swing, which damps it before the release; "
        "6: as 5, and a held log is planned as the log it is, its axis at the yaw the "
        "rotator turns it to along the path, instead of the disc of half its length, and "
        "set down with its ends a swinging log's clearance from the gate; "
        "5: as 4, and a smooth move's height profile bridges its valleys (it never "
        "descends only to climb again over what stands in the way); "
        "4: as 3, and the timing keeps to its speed caps where the path slows "
        "(the braking for a slower stretch counts the acceleration under way and the "
        "stop at the end); 3: as 2, and the timed speed is commanded the TIP joints' actuator lag "
        "ahead (a hydraulic drive's dead time + spool lag; none on the direct motors, "
        "where 3 runs as 2), so the tip moves on the timed profile instead of behind "
        "it; 2: a leg lifts off vertically only with a log held or the claws near what "
        "lies below them, an automated grab lifts once the claws have been shut 0.1 s, "
        "a timed leg has arrived once the tip has stopped at its end, and the tracker "
        "does not drive the tip into that end faster than its final approach; 1: as "
        "before issue 24 (trials recorded before the parameter existed)",
    ),
)

TRACKING: tuple[ParamSpec, ...] = (
    ParamSpec(
        name="lookahead",
        default=0.3,
        unit="m",
        minimum=0.01,
        maximum=5.0,
        doc="carrot look-ahead on the path (L0)",
    ),
    ParamSpec(
        name="lookahead_gain",
        default=1.5,
        minimum=0.0,
        maximum=20.0,
        doc="extra look-ahead per metre of deviation (L = L0 + gain·deviation)",
    ),
)


def tracker(
    machine: CraneJoints,
    leg: Leg,
    obs: Observation,
    params: Mapping[str, ParamValue],
    *,
    direction: float = 1.0,
) -> Carrot:
    """Algorithm 3 steps 1–5 on the leg's path, from the task's progress.

    A leg timed to the machine's limits (`Leg.timing`) sets the carrot's speed: the
    task's jerk-limited generator speed this period (`atvs_study.control.timing`),
    scaled by ``direction``; backing up (``direction < 0``) and an untimed leg use the
    mode's speed profile. From ``cycle_version`` 2 the timed speed is capped on the
    final approach (`follow_the_carrot` ``end_loop``). The timed speed is the one the
    task commands (`Leg.command`: from version 3 the generator's, the actuators' lag
    ahead)."""
    if leg.timing is not None and direction >= 0:
        return follow_the_carrot(
            leg.path,
            obs.tip,
            profile=_profile(float(params["speed"]), float(params["accel"])),
            lookahead_min=float(params["lookahead"]),
            lookahead_gain=float(params["lookahead_gain"]),
            s_hint=leg.s,
            direction=direction,
            cum=leg.cum,
            segs=leg.segments,
            speed=leg.command * direction,
            end_loop=int(params["cycle_version"]) >= 2,
        )
    return follow_the_carrot(
        leg.path,
        obs.tip,
        profile=_profile(float(params["speed"]), float(params["accel"])),
        lookahead_min=float(params["lookahead"]),
        lookahead_gain=float(params["lookahead_gain"]),
        s_hint=leg.s,
        direction=direction,
        travelled_before=leg.travelled,
        cum=leg.cum,
        segs=leg.segments,
    )


@lru_cache(maxsize=64)
def _profile(speed: float, accel: float) -> SpeedProfile:
    """The tracker's speed profile for the mode's ``speed``/``accel`` (made once, it is
    frozen, rather than every control period)."""
    return SpeedProfile(cruise=speed, accel=accel, decel=accel)
