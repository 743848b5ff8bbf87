"""The simulated operator's plan of the pick-and-place cycle in tip space (`PickAndPlace`)
and the geometry only that plan needs. It implements `atvs_study.operators.task_model.TaskModel`;
which logs lie in the target is `atvs_study.delivery.placed`, the trial's own rule.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from atvs_study.control.trajectory import vnorm  # np.linalg.norm's floats, cheaper
from atvs_study.delivery import TargetBox, placed
from atvs_study.goal import TaskGoal
from atvs_study.operators.motor import OperatorParams
from atvs_study.operators.sticks import TipStickLayout
from atvs_study.operators.task_model import (
    Decision,
    Percept,
    closing_rate,
    drive_toward,
    line_angle,
    norm3,
    quat_x,
)
from atvs_study.tasks.placement import place_spot
from sims.base import Observation, Scene
from sims.jit import IN_1D, IN_2D, kernel

_SEGMENT_SAMPLES = np.linspace(0.0, 1.0, 16)  # where the straight way is checked


def _segment_blocked(
    p0: np.ndarray,
    p1: np.ndarray,
    centers: np.ndarray,
    halves: np.ndarray,
    horizontal: float,
    vertical: float,
) -> bool:
    """Whether the straight way from ``p0`` to ``p1`` passes within the margins of a box
    (``centers``/``halves``: (n, 3) arrays of the boxes).

    The horizontal margin covers the open claws' reach, the vertical one the load below.
    A box whose margins already hold ``p1`` is where the move ends (a support under the
    target, e.g. the forwarder's frame under its bunk): going there is not blocked by it.
    Checked at 16 points of the way (`_way_blocked`, compiled: it runs at most looks,
    where its numpy on a 16 × boxes × 3 block was a fifth of a look's cost).
    """
    if not len(centers):
        return False
    return _way_blocked(p0, p1, centers, halves, horizontal, vertical, _SEGMENT_SAMPLES)


@kernel(f"b1({IN_1D}, {IN_1D}, {IN_2D}, {IN_2D}, f8, f8, {IN_1D})")
def _way_blocked(p0, p1, centers, halves, horizontal, vertical, samples):
    """`_segment_blocked` at the fractions ``samples`` of the way: the first sample inside
    a box's margins (|point − centre| ≤ half + margin on every axis) of a box that does
    not hold ``p1``; each point p0 + s·(p1 − p0) as numpy forms it."""
    dx, dy, dz = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    for m in range(centers.shape[0]):
        cx, cy, cz = centers[m, 0], centers[m, 1], centers[m, 2]
        px, py, pz = halves[m, 0] + horizontal, halves[m, 1] + horizontal, halves[m, 2] + vertical
        if not (abs(p1[0] - cx) > px or abs(p1[1] - cy) > py or abs(p1[2] - cz) > pz):
            continue  # the move ends within this box's margins
        for i in range(samples.shape[0]):
            s = samples[i]
            if (
                abs(p0[0] + s * dx - cx) <= px
                and abs(p0[1] + s * dy - cy) <= py
                and abs(p0[2] + s * dz - cz) <= pz
            ):
                return True
    return False


_NONE: frozenset[str] = frozenset()
_OPEN = frozenset({"grip_open"})
_CLOSE = frozenset({"grip_close"})


class Phase(StrEnum):
    APPROACH = "approach"  # above the chosen log
    DESCEND = "descend"  # down onto it
    GRIP = "grip"  # close the claws
    LIFT = "lift"  # up to carrying height
    TRANSPORT = "transport"  # over the target region
    LOWER = "lower"  # down onto the support or the pile
    RELEASE = "release"  # open the claws
    RETREAT = "retreat"  # back up
    DONE = "done"


@dataclass(frozen=True, kw_only=True)
class PickAndPlaceConfig:
    """Geometry of the operator's plan (m, rad, s): clearances, tolerances, stall sensing."""

    approach_clearance: float = 0.6  # grapple above the log before going down
    carry_clearance: float = 0.5  # grapple above the highest obstacle while carrying
    tolerance_xy: float = 0.06  # horizontal precision needed over a log / the target
    tolerance_z: float = 0.1
    align_tolerance: float = math.radians(5.0)
    settle_speed: float = 0.15  # tip speed below which a position counts as reached
    stall_speed: float = 0.02  # grapple or claw speed below which it "has stopped"
    stall_hold: float = 0.35  # how long it must have stopped
    min_press: float = 0.4  # shortest time the claws are worked before judging them
    min_down_speed: float = 0.1  # keep pressing down gently near a support
    release_timeout: float = 4.0  # give up waiting for the claws to open
    open_enough: float = 0.8  # claws this far open have let go of the log
    grapple_half_width: float = 0.8  # open claws' horizontal reach from the grapple centre
    claw_reach: float = 0.35  # how far the open claw tips hang below the grapple centre
    drop_time: float = 0.3  # a held log must be gone this long to count as dropped
    drag_fraction: float = 0.25  # claws moving slower than this share of full speed drag
    calm_swing: float = math.radians(8.0)  # load swing small enough to lower it


class PickAndPlace:
    """Target points in tip space: above log, down, grip, up, over target, down, release.

    The grapple's height and the tip's horizontal position are controlled (the grapple
    hangs under the tip). Which log: the one nearest the tip not yet delivered (the top
    of a pile; the same rule as the automated task's). Getting onto a support or a log
    is sensed as the grapple stopping while pushed down; a closed grip as the claws
    stopping while closed on, or the log held.
    While carrying and lowering, the rotator turns the log along the target region's
    long horizontal axis (between the loader's poles, along the forwarder's bunk).
    A log out of ``view.held`` for less than ``drop_time`` is still held (contacts
    flicker while the claws squeeze it).
    """

    def __init__(
        self,
        scene: Scene,
        goal: TaskGoal,
        params: OperatorParams,
        layout: TipStickLayout,
        config: PickAndPlaceConfig | None = None,
    ) -> None:
        self.scene = scene
        self.goal = goal
        self.params = params
        self.layout = layout
        self.config = config or PickAndPlaceConfig()
        self.source = scene.region(goal.source)
        self.target = scene.region(goal.target)
        tops = [b.center[2] + b.half_size[2] for b in (*scene.obstacles, *scene.regions)]
        self._obstacle_top = max(tops) if tops else 0.0
        # static geometry as arrays, once: obstacle boxes, target box, axes
        self._box_c = np.array([b.center for b in scene.obstacles], dtype=float).reshape(-1, 3)
        self._box_h = np.array([b.half_size for b in scene.obstacles], dtype=float).reshape(-1, 3)
        self._t_center = np.asarray(self.target.center, dtype=float)
        self._t_half = np.asarray(self.target.half_size, dtype=float)
        self._t_floor = float(self._t_center[2] - self._t_half[2])
        self._target_box = TargetBox.of(self.target)
        ra = np.asarray(layout.rotator_axis, dtype=float)
        self._rot_axis = tuple(float(x) for x in ra / np.linalg.norm(ra))
        self._t_axis = (1.0, 0.0, 0.0) if self._t_half[0] >= self._t_half[1] else (0.0, 1.0, 0.0)
        self._zero3 = np.zeros(3)
        self._unheld = 0.0  # how long the chosen log has been out of view.held
        self._closing = 0.0  # closing rate of the last `_go` command (`Decision.closing`)
        self._free_xy = False  # the last decision held the horizontal to rise first
        self._place_cache: dict[int, np.ndarray] = {}
        self._held_for = 0.0  # how long it has been held while gripping
        self._opened_for = 0.0  # how long the claws have been seen opening (releasing)
        self.phase = Phase.APPROACH
        self.log: int | None = None
        self._since = 0.0  # time in the current phase
        self._stopped = 0.0  # how long the grapple (or claw) has been still
        self._grip_z = 0.0  # grapple height where the claws closed
        self._moved = False  # the grapple/claw has moved in this phase
        self.delivered: set[int] = set()
        # what each phase after APPROACH does with the chosen log (`decide`)
        self._phases: dict[Phase, Callable[[Percept, int], Decision]] = {
            Phase.DESCEND: self._descend,
            Phase.GRIP: self._grip,
            Phase.LIFT: self._lift,
            Phase.TRANSPORT: self._transport,
            Phase.LOWER: self._lower,
            Phase.RELEASE: self._release,
            Phase.RETREAT: self._retreat,
        }

    # -- helpers -----------------------------------------------------------------------
    def _radius(self, i: int | None) -> float:
        r = self.scene.log_radius
        return float(r[i]) if i is not None and i < len(r) else 0.1

    def _carry_z(self, view: Observation) -> float:
        hang = float(view.tip[2] - view.grapple_pos[2])
        ws = self.scene.workspace
        top = ws.center[2] + ws.half_size[2] - hang - 0.05
        c = self.config
        # the open claws' tips, or the held log's underside (grapple centre on its axis,
        # with room for some tilt), clear of the highest obstacle by carry_clearance
        below = max(c.claw_reach, 2 * self._radius(self.log))
        return min(self._obstacle_top + c.carry_clearance + below, top)

    def _in_target(self, view: Observation) -> set[int]:
        # the trial's rule (`atvs_study.delivery`): a log left on a pole top just above
        # the store is not in it, and is fetched again
        return set(placed(view.log_pos, view.held, self._target_box))

    def _place_xy(self, i: int | None, view: Observation) -> np.ndarray:
        """Where to set log ``i`` down in the target (x, y), as the automation does
        (`atvs_study.tasks.placement.place_spot`: its ends the clearance of a log swinging
        on the grapple from the front gate). Computed once per log."""
        key = -1 if i is None else i
        cached = self._place_cache.get(key)
        if cached is None:
            lengths = self.scene.log_length
            half_len = 0.5 * lengths[key] if 0 <= key < len(lengths) else 0.0
            hang = float(np.linalg.norm(view.tip - view.grapple_pos))
            cached = place_spot(self.target, self.scene.obstacles, half_len, self._radius(i), hang)
            self._place_cache[key] = cached
        return cached

    def _calm(self, view: Observation) -> bool:
        """The load hangs within ``calm_swing`` of plumb under the tip."""
        hx, hy, hz = (view.tip - view.grapple_pos).tolist()
        return hz > 0 and math.hypot(hx, hy) <= math.tan(self.config.calm_swing) * hz

    def _holding(self, view: Observation, p: Percept) -> bool:
        """The chosen log is held, or was within the last ``drop_time``."""
        if self.log in view.held:
            self._unheld = 0.0
            return True
        self._unheld += p.dt
        return self._unheld < self.config.drop_time

    def _choose_log(self, view: Observation, done: set[int] | None = None) -> int | None:
        done = self._in_target(view) if done is None else done
        candidates = [i for i in range(len(view.log_pos)) if i not in done]
        if not candidates:
            return None
        g = view.grapple_pos
        # a log right under a lowered grapple is the one being taken (maybe by the automation)
        near = [
            i
            for i in candidates
            if vnorm(view.log_pos[i, :2] - g[:2]) < 0.25
            and 0 <= g[2] - view.log_pos[i, 2] < self.config.approach_clearance + 0.2
        ]
        if near:
            return min(near, key=lambda i: vnorm(view.log_pos[i] - g))
        # the log nearest the tip, as the automated task chooses (its path and guidance
        # then lead to the log the operator is going for); on a pile that is the top one
        d = np.linalg.norm(view.log_pos[candidates] - view.tip, axis=1)
        return candidates[int(np.argmin(d))]

    def _go(self, p: Percept, target_xy: np.ndarray, target_z: float, **kw: float) -> np.ndarray:
        """Tip velocity to bring the tip over ``target_xy`` and the grapple to ``target_z``;
        rise first when the straight way would run the load through an obstacle."""
        view = p.view
        # where the crane will be when this command takes effect (the operator's lead)
        ahead = self.params.prediction * (self.params.delay + self.params.lag)
        tip = view.tip + ahead * p.tip_vel
        gz = view.grapple_pos[2] + ahead * p.grapple_vel[2]
        frame = self._slew_frame(tip, target_xy)
        if frame is None:
            ex, ey = float(target_xy[0] - tip[0]), float(target_xy[1] - tip[1])
        else:
            ex, ey = frame[0], frame[1]  # radial gap, arc to swing through (m)
        error = np.array([ex, ey, target_z - gz])
        goal_point = np.array([target_xy[0], target_xy[1], target_z])
        c = self.config
        horizontal_far = math.hypot(ex, ey) > c.tolerance_xy
        if horizontal_far and _segment_blocked(
            view.grapple_pos,
            goal_point,
            self._box_c,
            self._box_h,
            c.grapple_half_width,
            c.claw_reach + 2 * self._radius(self.log),
        ):
            # the way is blocked: up to carrying height first, then across at that height
            carry = self._carry_z(view)
            if view.grapple_pos[2] < carry - self.config.tolerance_z:
                error[:2] = 0.0
                self._free_xy = True
            error[2] = carry - view.grapple_pos[2]
        if frame is None:
            v = drive_toward(error, self.params, self.layout, **kw)
            self._closing = self._closing_of(v, **kw)
            return v
        # swing in stick terms: the arc is scaled to the tip speed a full swing gives, so
        # the preferred speed caps radial, vertical and slewing moves alike
        _, _, ux, uy, r = frame
        rate = self.layout.slew_rate
        scale = self.layout.tip_speed / (rate * r) if rate > 0 else 1.0
        error[1] *= scale
        v = drive_toward(error, self.params, self.layout, **kw)
        self._closing = self._closing_of(v, **kw)
        v_r, v_t = float(v[0]), float(v[1]) / scale
        return np.array([v_r * ux - v_t * uy, v_r * uy + v_t * ux, float(v[2])])

    def _closing_of(self, v: np.ndarray, min_speed: float = 0.0) -> float:
        """The closing rate of a `drive_toward` command (`closing_rate`); 0 while it keeps
        pressing down at ``min_speed`` (a push held on purpose)."""
        if min_speed > 0 and float(v[2]) <= -min_speed + 1e-12:
            return 0.0
        return closing_rate(v, self.params, self.layout)

    def _slew_frame(
        self, tip: np.ndarray, target_xy: np.ndarray
    ) -> tuple[float, float, float, float, float] | None:
        """For a slewing crane (``layout.slew_center``): (radial gap, arc to swing through,
        radial unit x, y, radius) from the tip to ``target_xy``; None for a gantry.

        Its operator thinks in slew and reach, not in straight lines: driven this way the
        tip follows an arc around the column instead of cutting across it (where the
        crane cannot reach and the load would hit the machine).
        """
        centre = self.layout.slew_center
        if centre is None:
            return None
        rx, ry = float(tip[0]) - centre[0], float(tip[1]) - centre[1]
        r = math.hypot(rx, ry)
        tx, ty = float(target_xy[0]) - centre[0], float(target_xy[1]) - centre[1]
        rt = math.hypot(tx, ty)
        if r < 0.3 or rt < 0.3:
            return None  # at the column: no meaningful slew direction
        swing = math.atan2(rx * ty - ry * tx, rx * tx + ry * ty)  # angle to slew through
        return rt - r, 0.5 * (r + rt) * swing, rx / r, ry / r, r

    def _rotate_to(self, view: Observation, i: int) -> float:
        """Rotator rate turning the open grapple's jaws along log ``i``."""
        err = line_angle(quat_x(view.grapple_quat), quat_x(view.log_quat[i]), self._rot_axis)
        return self._rotator_rate(err)

    def _rotate_along_target(self, view: Observation) -> float:
        """Rotator rate turning the held log along the target region's long axis."""
        q = view.log_quat[self.log] if self.log is not None else view.grapple_quat
        return self._rotator_rate(line_angle(quat_x(q), self._t_axis, self._rot_axis))

    def _rotator_rate(self, err: float) -> float:
        cap = self.params.speed * self.layout.rotator_speed
        return min(max(self.params.gain * err, -cap), cap)

    def _claws_slow(self, rate: float, worked: float) -> bool:
        """The claws, worked for ``worked`` s (more than ``min_press``), move in the
        pressed direction (``rate``: opening per second, signed toward it) slower than
        ``drag_fraction`` of their full rate: something under the grapple holds them."""
        c = self.config
        return worked > c.min_press and rate < c.drag_fraction * self.layout.claw_rate

    def _ease_up(self, on: bool) -> np.ndarray:
        """The tip command that eases the grapple up gently (``on``), else holds it."""
        return np.array([0.0, 0.0, self.config.min_down_speed]) if on else self._zero3

    def _enter(self, phase: Phase) -> None:
        self.phase = phase
        self._since = 0.0
        self._stopped = 0.0
        self._moved = False
        self._held_for = 0.0
        self._unheld = 0.0
        self._opened_for = 0.0

    def _stopped_for(self, speed: float, p: Percept) -> bool:
        """Whether what this phase moves (grapple or claws) has moved and then stopped:
        something was reached. Before it has moved, standing still means nothing."""
        c = self.config
        if abs(speed) >= 3 * c.stall_speed:
            self._moved = True
        self._stopped = self._stopped + p.dt if abs(speed) < c.stall_speed else 0.0
        return self._moved and self._since > c.min_press and self._stopped >= c.stall_hold

    # -- the decision ------------------------------------------------------------------
    def decide(self, p: Percept) -> Decision:
        self._closing = 0.0  # set by `_go` when the decision drives toward a point
        self._free_xy = False  # set by `_go` when it holds the horizontal to rise first
        d = self._decide(p)
        if self._closing > 0 or self._free_xy:
            # built at once rather than by `dataclasses.replace` (its field walk cost
            # more than the decision it copies, at most looks)
            return Decision(
                v_tip=d.v_tip,
                rotate=d.rotate,
                buttons=d.buttons,
                phase=d.phase,
                moving=d.moving,
                closing=self._closing if self._closing > 0 else d.closing,
                free_xy=True if self._free_xy else d.free_xy,
            )
        return d

    def _decide(self, p: Percept) -> Decision:
        self._since += p.dt
        self.delivered = self._in_target(p.view)
        # finished once enough logs lie in the target and the grapple has let go and risen
        if self.phase is Phase.APPROACH and len(self.delivered) >= self.goal.logs:
            self._enter(Phase.DONE)
        if self.phase is Phase.DONE:
            return Decision.idle(self.phase)
        if self.phase is Phase.APPROACH:
            return self._approach(p)
        assert self.log is not None  # chosen in APPROACH, kept until the next APPROACH
        return self._phases[self.phase](p, self.log)

    def _approach(self, p: Percept) -> Decision:
        view, c = p.view, self.config
        self.log = self._choose_log(view, self.delivered)
        if self.log is None:
            self._enter(Phase.DONE)
            return Decision.idle(self.phase)
        lp = view.log_pos[self.log]
        v = self._go(p, lp[:2], float(lp[2]) + c.approach_clearance)
        rot = self._rotate_to(view, self.log)
        buttons = _OPEN if view.claw_opening < 0.6 else _NONE
        e = lp[:2] - view.tip[:2]
        dz = abs(float(lp[2]) + c.approach_clearance - view.grapple_pos[2])
        aligned = abs(rot) <= self.params.gain * c.align_tolerance
        over_log = vnorm(e) < c.tolerance_xy and aligned and not buttons
        settled = dz < c.tolerance_z and vnorm(p.tip_vel) < c.settle_speed
        # already below the approach height over the log (an automation went straight
        # down): the descent has begun, whoever started it
        below = view.grapple_pos[2] < float(lp[2]) + c.approach_clearance - c.tolerance_z
        if over_log and (settled or below):
            self._enter(Phase.DESCEND)
        return Decision(v_tip=v, rotate=rot, buttons=buttons, phase=self.phase, moving=True)

    def _descend(self, p: Percept, log: int) -> Decision:
        view, c = p.view, self.config
        lp = view.log_pos[log]
        v = self._go(p, lp[:2], float(lp[2]), min_speed=c.min_down_speed)
        rot = self._rotate_to(view, log)
        if abs(view.grapple_pos[2] - lp[2]) < 0.03 or self._stopped_for(p.grapple_vel[2], p):
            self._enter(Phase.GRIP)
        return Decision(v_tip=v, rotate=rot, phase=self.phase, moving=True)

    def _grip(self, p: Percept, log: int) -> Decision:
        view, c = p.view, self.config
        if log in view.held:
            self._held_for += p.dt
        elif not self._holding(view, p):
            self._held_for = 0.0
        held = self._since > c.min_press and self._held_for >= c.stall_hold
        if view.claw_opening < 0.01 or self._stopped_for(p.claw_rate, p) or held:
            self._grip_z = float(view.grapple_pos[2])
            self._enter(Phase.LIFT)
            return Decision(v_tip=self._zero3, buttons=_CLOSE, phase=self.phase)
        # claws closing far slower than they can: their tips drag along the support
        # under the log (the grapple sits too low), so ease the grapple up a little (a
        # claw that has stopped here has closed on the log: that is judged above)
        moving = abs(p.claw_rate) >= c.stall_speed
        dragging = moving and self._claws_slow(-p.claw_rate, self._since)
        return Decision(v_tip=self._ease_up(dragging), buttons=_CLOSE, phase=self.phase)

    def _lift(self, p: Percept, log: int) -> Decision:
        view, c = p.view, self.config
        carry = self._carry_z(view)
        v = self._go(p, view.tip[:2].copy(), carry)
        lifted = view.grapple_pos[2] - self._grip_z > 0.3
        # high enough, or already carried across (an automation chose a lower height)
        across = lifted and vnorm(p.tip_vel[:2]) > c.settle_speed
        if lifted and not self._holding(view, p):
            self._enter(Phase.APPROACH)  # missed it: open and try again
        elif abs(carry - view.grapple_pos[2]) < c.tolerance_z or across:
            self._enter(Phase.TRANSPORT)
        return Decision(v_tip=v, buttons=_CLOSE, phase=self.phase, moving=True)

    def _transport(self, p: Percept, log: int) -> Decision:
        view, c = p.view, self.config
        t_center = self._place_xy(log, view)
        v = self._go(p, t_center[:2], self._carry_z(view))
        rot = self._rotate_along_target(view)
        tip, half, centre = view.tip, self._t_half, self._t_center
        if not self._holding(view, p):
            self._enter(Phase.APPROACH)  # dropped on the way
        elif (
            math.hypot(t_center[0] - tip[0], t_center[1] - tip[1]) < c.tolerance_xy + 0.04
            and norm3(p.tip_vel) < c.settle_speed
            and self._calm(view)  # wait for the load to stop swinging (§7.2.2)
        ) or (
            # already going down over the target (an automation placing the load)
            abs(tip[0] - centre[0]) <= half[0]
            and abs(tip[1] - centre[1]) <= half[1]
            and p.grapple_vel[2] < -c.settle_speed
            and self._calm(view)
        ):
            self._enter(Phase.LOWER)
        return Decision(v_tip=v, rotate=rot, buttons=_CLOSE, phase=self.phase, moving=True)

    def _lower(self, p: Percept, log: int) -> Decision:
        view, c = p.view, self.config
        t_center = self._place_xy(log, view)
        v = self._go(p, t_center[:2], self._t_floor + self._radius(log), min_speed=c.min_down_speed)
        rot = self._rotate_along_target(view)
        if self._stopped_for(p.grapple_vel[2], p):
            self._enter(Phase.RELEASE)
        return Decision(v_tip=v, rotate=rot, buttons=_CLOSE, phase=self.phase, moving=True)

    def _release(self, p: Percept, log: int) -> Decision:
        # wait until the claws are well open
        c = self.config
        if p.view.claw_opening > c.open_enough or self._since > c.release_timeout:
            self._enter(Phase.RETREAT)
            return Decision(v_tip=self._zero3, buttons=_OPEN, phase=self.phase)
        # Claws opening far slower than they can are pinned: closed past each other under
        # the log, their tips swing down as they open, onto the support the grapple was
        # just set on, while the crane holds the grapple down. A person feels the grapple
        # not letting go and lifts the boom tip a little while opening, until the claws
        # swing free (docs/operator-model.md, "Releasing a log low in the claws"). Judged
        # from when they are seen to open at all: before that the press has not taken
        # effect yet (the reaction, the valve's dead time, the operator's own delay).
        if self._opened_for > 0 or p.claw_rate >= c.stall_speed:
            self._opened_for += p.dt
        pinned = self._claws_slow(p.claw_rate, self._opened_for)
        return Decision(v_tip=self._ease_up(pinned), buttons=_OPEN, phase=self.phase)

    def _retreat(self, p: Percept, log: int) -> Decision:
        # clear the pile before the next log
        view, c = p.view, self.config
        carry = self._carry_z(view)
        v = self._go(p, view.tip[:2].copy(), carry)
        clear = view.grapple_pos[2] > self._obstacle_top + c.claw_reach  # above every pile
        if abs(carry - view.grapple_pos[2]) < 2 * c.tolerance_z or clear:
            self._enter(Phase.APPROACH)
        # claws the release gave up on are still opening: it keeps the button held until
        # they are well open. Let go at the timeout, they stopped a third open and the log
        # they still held rose with the grapple, 2 m, to drop from there once the next
        # approach opened them (issue 15)
        buttons = _OPEN if view.claw_opening < c.open_enough else _NONE
        return Decision(v_tip=v, buttons=buttons, phase=self.phase, moving=True)
