"""The work cycle of both cranes as one automated task (thesis §7.1.1, §7.2.1).

One state machine serves the loader and the forwarder; the scene's regions and the
trial's `TaskGoal` say where logs come from and go to::

    idle ──start──► to_pick ──arrived──► grab ──held──► to_place ──arrived──► release
                      ▲                                                       │
                      └──────────────── more logs to deliver ◄── released ────┘
                                                              └─► done
    any active state ──interrupt──► interrupted ──start──► (same state, re-planned)

* ``to_pick`` / ``to_place`` are the transport legs the automation drives (forwarder:
  bunk → chosen log and log → bunk, §7.2.1; loader: the store-to-store move of §7.1.1).
  Each leg is a planned, time-independent path whose phases are the thesis's three
  loader states, ``up`` (from the current store/bunk), ``move`` (to the target),
  ``down`` (into it). While a leg runs the rotator turns the grapple to fit: over a log,
  the jaws across the log; over the target, the held log along the region's long axis
  (the loader's logs must lie flat to pass between the poles, the forwarder's along the
  bunk).
* ``grab`` / ``release`` are the operator's job (§7.2.1: grabbing is the hard part and
  stays manual) unless the task is built with ``automate_grip=True`` (the `autonomous`
  mode), in which case the automation closes and opens the claws.

The chosen log is the one nearest the tip among the logs in the source region that the
cycle has not placed yet; a log counts as placed when it lies in the target region and is
not held (`atvs_study.delivery.placed`, the trial's rule before it waits for the log to
settle) and was not there when the trial began. ``done`` when ``goal.logs`` are placed.
Whether the trial counts a log as delivered is the trial monitor's business (it writes
the ``delivered`` event); the cycle moves on as soon as the log is placed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from atvs_study.command import Event
from atvs_study.control.planner import Carried, Plan, Planner, PlannerConfig
from atvs_study.control.timing import (
    GRAVITY,
    MotionLimits,
    PathTiming,
    actuator_lag,
    joint_path,
    lower_bound,
    motion_limits,
    path_lower_bound,
    straight_joint_path,
    swing_period,
    time_path,
)
from atvs_study.control.tip import TipKinematics
from atvs_study.control.trajectory import (
    _segment,
    arc_lengths,
    closest_point,
    distance,
    distance_at,
    vnorm,
)
from atvs_study.delivery import TargetBox, placed
from atvs_study.goal import TaskGoal
from atvs_study.tasks import grapple
from atvs_study.tasks.base import Leg
from atvs_study.tasks.grapple import (
    _rotate,
    axis_error,
    rotate,
    within_limits,
)
from atvs_study.tasks.placement import CLEARANCE, SWING_TOL, place_spot, place_xy
from sims.base import JointRole, Observation, Scene, SystemSpec
from sims.jit import IN_1D, IN_2D, dot2, dot3, dot_fused, jitable, kernel

LEGS = ("to_pick", "to_place")
_ROTATING = (*LEGS, "grab")  # the states in which the rotator turns the grapple to fit


@dataclass(frozen=True, kw_only=True)
class TaskConfig:
    """Geometry and timing of the work cycle. Lengths in m, times in s."""

    clearance: float = CLEARANCE  # planner clearance between the carried body and obstacles
    planner_style: str = "smooth"  # "smooth" (one blended move), "lift" or "shortest"
    arrive_tol: float = 0.08  # tip within this of a leg's target = arrived
    pick_offset: float = 0.0  # grapple centre above the log's axis at the pick point
    drop: float = 0.3  # a placed log's underside this far above where it will rest
    grapple_radius: float = 0.6  # horizontal half-size of the open grapple
    grapple_below: float = 0.35  # how far the claws reach below the grapple centre
    rotator_gain: float = 1.5  # 1/s, rotator speed per radian of misalignment
    rotator_speed: float = 0.6  # fraction of the rotator's speed limit the task uses
    automate_grip: bool = False  # the automation closes/opens the claws (autonomous)
    chain: bool = True  # after a grab/release the next leg starts without a button
    hold_time: float = 0.3  # a grasp/release must persist this long to count
    grab_hold: float = 0.1  # … an automated grab: the claws shut and stopped this long
    lift_off: str = "near"  # a leg leaves vertically: "near" something below, or "always"
    tip_rest: bool = True  # a timed leg is at rest once the tip is (not only its generator)
    grip_timeout: float = 4.0  # automated grab gives up and retries after this
    grab_open: float = 0.9  # automated grab: claws at least this open before closing
    lift_check: float = 1.0  # carrying this long without a held log = missed or dropped: pick again
    stall_speed: float = 0.02  # m/s; a leg near its end this slow for stall_time = arrived
    stall_time: float = 0.6
    stall_arrives: bool = True  # off where the operator drives (guidance): idle ≠ blocked
    align_tol: float = 0.1  # rad; an automated grab waits for the jaws this well turned
    timing_lag: float = 0.3  # s of acceleration the timed speed may lead the tip's speed by
    tip_speed: float = 1.5  # m/s, the automation's cap on the tip speed along a path
    tip_accel: float = 0.8  # m/s², … on its acceleration (the joints may allow less)
    progress_slack: float = 2.0  # m/s the progress along a path may outrun the tip's speed
    # the timed speed is commanded the TIP actuators' lag ahead (`_lead_time`), and a
    # timed leg is at rest once that commanded speed is; False: cycle_version 1 and 2
    lag_lead: bool = True
    # the timing brakes for slower stretches with the present acceleration and the stop
    # at the end in view (`PathTiming.end_aware`); False: cycle_version 1 to 3
    end_aware: bool = True
    # the planner bridges the valleys of a smooth move's height profile (`PlannerConfig.
    # bridge`); False: cycle_version 1 to 4
    bridge: bool = True
    # with a log held, the to_place leg is planned for the log as it is — its axis at
    # the yaw the rotator turns it to along the path (`Carried.half_length`,
    # `Plan.yaw`) — and the rotator follows that yaw; False: the disc of half its
    # length, the rotator turning to the place's yaw at once (cycle_version 1 to 5)
    oriented: bool = True
    # the automation turns the held log (the rotator) along its leg, so the log may be
    # planned at that yaw; False where the operator works the rotator (guidance, whose
    # way points only cue): there the log's yaw along the leg is nobody's plan, and the
    # held log is planned as the disc of half its length (its place stays `place_spot`)
    yaw_commanded: bool = True
    yaw_tol: float = 0.05  # rad the executed yaw may stray from the planned one (planned for)
    # rad the grapple may swing while an oriented log is lowered (`placement.swing_margin`)
    swing_tol: float = SWING_TOL
    # while the held log is lowered into place (to_place's ``down``) the tip follows the
    # grapple's swing, which damps it (`_swing_damping`); False: cycle_version 1 to 6
    swing_damp: bool = True
    # … about the load's resting angle, not plumb: a log gripped off its middle hangs
    # leaning, and damping the lean drags the tip off the path's end (`_swing_damping`);
    # False: cycle_version 1 to 8
    swing_rest: bool = True
    # grabbing by itself, the automation fetches a log whose middle no other log lies
    # within the open grapple's reach of before one crowded so (`_choose_log`); False:
    # cycle_version 1 to 7
    clear_grip: bool = True
    # the held log hangs in the closed claws, not under them: the carried body reaches
    # the deeper of the claws (``grapple_below``) and the log's underside, tilted by up
    # to ``pitch_tol`` in the grip, below the grapple centre (`_held_depth`); False: the
    # log's radius and the claws' reach stacked (cycle_version 1 to 9)
    held_depth: bool = True
    # rad the held log may pitch in the grip while carried (planned for by `_held_depth`)
    pitch_tol: float = 0.16
    # the automation's legs change speed over one swing period instead of ramping the
    # acceleration over one (`time_path`'s ``one_period``; the bound is timed as before);
    # False: cycle_version 1 to 9
    one_period: bool = True
    # a grapple that does not hang free (`GrappleAxes.hangs_free`: the loader's head,
    # held by its rotator's motor) is planned as not swinging: a leg is timed with no
    # swing period to shape its speed changes for (the joints' own jerk), and a held log
    # pitched by no more than ``held_pitch_tol`` instead of the free grip's
    # ``pitch_tol`` (`_held_depth`); False: cycle_version 1 to 10, every grapple planned
    # as hanging free
    rotator_hold: bool = True
    # rad a powered rotator lets a held log stray from the angle it turns it to (the
    # loader's pilot cycle, measured: at most 0.0025 rad, the rotator within 0.003 rad)
    held_pitch_tol: float = 0.05

    def __post_init__(self) -> None:
        for name in ("clearance", "arrive_tol", "drop", "grapple_radius", "grapple_below"):
            if getattr(self, name) < 0:
                raise ValueError(f"TaskConfig.{name} must be >= 0")
        if self.lift_off not in ("near", "always"):
            raise ValueError('TaskConfig.lift_off must be "near" or "always"')
        if not 0 < self.rotator_speed <= 1:
            raise ValueError("TaskConfig.rotator_speed must be in (0, 1]")


class WorkCycle:
    """Pick–place cycle for one trial (implements `atvs_study.tasks.base.Task`)."""

    def __init__(
        self,
        spec: SystemSpec,
        scene: Scene,
        goal: TaskGoal,
        config: TaskConfig | None = None,
        kin: TipKinematics | None = None,
    ) -> None:
        self.spec = spec
        self.kin = kin
        self._tip = spec.indices(JointRole.TIP)
        # the limits of every joint, read off its actuator; the bound of each finished
        # state is the time-optimal move of these joints from where it began to where it
        # ended (`lower_bound` events)
        self.limits = motion_limits(spec.joints)
        # … and the TIP joints' alone, which every re-plan times its path under: made once
        # (a `MotionLimits` checks its arrays as it is made, ≈ 10 µs a re-plan)
        self._tip_only = MotionLimits(
            velocity=self.limits.velocity[self._tip],
            acceleration=self.limits.acceleration[self._tip],
            jerk=self.limits.jerk[self._tip],
        )
        self._bound_joints = np.concatenate(
            [self._tip, spec.indices(JointRole.ROTATOR), spec.indices(JointRole.CLAW)]
        )
        self._entered_q: np.ndarray | None = None
        self.scene = scene
        self.goal = goal
        self.config = config or TaskConfig()
        self._lead = self._lead_time() if self.config.lag_lead else 0.0
        self.source = scene.region(goal.source)
        self.target = scene.region(goal.target)
        self._target_box = TargetBox.of(self.target)
        self.planner = Planner(
            scene,
            PlannerConfig(
                clearance=self.config.clearance,
                style=self.config.planner_style,
                bridge=self.config.bridge,
            ),
        )
        self.frame = spec.grapple
        # the machine's axes as the kernels take them (`grapple.fit_error`'s arrays)
        self._grip_axis = np.array(self.frame.grip_axis, dtype=float)
        self._log_axis = np.array(self.frame.log_axis, dtype=float)
        self._rotator_axis = np.array(self.frame.rotator_axis, dtype=float)
        slew = scene.slew
        self._slew_joint = (
            spec.index(slew.joint) if slew is not None and slew.joint in spec.joint_names else None
        )
        self._rot = spec.indices(JointRole.ROTATOR)
        # the rotator's speed limit as the task uses it
        self._rotator_limit = (
            self.config.rotator_speed * spec.joints[int(self._rot[0])].speed_limit
            if self._rot.size
            else 0.0
        )
        self._claw = spec.indices(JointRole.CLAW)
        self._state = "idle"
        self._resume_to = ""
        self._leg: Leg | None = None
        self._versions = 0
        self._timer = 0.0
        self._hold = 0.0
        self._unheld = 0.0
        self._t_prev: float | None = None
        self._tip_prev: np.ndarray | None = None
        self._grapple_prev: list[np.ndarray] = []  # the last two periods' grapple positions
        self._grapple_acc = np.zeros(3)  # its acceleration, by their second difference
        self._dt_prev = 0.0
        # the carried grapple's rest offset in its frame (along, across its grip axis)
        self._rest: tuple[float, float] | None = None
        self._rest_n = 0  # … from this many samples
        self._initial: set[int] | None = None
        self._placed: set[int] = set()  # placed by this cycle (not there at the start)
        self._pick_log = -1

    # -- Task interface ----------------------------------------------------------------
    @property
    def state(self) -> str:
        if self._state in LEGS and self._leg is not None:
            return f"{self._state}:{self._leg.phase}"
        return self._state

    @property
    def done(self) -> bool:
        return len(self._placed) >= self.goal.logs

    @property
    def placed(self) -> int:
        """Logs this cycle has placed in the target (`atvs_study.delivery.placed`)."""
        return len(self._placed)

    @property
    def running(self) -> bool:
        return self._state in LEGS and self._leg is not None

    @property
    def leg(self) -> Leg | None:
        return self._leg

    @property
    def phase(self) -> str:
        """The coarse state: idle, to_pick, grab, to_place, release, interrupted, done."""
        return self._state

    def start(self, obs: Observation, t: float) -> tuple[Event, ...]:
        """Start the cycle (from idle) or resume it (after an interrupt)."""
        if self._state == "interrupted":
            state = self._resume_to
            out = [Event(t=t, kind="resume", detail=state)]
            out += self._enter(state, obs, t, replan=True)
            return tuple(out)
        if self._state in ("idle", "no_log"):
            return self._enter("to_place" if obs.held else "to_pick", obs, t)
        return ()

    def stop(self, obs: Observation, t: float) -> tuple[Event, ...]:
        """Interrupt: the automation lets go until ``start`` resumes it."""
        if self._state in (*LEGS, "grab", "release"):
            self._resume_to = self._state
            self._state = "interrupted"
            return (Event(t=t, kind="interrupt", detail=self._resume_to), self._state_event(t))
        return ()

    def update(self, obs: Observation, t: float) -> tuple[Event, ...]:
        dt = 0.0 if self._t_prev is None else max(t - self._t_prev, 0.0)
        speed = 0.0
        if self._tip_prev is not None and dt > 0:
            speed = distance(obs.tip, self._tip_prev) / dt
        self._t_prev, self._tip_prev = t, obs.tip.copy()
        if self.config.swing_rest:
            self._track_grapple(obs, dt)
        events: list[Event] = []
        in_target = placed(obs.log_pos, obs.held, self._target_box)
        if self._initial is None:
            self._initial = set(in_target)
        self._placed.update(i for i in in_target if i not in self._initial)
        state = self._state
        if state == "no_log" and self._choose_log(obs) >= 0:  # one came to lie where it can
            events += self._enter("to_pick", obs, t)  # be fetched (`_choose_log`)
            state = self._state
        if state in LEGS and self._leg is not None:
            events += self._progress(obs, t, dt, speed)
        elif state == "grab":
            self._timer += dt
            held = bool(obs.held)
            if self.config.automate_grip and not held and self._timer > self.config.grip_timeout:
                events += self._enter("to_pick", obs, t)  # missed it: open, re-plan, retry
            elif (held and self._claws_still(obs)) or (
                self.config.automate_grip and self._claws_shut(obs)
            ):
                # Held, and the claws done squeezing (lifting a half-closed grip drops the
                # log). A log may count as held only once it is off its support (the
                # loader): claws closed and stopped, the automation lifts and checks.
                self._hold += dt
                hold = self.config.grab_hold if self.config.automate_grip else self.config.hold_time
                if self._hold >= hold and (
                    not self.config.automate_grip or self._timer >= hold * 2
                ):
                    events += self._enter("to_place", obs, t)
            else:
                self._hold = 0.0
        elif state == "release":
            self._timer += dt
            opened = obs.claw_opening >= (0.9 if self.config.automate_grip else 0.3)
            if not obs.held and opened:
                self._hold += dt
                if self._hold >= self.config.hold_time:
                    if self.done:
                        events += self._enter("done", obs, t)
                    elif self.config.chain:
                        events += self._enter("to_pick", obs, t)
                    else:
                        events += self._enter("idle", obs, t)
            else:
                self._hold = 0.0
        if self.done and self._state not in ("done", "release", "interrupted"):
            events += self._enter("done", obs, t)
        return tuple(events)

    def automation_extra(self, obs: Observation) -> np.ndarray:
        qd = np.zeros(len(self.spec.joints))
        state = self._state
        if state in _ROTATING and self._rot.size:
            err = self._rotator_error(obs)
            if err is not None:
                i = int(self._rot[0])
                limit = self._rotator_limit
                cmd = self.config.rotator_gain * err
                ff = self._yaw_feedforward(obs)
                if ff != 0.0:  # (only then: versions before 6 compute as they did)
                    cmd += ff
                qd[i] = min(max(cmd, -limit), limit)  # np.clip
        v = self.tip_extra(obs)
        if v is not None:
            qd[self._tip] += self.kin.joint_velocities(obs.q[self._tip], v)
        if self.config.automate_grip and self._claw.size:
            for i in self._claw:
                v = self.spec.joints[i].speed_limit
                if state == "to_pick":
                    qd[i] = v if obs.claw_opening < 0.98 else 0.0
                elif state == "grab":
                    qd[i] = -v
                elif state == "to_place":
                    qd[i] = -0.1 * v  # keep squeezing the log
                elif state == "release":
                    qd[i] = v if obs.claw_opening < 0.98 else 0.0
        return qd

    def tip_extra(self, obs: Observation) -> np.ndarray | None:
        """The tip velocity (m/s, (3,)) `automation_extra` adds now: the swing damping
        while a held log is lowered into place (`_swing_damping`); None otherwise."""
        if self.config.swing_damp and self._state == "to_place" and self.kin is not None:
            leg = self._leg
            if leg is not None and leg.phase == "down":
                return self._swing_damping(obs)
        return None

    def _swing_damping(self, obs: Observation) -> np.ndarray:
        """Tip velocity (m/s) toward where the grapple has swung, ``k`` times its offset
        from where it rests: a pivot moved so turns the pendulum's θ'' = -ω²(θ - θ₀) into
        θ'' = -ω²(θ - θ₀) - kθ' (damping ratio k / 2ω). ``k = ω``, half the critical
        gain: at 2ω the hydraulic drive's lag (0.15 s) made it a 0.5 s oscillation of the
        tip. The swing left at the release is the one the corner into the descent sets
        going (the tip's horizontal braking ends within a fraction of a swing period,
        ≈ 3-7°, 2.7 s before the release), not what the descent itself does; undamped,
        the release caught it at whatever phase the stop came to (direct motors: 1.58°
        with cycle_version 6, 0.62° with 5, both swinging 2° in their last second).

        Where it rests, θ₀, is not plumb when the log is gripped off its middle: the
        load's centre of mass hangs under the tip, so the grapple leans (the hydraulic
        pilot's first log, gripped 5.8 cm off: ≈ 2.5 cm, 1.1°), and an offset counted
        from plumb (cycle_version 7) kept the tip moving after a grapple that swung
        about that lean — the tracker held the tip 3.4 cm short of the path's end and
        the release caught the grapple 4.4 cm off plumb (1.81°). From version 9 the
        offset is counted from the rest `_track_grapple` estimates; no mass or grip
        needs to be known."""
        rest = self._rest if self.config.swing_rest else None  # none before version 9
        r0, r1 = (0.0, 0.0) if rest is None else rest
        return _damping(
            obs.grapple_pos, obs.tip, obs.grapple_quat, self._grip_axis, r0, r1,
            rest is not None, dot_fused(),
        )  # fmt: skip

    def _track_grapple(self, obs: Observation, dt: float) -> None:
        """Keep the grapple's acceleration a (m/s²) from its last three positions, one
        control period apart, and, while a log is carried (to_place), the horizontal
        offset g from the tip it would rest at: g + a / ω², the pendulum's own equation
        (a = -ω²(g - g₀)), which a still grapple reads as its offset, lean and all, and
        a swinging one as its rest. The grapple is no point mass, so that holds only
        roughly (≈ 1 cm of a swing comes through); a grip's lean does not change while
        it holds, so the estimate is the mean of every sample since the grip, kept in
        the frame of the grapple's heading, where the lean stands still while the
        rotator and the slew turn it (`_swing_damping`)."""
        hist = self._grapple_prev
        if len(hist) == 2 and dt > 0 and self._dt_prev > 0:
            grapple._acceleration(
                obs.grapple_pos, hist[1], hist[0], dt, self._dt_prev, self._grapple_acc
            )
        self._grapple_prev = [*hist[-1:], obs.grapple_pos.copy()]
        self._dt_prev = dt
        if self._state != "to_place" or not obs.held or len(hist) < 2:
            self._rest = None
            return
        l0, l1 = _rest_sample(
            obs.grapple_pos, obs.tip, self._grapple_acc, obs.grapple_quat, self._grip_axis,
            dot_fused(), 2.0,
        )  # fmt: skip
        if self._rest is None:
            self._rest, self._rest_n = (l0, l1), 1
        else:
            self._rest_n += 1  # the mean of every sample since the grip
            n, (r0, r1) = self._rest_n, self._rest
            self._rest = (r0 + (l0 - r0) / n, r1 + (l1 - r1) / n)

    def _yaw_feedforward(self, obs: Observation) -> float:
        """Rotator speed (rad/s) that turns the held log at its planned yaw's rate along
        the leg (`Plan.yaw_rate` × the timed speed) less what the slew turns it by: the
        proportional term alone would trail a turning reference by rate / gain (0.1 rad
        at the forwarder's turn, 0.17 m at the end of a 3.3 m log)."""
        leg = self._leg
        if self._state != "to_place" or leg is None or leg.plan.yaw is None:
            return 0.0
        slew = 0.0 if self._slew_joint is None else float(obs.qd[self._slew_joint])
        return leg.plan.yaw_rate(leg.s) * leg.speed - slew

    def _rotator_error(self, obs: Observation) -> float | None:
        """How far (rad) the rotator still has to turn the grapple to fit, None when
        there is nothing to fit to."""
        desired = self._desired_axis(obs)
        if desired is None:
            return None
        i = int(self._rot[0])
        j = self.spec.joints[i]
        quat, along = self._current_body(obs)
        # `fit_error`'s kernel with the axes made once (it makes them from tuples)
        # (the module's name: the compiled kernel once loaded, not its stand-in)
        err = grapple._fit_error(obs.grapple_quat, self._rotator_axis, quat, along, desired)
        return within_limits(err, obs.q[i], j.lower, j.upper)

    def replan(
        self, obs: Observation, t: float, *, via: np.ndarray | None = None
    ) -> tuple[Event, ...]:
        """Re-plan the running leg from the tip, through ``via`` when given (§6.2.3)."""
        leg = self._leg
        if leg is None or self._state not in LEGS:
            return ()
        plan, timing = self.plan_from(obs, leg, via=via)
        self._versions += 1
        self._leg = Leg(
            name=leg.name,
            target=leg.target,
            plan=plan,
            body=leg.body,
            version=self._versions,
            travelled=leg.travelled + leg.s,
            # a re-plan continues the leg: a new path that starts with a short climb (the
            # tip at the top of its reach, re-planned every period) does not put a leg
            # that is already moving back into `up`
            phase=_forward(leg.phase, _phase(plan.points, 0.0, plan.cum)),
            timing=timing,
            speed=leg.speed,
            accel=leg.accel,
            command=leg.command,
        )
        return ()

    def walled_in(self, p: np.ndarray) -> bool:
        """Whether the running leg's load, carried with the tip at ``p``, lies within the
        obstacles' margins, where the planner moves it only vertically
        (`Planner.walled_in`); False with no leg running."""
        leg = self._leg
        return leg is not None and self.planner.walled_in(p, leg.body)

    def plan_from(
        self, obs: Observation, leg: Leg, *, via: np.ndarray | None = None
    ) -> tuple[Plan, PathTiming | None]:
        """A new path for ``leg`` from the tip now (through ``via`` when given) and its
        timing, without changing the task: what one re-plan costs (`replan`, and the
        bench's re-planning time)."""
        slew = self._slew_angle(obs)
        # from a tip under way: no lift-off (re-planned every period, a path that began
        # with one would brake for its corner every period)
        if via is None:
            yaw = self._yaw_span(obs) if leg.body.half_length > 0 else None
            plan = self.planner.plan(
                obs.tip, leg.target, leg.body, slew=slew, lift_off=False, yaw=yaw
            )
        else:
            via = self.planner.clip(via)
            plan = self.planner.plan_via(
                obs.tip, via, leg.target, leg.body, slew=slew, lift_off=False
            )
        return plan, self._time(plan, obs)

    # -- internals ---------------------------------------------------------------------
    def _state_event(self, t: float) -> Event:
        return Event(t=t, kind="task_state", detail=self.state)

    def _enter(self, state: str, obs: Observation, t: float, replan: bool = False) -> list[Event]:
        out = self._bound_event(obs, t, resumed=replan)
        self._timer = 0.0
        self._hold = 0.0
        self._unheld = 0.0
        if state in LEGS:
            leg = self._make_leg(state, obs)
            if leg is None:
                self._state, self._leg = "no_log", None
                return [self._state_event(t)]
            self._leg = leg
        elif state not in ("grab", "release"):
            self._leg = None
        self._state = state
        return [*out, self._state_event(t)]

    def _bound_event(self, obs: Observation, t: float, *, resumed: bool) -> list[Event]:
        """A ``lower_bound`` event for the state just left (``detail`` its name,
        ``value`` seconds): the time-optimal joint move (`lower_bound`) from the
        configuration it began in to the one it ended in, under `bound_limits`. A
        resumed state starts its bound afresh (the interruption is the operator's)."""
        began, self._entered_q = self._entered_q, obs.q[self._bound_joints].copy()
        if resumed or began is None or self._state not in (*LEGS, "grab", "release"):
            return []
        value = self.bound(began, self._entered_q, obs)
        return [Event(t=t, kind="lower_bound", detail=self._state, value=value)]

    def _make_leg(self, name: str, obs: Observation) -> Leg | None:
        cfg = self.config
        hang = float(np.linalg.norm(obs.tip - obs.grapple_pos))
        up = np.array([0.0, 0.0, hang])
        if name == "to_pick":
            log = self._choose_log(obs)
            if log < 0:
                return None
            self._pick_log = log
            # the grasp centre pick_offset above the log's axis, and high enough over its
            # support that the closing claws sweep under the log clear of it (at the axis,
            # a forwarder's hinged claws dig into the ground and close on nothing)
            support = float(obs.log_pos[log][2]) - self._radius(log)
            grab_z = max(
                float(obs.log_pos[log][2]) + cfg.pick_offset, support + self.frame.claw_sweep
            )
            target = np.array([*obs.log_pos[log][:2], grab_z]) + up
            body = Carried(below=hang + cfg.grapple_below, radius=cfg.grapple_radius)
        else:
            held = obs.held[0] if obs.held else max(self._pick_log, 0)
            r = self._radius(held)
            half = 0.5 * self._length(held)
            target = self._place_point(obs, held) + up
            if cfg.held_depth:
                below = hang + self._held_depth(r, half)
            else:  # cycle_version 1 to 9, summed as they summed it (bit-identical)
                below = hang + r + cfg.grapple_below
            if self._oriented() and cfg.yaw_commanded:
                body = Carried(
                    below=below,
                    radius=cfg.grapple_radius,
                    half_length=half,
                    log_radius=r,
                    yaw_tol=cfg.yaw_tol,
                )
            else:
                body = Carried(below=below, radius=max(half, cfg.grapple_radius))
        plan = self.planner.plan(
            obs.tip,
            target,
            body,
            slew=self._slew_angle(obs),
            lift_off=self._lift_off(obs),
            yaw=self._yaw_span(obs) if body.half_length > 0 else None,
        )
        self._versions += 1
        return Leg(
            name=name,
            target=target,
            plan=plan,
            body=body,
            version=self._versions,
            phase=_phase(plan.points, 0.0, plan.cum),
            timing=self._time(plan, obs),
        )

    def _held_depth(self, radius: float, half: float) -> float:
        """How far (m) the carried body reaches below the grapple centre with a log of
        ``radius`` and half length ``half`` held. The log is gripped at its axis, where
        the closed claws' arcs centre (`sims.forwarder.machine_mjcf.grasp_centre_z`),
        so its underside lies ``radius`` below the grapple centre, and its ends up to
        ``half · sin(pitch_tol)`` lower while it pitches in the grip; the claws reach
        ``grapple_below``. The body reaches the deeper of the two (cycle_version 10;
        before, the two stacked).
        Measured on the pilot's forwarder (both drives, its first log, 3.3 m, r 0.13,
        the simulation's geoms): the closed claws reach 0.27 m below the grapple
        centre, the log's underside 0.27 m with cycle_version 9 (pitching up to 5.9°)
        and 0.33 m with 10 (up to 8.6°: its quicker speed changes pitch it more), hence
        ``pitch_tol`` 0.16 rad (9.2°) and a body 0.39 m deep against 9's stacked
        0.48 m; with a log held every leg climbed those 0.09 m more over the stakes and
        came down them again."""
        cfg = self.config
        return max(cfg.grapple_below, radius + half * float(np.sin(self._pitch_tol())))

    def _swings(self) -> bool:
        """Whether the grapple hangs free to swing (`GrappleAxes.hangs_free`); always
        before cycle_version 11, which timed and planned every machine as if it did."""
        return self.frame.hangs_free or not self.config.rotator_hold

    def _pitch_tol(self) -> float:
        """Rad a held log may pitch in the grip while carried. In a grapple hanging free
        the log pitches as the grip lets it (``pitch_tol``, measured on the forwarder:
        up to 8.6°); where a powered joint holds the grapple (the loader's rotator,
        which turns the log level) only as far as that joint strays from its command
        (``held_pitch_tol``)."""
        return self.config.pitch_tol if self._swings() else self.config.held_pitch_tol

    def _oriented(self) -> bool:
        """Whether a held log is planned at its yaw: the task turns it about the vertical
        (a rotator whose axis is the hanging grapple's vertical). The loader's rotator
        tilts the log in the crane's plane, where it has no yaw: planned as before."""
        if not (self.config.oriented and self._rot.size):
            return False
        ax = np.abs(np.asarray(self.frame.rotator_axis, dtype=float))
        return bool(ax[2] > 0.999 * float(np.linalg.norm(ax)))

    def _yaw_span(self, obs: Observation) -> tuple[float, float]:
        """The held log's yaw now and the yaw it is to be placed at: the place's axis,
        the way round the rotator turns it to (`_rotator_error` at the place)."""
        current = self._current_axis(obs)
        i = int(self._rot[0])
        j = self.spec.joints[i]
        axis = rotate(obs.grapple_quat, self.frame.rotator_axis)
        err = within_limits(
            axis_error(axis, current, self._place_axis()), obs.q[i], j.lower, j.upper
        )
        y0 = float(np.arctan2(current[1], current[0]))
        return y0, y0 + err

    def _lift_off(self, obs: Observation) -> bool:
        """Whether a new leg leaves the tip vertically (the planner's ``approach``): with
        a log held, or with the open claws nearer than that to what lies below them (a
        log, an obstacle's top, a region's floor). ``lift_off = "always"`` (the mode
        parameter ``cycle_version = 1``): every leg."""
        cfg = self.config
        if cfg.lift_off == "always" or obs.held:
            return True
        xy = obs.grapple_pos[:2]
        lowest = float(obs.grapple_pos[2]) - cfg.grapple_below
        below = [-np.inf]
        for boxes, side, grow in (
            (self.scene.regions, -1.0, 0.0),
            (self.scene.obstacles, 1.0, 1.0),
        ):
            for b in boxes:  # a region's floor, an obstacle's top (grown by the grapple)
                reach = np.asarray(b.half_size[:2]) + grow * cfg.grapple_radius
                if np.all(np.abs(xy - np.asarray(b.center[:2])) <= reach):
                    below.append(b.center[2] + side * b.half_size[2])
        for i, p in enumerate(obs.log_pos):
            if vnorm(p[:2] - xy) <= cfg.grapple_radius + 0.5 * self._length(i):
                below.append(float(p[2]) + self._radius(i))
        return lowest - max(below) < self.planner.config.approach

    def _time(self, plan: Plan, obs: Observation) -> PathTiming | None:
        """The plan's path timed to the joints' limits from the configuration now (None
        without the machine's kinematics). The plan's own arc lengths are the ones the
        resampling needs (`Plan.cum`: the tracker reads them too), not worked out again."""
        points = plan.points
        if self.kin is None or len(points) < 2:
            return None
        s, q, p = joint_path(self.kin, obs.q[self._tip], points, cum=plan.cum)
        cfg = self.config
        hang = vnorm(obs.tip - obs.grapple_pos)
        # where nothing swings (the loader) there is no period to shape the speed changes
        # over: the jerk is the joints' own (`time_path`'s ``j_path``), and one_period's
        # pulses, a period long, would only stretch the corners
        swings = self._swings()
        return time_path(
            s,
            q,
            self._tip_only,
            tip_speed=cfg.tip_speed,
            tip_accel=cfg.tip_accel,
            swing=swing_period(hang) if swings else 0.0,
            tip=p,
            end_aware=cfg.end_aware,
            one_period=cfg.one_period and swings,
        )

    def _lead_time(self) -> float:
        """Seconds the TIP joints' actuators answer a speed reference late, on average
        (`actuator_lag`: a hydraulic drive's dead time + spool lag, 0 for the direct
        motors): the lead the timed speed is commanded with, so the tip moves on the
        generator's profile instead of that much behind it."""
        if not self._tip.size:
            return 0.0
        return float(np.mean([actuator_lag(self.spec.joints[i]) for i in self._tip]))

    def bound(self, q0: np.ndarray, q1: np.ndarray, obs: Observation) -> float:
        """Seconds of the time-optimal move from joint positions ``q0`` (the bound joints:
        TIP, rotator, claws) to ``q1`` under the limits the automation moves by, obstacles
        ignored: the larger of the joint-space move under the actuators' limits
        (`lower_bound`, ruckig, every joint synchronised) and the time-optimal motion
        along the straight joint-space move of the TIP joints under the caps the
        automation times its paths with (`time_path`: the joints' limits and the tip
        caps; `path_lower_bound`, jerk dropped). Both are true lower bounds; the
        generator's own time along that move (`generator_time`, an online heuristic)
        was used before and is none: the loader's first leg came in under it."""
        lim = self.limits
        idx = self._bound_joints
        joint = lower_bound(
            q0,
            q1,
            MotionLimits(
                velocity=lim.velocity[idx], acceleration=lim.acceleration[idx], jerk=lim.jerk[idx]
            ),
        )
        n = len(self._tip)
        if self.kin is None or n == 0:
            return joint
        s, q, p = straight_joint_path(self.kin, q0[:n], q1[:n])
        if s[-1] < 1e-3:
            return joint
        cfg = self.config
        hang = float(np.linalg.norm(obs.tip - obs.grapple_pos))
        timing = time_path(
            s,
            q,
            self._tip_only,
            tip_speed=cfg.tip_speed,
            tip_accel=cfg.tip_accel,
            swing=swing_period(hang),
            tip=p,
            end_aware=cfg.end_aware,
        )
        return max(joint, path_lower_bound(timing))

    def _slew_angle(self, obs: Observation) -> float | None:
        """The slew joint's angle, for planning around a slewing crane's column."""
        return None if self._slew_joint is None else float(obs.q[self._slew_joint])

    def _progress(self, obs: Observation, t: float, dt: float, speed: float) -> list[Event]:
        leg = self._leg
        assert leg is not None
        path, cum = leg.path, leg.cum
        e = distance_at(path, leg.s, obs.tip, cum=cum)
        w = 1.0 + e
        _, closest = closest_point(
            path, obs.tip, s_min=leg.s - w, s_max=leg.s + w, cum=cum, segs=leg.segments
        )
        # the progress moves toward the closest point by no more than the tip could have
        # moved along the path since the last period (its travel, and `progress_slack`
        # to catch up): continuous, as a path-following controller's is. Set to the
        # closest point, it jumps along the path by up to a metre in one period after an
        # operator's push beside it, and every tracker's reference with it.
        step = (speed + self.config.progress_slack) * dt
        leg.s = min(max(closest, leg.s - step), leg.s + step)
        if leg.timing is not None and dt > 0:
            # the generator may run ahead of the tip's own speed by what the actuators'
            # lag explains, no more: an operator holding the machine (blending, a
            # takeover) or a blocked tip does not let it wind up a speed the tip would
            # jump to when it is let go
            ahead = speed + leg.timing.accel * self.config.timing_lag
            v, a = leg.speed, leg.accel
            if v > ahead:
                v, a = ahead, min(a, 0.0)
            _, leg.speed, leg.accel, leg.command = leg.timing.step_lead(leg.s, v, a, dt, self._lead)
        before = leg.phase
        leg.phase = _forward(before, _phase(path, leg.s, cum))
        events: list[Event] = []
        if leg.phase != before:
            events.append(self._state_event(t))
        total = float(cum[-1])
        near_end = leg.s >= total - 0.3 or leg.phase == "down"
        leg.stalled_for = (
            leg.stalled_for + dt if near_end and speed < self.config.stall_speed else 0.0
        )
        cfg = self.config
        if leg.name == "to_pick" and not cfg.automate_grip:
            # the operator grabbed a log before the leg counted as arrived (it stopped
            # short of the pick point): the pick is done, guide the load to its place
            self._hold = self._hold + dt if obs.held else 0.0
            if self._hold >= cfg.hold_time:
                return events + self._enter("to_place", obs, t)
        if leg.name == "to_place":
            # nothing held for lift_check: an automated grab lifted nothing, or the log
            # slipped out of the operator's grip; either way pick it up again (carrying
            # on would guide an empty grapple to the bunk)
            self._unheld = 0.0 if obs.held else self._unheld + dt
            if self._unheld >= cfg.lift_check:
                return events + self._enter("to_pick", obs, t)
        # a timed leg arrives once its generator has brought the tip to rest as well:
        # cutting the last centimetres of a jerk-limited stop short is a sudden stop,
        # and the grapple swings from it. … or once the tip has stopped there itself
        # (``tip_rest``): a generator re-started from the tip's progress that found too
        # little room left to stop in plans past the end and back, and its speed takes
        # a second to come down while the tip already stands on the end point. (With
        # ``lag_lead`` the generator's speed is the one commanded, the actuators' lag
        # ahead: the tip is at rest as that speed reaches it, not a lag later.)
        at_rest = (
            leg.timing is None
            or leg.command <= cfg.stall_speed
            or (cfg.tip_rest and speed <= cfg.stall_speed)
        )
        arrived = at_rest and distance(obs.tip, leg.target) <= cfg.arrive_tol
        stalled = cfg.stall_arrives and leg.stalled_for >= cfg.stall_time
        # an automated grab closes the claws only once they are open again (a retry
        # after a missed grab starts with them closed)
        # … and, on a timed leg, only once the rotator has turned the jaws across the log
        # (a fast leg can arrive before the grapple is turned; closing then misses)
        ready = not (cfg.automate_grip and leg.name == "to_pick") or (
            obs.claw_opening >= cfg.grab_open and self._aligned(obs, leg)
        )
        if ready and (arrived or stalled):
            events += self._enter("grab" if leg.name == "to_pick" else "release", obs, t)
        return events

    def _aligned(self, obs: Observation, leg: Leg) -> bool:
        if leg.timing is None or not self._rot.size:
            return True
        err = self._rotator_error(obs)
        return err is None or abs(err) <= self.config.align_tol

    def _claws_still(self, obs: Observation) -> bool:
        """The claws are not moving (closed onto a log, or not worked at all)."""
        if not self._claw.size:
            return True
        i = int(self._claw[0])
        return abs(float(obs.qd[i])) < 0.05 * self.spec.joints[i].speed_limit

    def _claws_shut(self, obs: Observation) -> bool:
        """The claws have closed onto something (or fully) and stopped moving."""
        if not self._claw.size:
            return False
        return self._claws_still(obs) and obs.claw_opening < self.config.grab_open

    def _choose_log(self, obs: Observation) -> int:
        """The log to fetch next: the one in the source nearest the tip; when the source
        is empty, the nearest log outside the target (set down beside it or perched on a
        pole): an operator picks such a log up again rather than stop. -1: none.

        Grabbing by itself (``automate_grip``, from cycle_version 8), the automation
        takes a log it can close the claws on first: one with another log's surface
        within the open grapple's reach of its middle is fetched only when no other is
        left. The claws closing across such a log land on its neighbour: the grapple
        tilts on it and the claws stop half shut on top of the log, which stays (demo
        S04 trial 18: a 4 m log's end 0.52 m beside the middle of the log nearest the
        tip, seven grabs and 58 s before the pushed logs came apart)."""
        pos = obs.log_pos
        free = [
            i
            for i, p in enumerate(pos)
            if i not in self._placed
            and i not in obs.held
            and not self.target.contains(p, margin=0.0)
        ]
        pool = [i for i in free if self.source.contains(pos[i], margin=0.05)] or free
        if not pool:
            return -1
        if self.config.clear_grip and self.config.automate_grip:
            return min(
                pool,
                key=lambda i: (self._crowded(obs, i), float(np.linalg.norm(pos[i] - obs.tip))),
            )
        return min(pool, key=lambda i: float(np.linalg.norm(pos[i] - obs.tip)))

    def _crowded(self, obs: Observation, log: int) -> bool:
        """Another log's surface lies within the open grapple's reach (``grapple_radius``,
        level) of ``log``'s middle, where the automation grabs it."""
        c = obs.log_pos[log][:2]
        for j, p in enumerate(obs.log_pos):
            if j == log or j in obs.held:
                continue
            axis = rotate(obs.log_quat[j], self.frame.log_axis)[:2]
            half = 0.5 * self._length(j)
            d = _segment_distance(c, p[:2] - half * axis, p[:2] + half * axis)
            if d - self._radius(j) < self.config.grapple_radius:
                return True
        return False

    def _radius(self, i: int) -> float:
        r = self.scene.log_radius
        return float(r[i]) if i < len(r) else 0.15

    def _length(self, i: int) -> float:
        n = self.scene.log_length
        return float(n[i]) if i < len(n) else 2.0 * self.config.grapple_radius

    def _place_point(self, obs: Observation, log: int) -> np.ndarray:
        """Above the target region's placing spot for ``log`` (`placement`: the middle, or
        moved along the region so the log's ends clear the front gate), clear of the logs
        already there."""
        c = np.asarray(self.target.center, dtype=float)
        h = np.asarray(self.target.half_size, dtype=float)
        r = self._radius(log)
        half = 0.5 * self._length(log)
        if self._oriented():
            # planned at its yaw, the log is lowered beside the front gate with no more
            # room than the place's margin: the margin of a swinging log, the simulated
            # operator's (`placement.place_spot`)
            hang = float(np.linalg.norm(obs.tip - obs.grapple_pos))
            cfg = self.config
            x, y = place_spot(
                self.target,
                self.scene.obstacles,
                half,
                r,
                hang,
                clearance=cfg.clearance,
                swing_tol=cfg.swing_tol,
            )
        else:  # cycle_version 1 to 5: the end margin alone
            x, y = place_xy(self.target, self.scene.obstacles, half, r)
        surface = c[2] - h[2]
        for i, p in enumerate(obs.log_pos):
            if i in obs.held:
                continue
            inside = np.all(np.abs(p[:2] - c[:2]) <= h[:2])
            if inside and p[2] - self._radius(i) < c[2] + h[2]:
                surface = max(surface, float(p[2]) + self._radius(i))
        return np.array([x, y, surface + self.config.drop + r])

    def _desired_axis(self, obs: Observation) -> np.ndarray | None:
        if self._state in ("to_pick", "grab"):
            if self._pick_log < 0 or self._pick_log >= len(obs.log_quat):
                return None
            return rotate(obs.log_quat[self._pick_log], self.frame.log_axis)
        leg = self._leg
        if self._state == "to_place" and leg is not None and leg.plan.yaw is not None:
            # the yaw the leg was planned for at the progress now (`Plan.yaw_at`)
            yaw = leg.plan.yaw_at(leg.s)
            return np.array([np.cos(yaw), np.sin(yaw), 0.0])
        return self._place_axis()

    def _place_axis(self) -> np.ndarray:
        """The long horizontal axis of the target region: how a log is placed."""
        h = np.asarray(self.target.half_size, dtype=float)
        return np.array([1.0, 0.0, 0.0]) if h[0] >= h[1] else np.array([0.0, 1.0, 0.0])

    def _current_axis(self, obs: Observation) -> np.ndarray:
        return rotate(*self._current_body(obs))

    def _current_body(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """The orientation and own axis of what the rotator lines up (`_current_axis`):
        the held log's while it is carried to its place, else the grapple's grip."""
        if obs.held and self._state == "to_place":
            return obs.log_quat[obs.held[0]], self._log_axis
        return obs.grapple_quat, self._grip_axis


_ORDER = {"up": 0, "move": 1, "down": 2}


def _forward(before: str, new: str) -> str:
    """Phase hysteresis: within one leg the phase only moves on (up → move → down).

    The phase read off the path flips back to ``up`` when the tip cannot finish the
    climb (the planned height is at the edge of the crane's reach, the closest point
    hovers on the corner) or when every re-plan starts with a vertical segment; holding
    the furthest phase reached keeps ``task_state`` from flipping every control period.
    """
    return new if _ORDER.get(new, 1) >= _ORDER.get(before, 0) else before


def _phase(path: np.ndarray, s: float, cum: np.ndarray | None = None) -> str:
    """The thesis's three loader states, read off the path at progress ``s``."""
    return _PHASES[_phase_index(path, arc_lengths(path) if cum is None else cum, s)]


_PHASES = ("up", "move", "down")


@kernel(f"i8({IN_2D}, {IN_1D}, f8)")
def _phase_index(path, cum, s):
    """`_phase` as the index of `_PHASES`, compiled (every control period of a leg)."""
    n_seg = path.shape[0] - 1
    i = _segment(cum, s)
    a, b = path[i], path[i + 1]
    d0, d1, d2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    norm = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)  # `vnorm`: numpy's dot, summed in order
    vertical = norm > 0 and abs(d2) >= 0.9 * norm
    if vertical and d2 > 0 and i == 0 and n_seg > 1:
        return 0
    if vertical and d2 < 0 and i == n_seg - 1 and n_seg > 1:
        return 2
    if i == n_seg - 1 and n_seg == 1 and d2 < 0 and vertical:
        return 2
    return 1


def make_task(
    spec: SystemSpec,
    scene: Scene,
    goal: TaskGoal,
    config: TaskConfig | None = None,
    kin: TipKinematics | None = None,
) -> WorkCycle:
    """The automated work cycle for ``goal`` (the loader's store-to-store task, or the
    forwarder's bunk → log → bunk transport)."""
    return WorkCycle(spec, scene, goal, config, kin)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance from the point ``p`` to the segment ``a``–``b`` (any dimension)."""
    ab = b - a
    den = float(ab @ ab)
    u = 0.0 if den <= 0.0 else min(max(float((p - a) @ ab) / den, 0.0), 1.0)
    return float(np.linalg.norm(p - (a + u * ab)))


# -- the carried grapple's swing, compiled (issue 21: every period a log is carried) ------
# numpy's dot products here are the host's (`sims.jit.dot_fused`), ``two`` the square's
# exponent passed in: Python squares with C pow, which LLVM would turn into x·x for a
# constant exponent (glibc's pow(x, 2.0) differs from x·x for about 1 value in 1200).


@jitable
def _level_heading(fused, quat, axis):
    """The grapple's grip ``axis`` turned by ``quat``, level and normalised (u), and the
    level axis across it (n = (−u₁, u₀)): u's norm as ``vnorm`` of the 2-vector, at least
    1e-9 (Python's max)."""
    a0, a1, _ = _rotate(quat[0], quat[1], quat[2], quat[3], axis[0], axis[1], axis[2])
    m = math.sqrt(dot2(fused, a0, a1, a0, a1))
    m = 1e-9 if 1e-9 > m else m
    u0, u1 = a0 / m, a1 / m
    return u0, u1, -u1, u0


@jitable
def _swing_rate(fused, g0, g1, g2):
    """2π over `swing_period` of the grapple hanging at offset g from the tip (rad/s), in
    its operations: ‖g‖ as `vnorm`, ``max(hang, 1e-3)`` as Python's."""
    hang = math.sqrt(dot3(fused, g0, g1, g2, g0, g1, g2))
    hang = 1e-3 if 1e-3 > hang else hang
    return 2.0 * math.pi / (2.0 * math.pi * math.sqrt(hang / GRAVITY))


@kernel(f"UniTuple(f8, 2)({IN_1D}, {IN_1D}, f8[::1], {IN_1D}, f8[::1], b1, f8)")
def _rest_sample(grapple_pos, tip, acc, quat, axis, fused, two):
    """One sample of where the carried grapple rests (`WorkCycle._track_grapple`): its
    offset g from the tip plus its acceleration over ω² (ω = `_swing_rate`), level, in
    the frame of its grip axis (`_level_heading`): (r·u, r·n), numpy's dots. Positions
    finite (the engine's) or NaN: at an infinite one ω is 0, which numpy divides by and
    a kernel, as Python, refuses (ZeroDivisionError)."""
    g0, g1, g2 = grapple_pos[0] - tip[0], grapple_pos[1] - tip[1], grapple_pos[2] - tip[2]
    w2 = _swing_rate(fused, g0, g1, g2) ** two
    r0, r1 = g0 + acc[0] / w2, g1 + acc[1] / w2
    u0, u1, n0, n1 = _level_heading(fused, quat, axis)
    return dot2(fused, r0, r1, u0, u1), dot2(fused, r0, r1, n0, n1)


@kernel(f"f8[::1]({IN_1D}, {IN_1D}, {IN_1D}, f8[::1], f8, f8, b1, b1)")
def _damping(grapple_pos, tip, quat, axis, rest0, rest1, has_rest, fused):
    """`WorkCycle._swing_damping`'s tip velocity: ω (`_swing_rate`) times the grapple's
    level offset from the tip, less the rest offset (``rest0`` along, ``rest1`` across
    the grip axis) when ``has_rest``; z 0."""
    g0, g1, g2 = grapple_pos[0] - tip[0], grapple_pos[1] - tip[1], grapple_pos[2] - tip[2]
    k = _swing_rate(fused, g0, g1, g2)
    if has_rest:
        u0, u1, n0, n1 = _level_heading(fused, quat, axis)
        g0 = g0 - (rest0 * u0 + rest1 * n0)
        g1 = g1 - (rest0 * u1 + rest1 * n1)
    out = np.empty(3)
    out[0], out[1], out[2] = k * g0, k * g1, 0.0
    return out
