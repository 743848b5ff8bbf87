"""A simulated operator: a person at the sticks, not a perfect controller.

Data flow per control step (``act``); the percept, the decision and the submovement are
revised every ``decision_interval`` (50 ms), the hand runs at every step::

    view ──► perception buffer ──(delay τ)──► percept (delayed view + velocities)
                                                 │
                      task model (pick and place, in tip space) ──► Decision
                                                 │        v_tip, rotator rate, buttons
              role: drive | share | supervise (hazard → intervene after a choice RT)
              share: command (1 − reliance)·(intended − automation's tip velocity),
                     the automation's part judged as seen − own (efference copy of
                     what the mode's input law makes of its command)
                                                 │
           tip_axes(layout, v_tip, rate)  ◄── the ONE tip-space → stick conversion
                                                 │ desired stick (+ compliance × felt cue)
          intermittent correction: a new submovement only after the refractory
          interval and when the desired stick differs from what the current one
          predicts by more than a dead zone; its amplitude carries signal-dependent
          noise (SD ∝ amplitude)
                                                 │ system-matched hold: the plan shrinks
                                                 │ as e^(−closing·t), as the operator's
                                                 │ model of its own loop expects
                                                 │ (Decision.closing; 0: held)
          neuromuscular lag (first order, T_N) + tremor (SD ∝ signal)
                                                 │
          compliant hand: stick = hand + guidance force / hand stiffness ──► OperatorInput
    buttons: a wanted button is pressed one reaction time (ex-Gaussian) after it is seen

The parameters (τ, T_N, noise, refractory interval, …) and the published sources of their
default ranges are documented in `atvs_study.operators.motor`; the stick conversion is in
`atvs_study.operators.sticks`, the task model in `atvs_study.operators.task_model` and its
pick-and-place plan in `atvs_study.operators.pick_and_place`.

Behaviour per mode, as the mode's `ModeBrief` says (the registry declares the role per
mode, `OperatorRole`): a driving operator (``manual``, ``guidance``) does the whole
pick-and-place cycle itself; in ``guidance`` the mode's force acts through the compliant
hand and, as far as the person's ``compliance`` goes, into the stick it means to hold,
so its own plan and the cue can disagree. A supervising one (``autonomous``) keeps its
hands off the sticks, presses ``start`` to hand the task to the automation, works the
grapple where the mode leaves that to it, and intervenes on a predicted collision (the
load extrapolated along its motion, but not down through the floor of the support it is
being set onto), a large swing or a stalled automation. A sharing one (``blending``, ``trajectory``,
``replanning``) does all a supervisor does and, between interventions, co-drives: it
keeps deciding from its own pick-and-place plan, judges what the automation is doing as
the tip velocity it sees minus the one it believes its own held stick gives (an
efference copy, matched in time to the view and smoothed like it), and commands
``(1 − reliance)·(intended − automation's)``. Its own part is what the mode's input law
(`InputLaw`, from the registry through the brief) makes of its command: all of it where
the stick adds a velocity (blending); only its part along the automation's motion where
the automation's tracker takes a push across its path back (trajectory: a held push
there buys an offset, so the tip's motion across the path is the automation's pull-back
of it, which the operator does not count as its own); none where the stick re-plans
the path (replanning: the tip moves only as the automation follows its plan). Judging
its own push in those two modes as a velocity made it see the automation pull against
it, and push on to the stick's limit. So it eases off where the crane already
goes its way, pushes where it disagrees (harder, the longer the automation's part stays
short of its intent, because a push the mode does not add one to one leaves the gap
open), and lets go when its intent is met or the leg it took over is done. When the two
keep pushing against each other, so that the crane hunts in place (it moves but nets
little: `STALEMATE_WINDOW`, `STALEMATE_RATIO`), it gives way: hands off the motion
until its plan moves on, so the automation finishes the leg its own way (a stall rule
that judged speed alone never saw this: the crane hunted at ≈ 0.13 m/s). Its
co-driving command is held between looks (the automation's part of the motion is not
in its model of its own loop). At reliance 1 it is the supervisor; nothing in it knows
which mode it is in or how the mode combines the inputs. The release it does as a
driver does, whatever its reliance (`SimulatedOperator._supervise`): the automation
waits at the leg's end for the claws, and the ease-up that frees pinned claws is its own.

Randomness: every draw comes from the ``numpy.random.Generator`` the caller passes in,
so a seeded generator gives identical input sequences.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from atvs_study.goal import TaskGoal
from atvs_study.operators import hand as _hand
from atvs_study.operators.base import BUTTONS, N_AXES, Operator, OperatorInput
from atvs_study.operators.brief import InputLaw, ModeBrief, OperatorRole
from atvs_study.operators.motor import (
    OperatorParams,
    choice_reaction_time,
    reaction_time,
    submovement,
)
from atvs_study.operators.pick_and_place import PickAndPlace
from atvs_study.operators.sticks import GUIDE_AXES, TipStickLayout, tip_axes
from atvs_study.operators.task_model import Decision, Percept, TaskModel, norm3, quat_x
from sims.base import Box, Observation, Scene, System
from sims.jit import IN_2D, kernel

_BUTTON_INDEX = {name: i for i, name in enumerate(BUTTONS)}
_GUIDE_AXES = np.ascontiguousarray(GUIDE_AXES, dtype=np.int64)  # `hand_step`'s argument


# A crane moving slower than this (m/s), as judged over MOTION_SMOOTHING (s), stands still.
STILL_SPEED = 0.02
MOTION_SMOOTHING = 0.25
# A co-driver judges progress over STALEMATE_WINDOW × its stall_time: when the tip has
# moved (more than STILL_SPEED on average) but its net displacement is below
# STALEMATE_RATIO of the way it travelled, operator and automation are pushing against
# each other and the crane hunts in place. Both numbers are assumptions (no published
# value for how long a person co-driving with an automation tolerates a stalemate is
# known to us): twice the patience it has with an automation that stands still, and a
# quarter, which a straight or curved move (ratio near 1) never reaches but hunting about
# one spot (ratio near 0) does.
STALEMATE_WINDOW = 2.0
STALEMATE_RATIO = 0.25


@dataclass(frozen=True, kw_only=True)
class Hazard:
    kind: str  # "collision", "swing" or "stall"
    detail: str = ""


@dataclass(kw_only=True)
class _Buttons:
    """Buttons the operator wants, with the reaction time between seeing and pressing."""

    due: dict[str, float] = field(default_factory=dict)  # wanted, pressed at this time
    pulses: dict[str, tuple[float, float]] = field(default_factory=dict)  # (from, to)


@kernel(f"i8({IN_2D}, {IN_2D}, {IN_2D}, {IN_2D})")
def _first_entered(points, moved, centers, halves):
    """The box (index into ``centers``/``halves``) the first of ``points`` to enter one
    enters on its way to ``moved``: within the box's half sizes + 5 cm there, not within
    them now (every axis); −1 when none does. Points in order, then boxes: the order
    numpy's first True of the (points, boxes) table found it in. Compiled: a supervising
    or sharing operator checks it at every look, where its dozen numpy calls on a few
    points and boxes were the largest part of the look after the plan."""
    for i in range(points.shape[0]):
        for m in range(centers.shape[0]):
            soon = True
            now = True
            for a in range(3):
                if not abs(moved[i, a] - centers[m, a]) <= halves[m, a] + 0.05:
                    soon = False
                if not abs(points[i, a] - centers[m, a]) <= halves[m, a]:
                    now = False
            if soon and not now:
                return m
    return -1


class SimulatedOperator(Operator):
    """A person behind the `Operator` interface (see the module docstring for the model).

    ``onsets`` lists the times of submovement onsets and ``interventions`` the
    (time, hazard) pairs at which a supervising operator took the sticks — for tests
    and for the dry-run's diagnostics.
    """

    def __init__(
        self,
        task: TaskModel,
        params: OperatorParams,
        layout: TipStickLayout,
        rng: np.random.Generator,
        *,
        brief: ModeBrief | None = None,
        scene: Scene | None = None,
        support: Box | None = None,
    ) -> None:
        self.task = task
        self.params = params
        self.layout = layout
        self.rng = rng
        # without a brief: a driving operator who works the grapple (tests, tools)
        self.role = brief.role if brief is not None else OperatorRole.DRIVE
        self.manual_grip = brief.works_grapple if brief is not None else True
        self.chain = brief.chains_legs if brief is not None else True
        # what its stick does to the motion while the automation drives (its own part)
        self.input_law = brief.input_law if brief is not None else InputLaw.VELOCITY
        # a supervisor or a sharer hands the task to the automation with the start button
        self.press_start = self.role is not OperatorRole.DRIVE
        # the part of the gap between intent and the automation's motion it makes up
        self.share = 1.0 - params.reliance if self.role is OperatorRole.SHARE else 0.0
        # the intended tip velocity and its closing rate at each submovement onset
        self._own: deque[tuple[float, np.ndarray, float]] = deque([(-math.inf, np.zeros(3), 0.0)])
        self._seen_own = np.zeros(3)  # own tip velocity as believed, smoothed like the view
        self.scene = scene
        self._views: deque[Observation] = deque()
        self._last_percept: Observation | None = None
        self._t_prev: float | None = None
        self._plan = np.zeros(N_AXES)  # the current submovement's stick target
        self._plan0 = self._plan  # ... as planned at its onset
        self._closing = 0.0  # 1/s, the submovement's expected shrinking (system-matched hold)
        self._hand = np.zeros(N_AXES)  # after the neuromuscular lag
        self._last_onset = -math.inf
        self._buttons = _Buttons()
        self._hazard_seen: float | None = None  # when the current hazard was first seen
        self._hazard_clear = 0.0  # how long no hazard has been seen while intervening
        self._intervening: Hazard | None = None
        self._still = 0.0  # how long the crane has stood still in a moving phase
        self._seen_vel = np.zeros(3)  # tip velocity as the eye judges it (MOTION_SMOOTHING)
        # (time, tip, way travelled so far) of the recent looks, for a co-driver's stalemate
        self._track: deque[tuple[float, np.ndarray, float]] = deque()
        self._travelled = 0.0
        self._yield_phase = ""  # the plan's phase when the co-driver gave way
        self._phase = ""
        self._started = False
        self._next_decision = -math.inf  # when the view is next taken in
        self._wanted: frozenset[str] = frozenset()  # the buttons of the last decision
        self.onsets: list[float] = []
        self.interventions: list[tuple[float, Hazard]] = []
        # static things, once: obstacle boxes, log lengths, indices, the lag factor
        boxes = scene.obstacles if scene is not None else ()
        self._box_c = np.array([b.center for b in boxes], dtype=float).reshape(-1, 3)
        self._box_h = np.array([b.half_size for b in boxes], dtype=float).reshape(-1, 3)
        self._box_names = tuple(b.name for b in boxes)
        self._log_length = tuple(scene.log_length) if scene is not None else ()
        self._log_radius = tuple(scene.log_radius) if scene is not None else ()
        # the region loads are set down into (the goal's target): its floor takes a load
        # lowered over it, which the collision watch knows (`_collision_ahead`)
        self._support = support
        if support is not None:  # as floats, once: (centre x, y, half x, y), floor height
            centre = np.asarray(support.center, float)
            half = np.asarray(support.half_size, float)
            self._support_xy = (*centre[:2].tolist(), *half[:2].tolist())
            self._support_floor = float(centre[2] - half[2])
        self._dt_alpha = (-1.0, 0.0)  # (dt, 1 − e^(−dt/T_N)) of the last step
        self._no_buttons = np.zeros(len(BUTTONS), dtype=bool)
        # `_press`'s buttons once every wanted one is held: (wanted, since when, held)
        self._held_wanted: frozenset[str] | None = None
        self._held_from = math.inf
        self._held = self._no_buttons

    @property
    def intervening(self) -> Hazard | None:
        """The hazard a supervising or sharing operator is acting on now, or None."""
        return self._intervening

    # -- perception ---------------------------------------------------------------------
    def _perceive(self, t: float) -> Percept | None:
        """The newest view at least ``delay`` old, with speeds from the one before it."""
        views = self._views
        horizon = t - self.params.delay + 1e-9
        while len(views) >= 2 and views[1].t <= horizon:
            views.popleft()
        if not views or views[0].t > horizon:
            return None
        view = views[0]
        prev = self._last_percept
        self._last_percept = view
        if prev is None or view.t <= prev.t:
            z = np.zeros(3)
            return Percept(view, z, z, 0.0, 0.0 if prev is None else view.t - prev.t)
        dt = view.t - prev.t
        return Percept(
            view,
            (view.tip - prev.tip) / dt,
            (view.grapple_pos - prev.grapple_pos) / dt,
            (view.claw_opening - prev.claw_opening) / dt,
            dt,
        )

    # -- supervision --------------------------------------------------------------------
    def _hazard(self, p: Percept, d: Decision) -> Hazard | None:
        view, prm = p.view, self.params
        hx, hy, hz = (view.tip - view.grapple_pos).tolist()
        if hx * hx + hy * hy + hz * hz > 1e-12:
            swing = math.atan2(math.hypot(hx, hy), hz)
            if abs(swing) > prm.swing_limit:
                return Hazard(kind="swing", detail=f"{math.degrees(swing):.0f} deg")
        if self._box_c.shape[0]:
            box = self._collision_ahead(view, p.grapple_vel * prm.anticipation)
            if box is not None:
                return Hazard(kind="collision", detail=box)
        if d.moving and norm3(self._seen_vel) < STILL_SPEED:
            self._still += p.dt
            if self._still >= prm.stall_time:
                return Hazard(kind="stall", detail=d.phase)
        else:
            self._still = 0.0
        if self.share > 0 and d.moving and self._stalemate(p.view.t):
            return Hazard(kind="stalemate", detail=d.phase)
        return None

    def _stalemate(self, now: float) -> bool:
        """The crane has hunted in place for the stalemate window: it moved, but its net
        displacement is a small part of the way it travelled (`STALEMATE_RATIO`)."""
        window = STALEMATE_WINDOW * self.params.stall_time
        track = self._track
        if not track or now - track[0][0] < window - 1e-9:
            return False
        _, tip0, way0 = track[0]
        gross = self._travelled - way0
        if gross <= STILL_SPEED * window:
            return False  # standing still is the stall rule's
        net = norm3(track[-1][1] - tip0)
        return net < STALEMATE_RATIO * gross

    def _no_progress(self, now: float) -> bool:
        """Over the stalemate window the tip has got less than `STILL_SPEED` of net way
        per second: whatever moves it is not getting anywhere (the stall rule's speed,
        judged on the displacement, which a crane hunting in place does not build up)."""
        window = STALEMATE_WINDOW * self.params.stall_time
        track = self._track
        if not track or now - track[0][0] < window - 1e-9:
            return False
        return norm3(track[-1][1] - track[0][1]) < STILL_SPEED * window

    def _collision_ahead(self, view: Observation, ahead: np.ndarray) -> str | None:
        """The first obstacle the grapple or a held log's centre or ends would enter
        within the anticipation time (it is not in it now), or None."""
        rows = [view.grapple_pos]
        lengths = self._log_length
        for i in view.held:
            rows.append(view.log_pos[i])
            if i < len(lengths):
                x, y, z = quat_x(view.log_quat[i])
                half = 0.5 * lengths[i]
                axis = np.array([x * half, y * half, z * half])
                rows += [view.log_pos[i] + axis, view.log_pos[i] - axis]
        points = np.array(rows)
        moved = points + ahead
        floor = self._floor_under(view)
        if floor is not None:
            # a load lowered over the support comes to rest on its floor: it does not go on
            # down through it into what carries it (the forwarder's rear frame under the
            # bunk). Extrapolated straight, a pitched log's low end "entered" the frame, and
            # brake-and-lift, lower again, brake-and-lift held a log above the bunk for 150 s
            moved[:, 2] = np.maximum(moved[:, 2], np.minimum(points[:, 2], floor))
        k = _first_entered(points, moved, self._box_c, self._box_h)
        return None if k < 0 else self._box_names[k]

    def _floor_under(self, view: Observation) -> float | None:
        """The height the held log's axis comes to rest at on the support's floor when the
        log hangs over the support (its centre inside it horizontally), else None."""
        if self._support is None or not view.held:
            return None
        i = min(view.held)
        (cx, cy, hx, hy), floor = self._support_xy, self._support_floor
        x, y = view.log_pos[i, :2].tolist()
        if abs(x - cx) > hx or abs(y - cy) > hy:
            return None
        radius = self._log_radius[i] if i < len(self._log_radius) else 0.0
        return floor + radius

    def _watch(self, p: Percept) -> None:
        """Update the tip velocity as the eye judges it, and the operator's belief of its
        own part in it.

        Motion is judged over a fraction of a second, not from one 10 ms difference: a
        crane at rest vibrates by a few cm/s about where it stands, which would otherwise
        reset the stall clock over and over (seen in a dry run: the automation stopped
        beside a log and nobody took over for 170 s). The own part is the tip velocity
        the operator meant when it started the submovement held one neuromuscular lag
        before the view, smoothed the same way, so that the two are compared at the
        same time."""
        if p.dt <= 0:
            return
        k = 1.0 - math.exp(-p.dt / MOTION_SMOOTHING)
        self._seen_vel += (p.tip_vel - self._seen_vel) * k
        if self.share > 0:
            tip, track = p.view.tip, self._track
            if track:
                self._travelled += norm3(tip - track[-1][1])
            track.append((p.view.t, tip, self._travelled))
            horizon = p.view.t - STALEMATE_WINDOW * self.params.stall_time
            while len(track) >= 2 and track[1][0] <= horizon + 1e-9:
                track.popleft()
        if self.share > 0:
            own, horizon = self._own, p.view.t - self.params.lag
            while len(own) >= 2 and own[1][0] <= horizon:
                own.popleft()
            t0, v0, closing = own[0]
            believed = v0 * math.exp(-closing * (horizon - t0)) if closing > 0 else v0
            self._seen_own += (self._own_part(believed) - self._seen_own) * k

    def _own_part(self, command: np.ndarray) -> np.ndarray:
        """The part of the tip velocity it commands that the operator expects to see as
        its own motion, by the mode's input law (`InputLaw`): all of it where the stick
        adds a velocity; none where it re-plans the path; where the automation tracks its
        path and takes a push across it back, the part along the automation's motion as
        last judged (none while the automation stands still: its tracker then holds the
        tip where it is)."""
        law = self.input_law
        if law is InputLaw.VELOCITY:
            return command
        if law is InputLaw.REPLAN:
            return np.zeros(3)
        automation = self._seen_vel - self._seen_own
        n = norm3(automation)
        if n < STILL_SPEED:
            return np.zeros(3)
        u = automation / n
        return u * float(command @ u)

    def _co_drive(self, p: Percept, d: Decision, buttons: frozenset[str]) -> Decision:
        """(1 − reliance) of the gap between the intended tip velocity and the one the
        automation is seen to give, capped at the operator's preferred speed."""
        automation = self._seen_vel - self._seen_own
        v = (d.v_tip - automation) * self.share
        if d.free_xy:
            # its plan holds the horizontal only to rise before going across (the
            # straight way is blocked): the automation's motion across is not against
            # its intent, so it neither pushes nor holds there. Read as an intent to
            # stand still, it braked the automation's climbing swing by its share for
            # most of the forwarder's carry (the co-driven modes 2-7 s slower across
            # than manual, issue 15); a real obstacle ahead is the hazard watch's
            v[0] = v[1] = 0.0
        cap = self.params.speed * self.layout.tip_speed
        n = norm3(v)
        if n > cap:
            v *= cap / n
        return Decision(
            v_tip=v, rotate=d.rotate * self.share, buttons=buttons, phase=d.phase, moving=d.moving
        )

    def _supervise(self, p: Percept, d: Decision, t: float) -> Decision:
        self._watch(p)
        hazard = self._hazard(p, d)
        if self._intervening is None:
            if hazard is None:
                self._hazard_seen = None
            else:
                if self._hazard_seen is None:
                    # deciding to act takes a reaction time from the event itself, a choice
                    # between two responses: brake and lift, or take the leg over
                    rt = choice_reaction_time(self.params, 2, self.rng)
                    self._hazard_seen = t + max(0.0, rt - self.params.delay)
                if t >= self._hazard_seen:
                    self._intervening = hazard
                    self._hazard_clear = 0.0
                    self._yield_phase = d.phase
                    if hazard.kind == "stalemate":
                        self._track.clear()  # the automation's progress is judged afresh
                    self.interventions.append((t, hazard))
        else:
            self._hazard_clear = 0.0 if hazard is not None else self._hazard_clear + p.dt
            kind = self._intervening.kind
            if kind == "stall":
                # a stall takeover lasts until the operator's own leg is done (it reaches
                # a grab or a release)
                over = not d.moving
            elif kind == "stalemate":
                # giving way lasts until the plan moves on (the automation's way got it
                # somewhere) or another hazard shows (a crane standing still: then the
                # stall rule takes over)
                other = hazard is not None and hazard.kind != "stalemate"
                over = d.phase != self._yield_phase or other
                if not over and d.moving and self._no_progress(p.view.t):
                    # the automation it gave the leg to gets nowhere either (it hovers,
                    # hunting a few cm, neither still nor moving on): take the leg over
                    # as from a stall. Waiting on, it left a replanning load hovering
                    # over the bunk until the trial timed out (issue 15)
                    self._intervening = Hazard(kind="stall", detail=d.phase)
                    self.interventions.append((t, self._intervening))
                    self._track.clear()
            else:
                # a brake-and-lift until the hazard has been gone 0.5 s
                over = self._hazard_clear >= 0.5
            if over:
                self._intervening = None
                self._hazard_seen = None
                self._still = 0.0
                self._track.clear()
        buttons = d.buttons if self.manual_grip else frozenset()
        if self._intervening is None:
            if self.manual_grip and d.phase == "release":
                # Releasing is its own work where the mode leaves the claws to it: the
                # automation has brought the load to its leg's end and waits for the
                # claws (then no leg runs and the mode passes the sticks through as in
                # manual), so the ease-up that goes with pinned claws
                # (`PickAndPlace._release`) is commanded in full, as a driver does.
                # Co-driven, it was (1 − reliance) of the gap to an automation that does
                # not drive, less where the input law counts the
                # tip's motion as the automation's: the claws stayed pinned on the bunk
                # until the release timed out and the log came up with the grapple
                # (issue 15). The grab keeps the co-driving: there its push against the
                # grapple riding up on the closing claws holds the grapple on the log
                # (the grab driven in full as well dropped a log off a poor grip, one
                # trial 43 -> 108 s).
                return Decision(v_tip=d.v_tip, rotate=d.rotate, buttons=buttons, phase=d.phase)
            if self.share > 0:
                return self._co_drive(p, d, buttons)
            return Decision(v_tip=np.zeros(3), buttons=buttons, phase=d.phase)
        if self._intervening.kind == "stall":
            return replace(d, buttons=buttons)
        if self._intervening.kind == "stalemate":
            # give way: hands off the motion, leave it to the automation's way of doing it
            return Decision(v_tip=np.zeros(3), buttons=buttons, phase=d.phase)
        # brake the motion and lift the load clear (thesis §7.2.2)
        v = -p.tip_vel.copy()
        v[2] = self.params.speed * self.layout.tip_speed * 0.5
        return Decision(v_tip=v, buttons=buttons, phase=d.phase)

    # -- buttons ------------------------------------------------------------------------
    def _press(self, wanted: frozenset[str], t: float) -> np.ndarray:
        b = self._buttons
        if not wanted and not b.due and not b.pulses:
            return self._no_buttons.copy()
        if not b.pulses and wanted == self._held_wanted and t >= self._held_from:
            # nothing has changed since every wanted button came due: the same buttons
            # are held (most periods of a grab or a carry)
            return self._held.copy()
        self._held_wanted = None  # the buttons' times may change below
        for name in list(b.due):
            if name not in wanted:
                del b.due[name]  # let go as soon as it is no longer wanted
        for name in wanted:
            if name not in b.due:
                rt = reaction_time(self.params, self.rng)
                b.due[name] = t + max(0.0, rt - self.params.delay)
        held = np.zeros(len(BUTTONS), dtype=bool)
        for name, due in b.due.items():
            if t >= due:
                held[_BUTTON_INDEX[name]] = True
        for name, (start, end) in list(b.pulses.items()):
            if start <= t <= end:
                held[_BUTTON_INDEX[name]] = True
            elif t > end:
                del b.pulses[name]
        if not b.pulses and all(t >= due for due in b.due.values()):
            self._held_wanted, self._held_from, self._held = wanted, t, held.copy()
        return held

    def _pulse_start(self, t: float) -> None:
        """Press ``start`` for 0.2 s, one reaction time after deciding to."""
        rt = reaction_time(self.params, self.rng)
        start = t + max(0.0, rt - self.params.delay)
        self._buttons.pulses["start"] = (start, start + 0.2)

    # -- the Operator interface ---------------------------------------------------------
    def act(self, view: Observation, guidance: np.ndarray, t: float) -> OperatorInput:
        prm = self.params
        dt = 0.0 if self._t_prev is None else max(0.0, t - self._t_prev)
        self._t_prev = t
        self._views.append(view)
        p = None
        if t >= self._next_decision - 1e-9:
            self._next_decision = t + prm.decision_interval
            p = self._perceive(t)
            self._wanted = frozenset()
        if p is not None:
            d = self.task.decide(p)
            if self.press_start:
                if not self._started:
                    self._started = True
                    self._pulse_start(t)
                elif (
                    not self.chain
                    and self._phase in ("grip", "release")
                    and d.phase not in ("grip", "release")
                ):
                    self._pulse_start(t)  # hand the next leg back to the automation
                d = self._supervise(p, d, t)
            self._phase = d.phase
            self._wanted = d.buttons
            # intermittent correction: only after the refractory interval, and only when
            # the plan is off by more than the dead zone (the intent's stick positions,
            # an IK solve, are only worked out when a correction may start)
            if t - self._last_onset >= prm.refractory - 1e-9:
                desired = tip_axes(self.layout, d.v_tip, d.rotate, p.view)
                felt = np.asarray(guidance, dtype=float).reshape(4)
                if prm.compliance > 0 and np.count_nonzero(felt):
                    # going along with the felt cue: the part of it the person adopts
                    desired[GUIDE_AXES] += felt * (prm.compliance / prm.stiffness)
                # (the ufunc's reduce: np.max's own, without its Python wrapper)
                if np.maximum.reduce(np.abs(desired - self._plan)) > prm.dead_zone:
                    self._plan = np.clip(submovement(desired, prm, self.rng), -1.0, 1.0)
                    self._plan0 = self._plan
                    self._closing = d.closing
                    self._last_onset = t
                    self.onsets.append(t)
                    if self.share > 0:
                        self._own.append((t, np.array(d.v_tip, dtype=float), d.closing))
        if self._closing > 0:
            # system-matched hold: between two looks the submovement's command shrinks as
            # the operator's internal model expects its own motion to close the gap
            self._plan = self._plan0 * math.exp(-self._closing * (t - self._last_onset))
        # neuromuscular lag: exact first-order step over dt (the factor changes with dt only)
        if dt != self._dt_alpha[0]:
            self._dt_alpha = (dt, 1.0 - math.exp(-dt / prm.lag) if dt > 0 else 0.0)
        # the lag with its tremor, and the compliant hand: the rendered force pushes the
        # stick off the intent (`hand_step`, one kernel for the period's arithmetic)
        # (called through its module: the name there is the compiled kernel once loaded)
        hand, reading = np.empty(N_AXES), np.empty(N_AXES)
        _hand.hand_step(
            self.rng.standard_normal(N_AXES),
            prm.tremor,
            self._plan,
            self._hand,
            self._dt_alpha[1],
            np.asarray(guidance, dtype=float).reshape(2, 2),
            prm.stiffness,
            _GUIDE_AXES,
            hand,
            reading,
        )
        self._hand = hand
        return OperatorInput(reading, self._press(self._wanted, t))


def make_simulated_operator(
    system: System,
    *,
    goal: TaskGoal,
    brief: ModeBrief,
    params: OperatorParams,
    rng: np.random.Generator,
    trial_index: int = 0,
) -> SimulatedOperator:
    """The operator for one trial on ``system`` (freshly reset) in the mode ``brief``
    describes, for the ``goal``.

    ``trial_index`` (0 for the first trial of the session) applies the practice effect.
    A supervising operator presses ``start`` once at the beginning, and again after each
    grab or release when the mode does not chain legs.
    """
    scene = system.scene()
    layout = TipStickLayout.for_system(system, brief.sticks)
    practised = params.after_practice(trial_index)
    task = PickAndPlace(scene, goal, practised, layout)
    return SimulatedOperator(
        task,
        practised,
        layout,
        rng,
        brief=brief,
        scene=scene,
        support=scene.region(goal.target),
    )
