"""`guidance` — force guidance on the sticks (thesis §6.3, last test of §7.1.1).

The operator drives, exactly as in `manual`; the automation only advises. Each period
the mode computes a force for each stick (left, right) × (x, y), normalised to −1..1 of
the device's range, which the operator side renders (force-feedback device, on-screen
cue, or a simulated hand):

* attraction, by ``force_law`` (forces are fractions of the device's range, the gain
  ``force_gain`` in fraction per metre, ``force_max`` a fraction):

  ``"saturated"``      toward the next way point of the planned path — the end of the
                       path segment the tip is on, or the one after when the tip is
                       within ``reach`` of it — with ``min(force_max, force_gain·d)``,
                       ``d`` the distance to it (m). The default: a force the device
                       renders comfortably whatever the distance, and the law every
                       recorded guidance trial ran. With the defaults 0.5 /m and 0.6 it
                       saturates beyond 1.2 m, so over most of a transport it is a
                       constant-strength direction cue.
  ``"proportional"``   the thesis's §7.1.1 description ("the magnitude of the force is
                       larger with a larger distance to the way point"): toward the next
                       way point with ``force_gain·d``, capped only by the device's full
                       range (1), never by ``force_max``;
  ``"spring_to_path"`` toward the closest point of the path, ``min(force_max,
                       force_gain·e)`` with ``e`` the tip's deviation from the path (m):
                       a spring that centres the operator on the path and says nothing
                       about progress along it (zero force on the path).
* repulsion near joint limits: a joint within ``limit_margin`` (fraction of its range)
  of a limit is pushed away from it, growing linearly to full at the limit. From
  ``guide_version`` 2 the band ends where the task needs the joint: when the end of the
  automation's leg (the pick or place point) lies inside a band, the cue starts only
  past that end's value, and so until the next leg starts (while the task waits there
  for the claws). Up to version 1 the band ignored the task: the loader's logs lie on
  skids low in its store, so the hook at a grab stands 0.15–0.23 m above the hoist's
  lower stop, inside its 0.38 m band (8 % of 4.8 m), and the cue pushed the hoist stick
  up by 0.20–0.24 of the range at every grab, against the way point it had just guided
  to; a driver who yields to it stopped short of the log and rose while the claws
  closed, which then met nothing (issue 15: 13 of 39 closes in the stop-30 demo's
  guidance trials, none in the other modes);
* repulsion near obstacles: within ``obstacle_margin`` of a scene obstacle the tip and
  the grapple are pushed away along the outward normal, growing linearly to full at
  contact.

Directions are turned into stick deflections by the layout's inverse (`StickLayout.axes_for`),
so "toward the way point" means the stick motion that would move the tip there, in
joint and in boom-tip control alike. The sum is capped at ``force_max`` per stick (at
the device's range under ``"proportional"``).
The reported automation reference is the motion the guidance suggests; the authority
share is 1 (the operator has the machine).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from atvs_study.control.planner import box_push
from atvs_study.control.trajectory import closest_point, distance, segment_index, vnorm
from atvs_study.modes.base import AUTOMATION, COMMON, Automation, Blend, CraneJoints
from atvs_study.modes.params import ModeSpec, ParamSpec, ParamValue
from atvs_study.modes.stick_layout import OperatorRef, StickLayout
from sims.base import Observation, Scene
from sims.jit import IN_1D, IN_2D, kernel

SPEC = ModeSpec(
    name="guidance",
    summary="the operator drives; stick forces pull toward the next way point and push "
    "away from limits and obstacles (§6.3)",
    params=COMMON
    + AUTOMATION
    + (
        ParamSpec(
            name="force_law",
            default="saturated",
            choices=("saturated", "proportional", "spring_to_path"),
            doc="attraction: to the next way point, capped at force_max (saturated) or "
            "only at the device range (proportional, §7.1.1); or toward the path itself",
        ),
        ParamSpec(
            name="force_gain",
            default=0.5,
            unit="1/m",
            minimum=0.0,
            maximum=10.0,
            doc="attraction (fraction of the device range) per metre of distance to the "
            "way point, or of deviation from the path (spring_to_path)",
        ),
        ParamSpec(
            name="force_max",
            default=0.6,
            minimum=0.0,
            maximum=1.0,
            doc="cap on each stick's force (fraction of the device range)",
        ),
        ParamSpec(
            name="reach",
            default=0.25,
            unit="m",
            minimum=0.01,
            maximum=2.0,
            doc="a way point this close counts as reached: guide to the next",
        ),
        ParamSpec(
            name="limit_margin",
            default=0.08,
            minimum=0.0,
            maximum=0.5,
            doc="joint-limit cue starts this fraction of the range from a limit",
        ),
        ParamSpec(
            name="obstacle_margin",
            default=0.6,
            unit="m",
            minimum=0.0,
            maximum=5.0,
            doc="obstacle cue starts this far from an obstacle",
        ),
        ParamSpec(
            name="repulsion",
            default=0.6,
            minimum=0.0,
            maximum=1.0,
            doc="strength of the limit and obstacle cues at the limit/contact",
        ),
        ParamSpec(
            name="guide_version",
            default=2,
            minimum=1,
            maximum=2,
            recorded=1,
            doc="2: a joint-limit band ends at the value the automation's leg end (pick "
            "or place point) needs, when that lies inside it; 1: the bands ignore the task "
            "(the loader's hoist was pushed up at every grab; before issue 15)",
        ),
    ),
)


def attraction(distance: float, gain: float, cap: float) -> float:
    """Force magnitude toward the way point: grows with the distance, capped."""
    return float(min(cap, gain * max(distance, 0.0)))


def next_waypoint(
    path: np.ndarray, s: float, tip: np.ndarray, reach: float, *, cum: np.ndarray | None = None
) -> np.ndarray:
    """The end of the segment at progress ``s``, or the following vertex when reached."""
    i = segment_index(path, s, cum=cum) + 1
    while i < len(path) - 1 and distance(path[i], tip) < reach:
        i += 1
    return path[i]


def _cap_sticks(g: np.ndarray, cap: float) -> np.ndarray:
    """Each stick's (x, y) scaled down to length ``cap`` when longer (plain floats on the
    2 × 2 array: the same operations as the row norms and division in numpy)."""
    rows = []
    for x, y in g.tolist():
        n = math.sqrt(x * x + y * y)
        if n > cap:
            m = max(n, 1e-12)
            x, y = x / m * cap, y / m * cap
        rows.append((x, y))
    return np.array(rows)


@kernel(f"i8[::1]({IN_1D}, {IN_1D}, {IN_2D}, {IN_2D}, f8)")
def _near_boxes(tip, grapple, lo, hi, limit2):
    """`Guidance._near_obstacles`'s filter, compiled (issue 21: every period of the
    mode; its ten numpy calls on (2, m, 3) arrays cost more than the test): each box k
    (rows of ``lo``/``hi``) and point n (0 the tip, 1 the grapple) whose squared distance
    to the box is at most ``limit2``, as ``2k + n``, boxes then points in order. The
    squares are summed as numpy's reduce adds three, from the first; a sum that rounded
    otherwise could only move a point at the slack's edge, which `box_push` then finds
    beyond the margin either way."""
    out = np.empty(2 * lo.shape[0], dtype=np.int64)
    count = 0
    for k in range(lo.shape[0]):
        for n in range(2):
            p = tip if n == 0 else grapple
            d2 = 0.0
            for j in range(3):
                x = p[j]
                c = x if x > lo[k, j] or x != x else lo[k, j]  # np.maximum (NaN kept)
                c = c if c < hi[k, j] or c != c else hi[k, j]  # np.minimum
                a = x - c
                d2 = a * a if j == 0 else d2 + a * a
            if d2 <= limit2:
                out[count] = 2 * k + n
                count += 1
    return out[:count]


class Guidance:
    def __init__(
        self,
        machine: CraneJoints,
        params: Mapping[str, ParamValue],
        layout: StickLayout,
        scene: Scene,
    ) -> None:
        self.machine = machine
        self.layout = layout
        self.scene = scene
        self.law = str(params["force_law"])
        self.gain = float(params["force_gain"])
        self.cap = float(params["force_max"])
        # the attraction's cap, and each stick's: the device's range for "proportional"
        self.attract_cap = 1.0 if self.law == "proportional" else self.cap
        self.stick_cap = 1.0 if self.law == "proportional" else (self.cap if self.cap > 0 else 1.0)
        self.reach = float(params["reach"])
        self.limit_margin = float(params["limit_margin"])
        self.obstacle_margin = float(params["obstacle_margin"])
        self.repulsion = float(params["repulsion"])
        # guide_version 2: the joint values the last leg's end needs (module docstring),
        # kept from one leg's start to the next
        self.task_aware = int(params["guide_version"]) >= 2
        self._needed: np.ndarray | None = None
        self._needed_path: np.ndarray | None = None
        self.waypoint: np.ndarray | None = None
        # per-step constants: the joint-limit bands and the obstacles' corners
        self._bands = [
            (int(i), j.lower + band, j.upper - band, band, j.speed_limit)
            for i in [*machine.tip, *machine.rot]
            for j in [machine.spec.joints[i]]
            for band in [self.limit_margin * (j.upper - j.lower)]
            if np.isfinite(j.upper - j.lower) and self.limit_margin > 0
        ]
        obstacles = scene.obstacles
        c = np.array([b.center for b in obstacles], dtype=float).reshape(-1, 3)
        h = np.array([b.half_size for b in obstacles], dtype=float).reshape(-1, 3)
        self._box_lo, self._box_hi = c - h, c + h

    def arbitrate(self, op: OperatorRef, obs: Observation, auto: Automation) -> Blend:
        m = self.machine
        qd = m.limit(op.qd)
        force = np.zeros((2, 2))
        suggested = np.zeros(m.n)
        self.waypoint = None
        if self.task_aware and auto.leg is not None and auto.leg.path is not self._needed_path:
            self._needed_path = auto.leg.path
            self._needed = self._joints_at(obs, auto.leg.path[-1])
        if auto.running and auto.leg is not None:
            leg = auto.leg
            if self.law == "spring_to_path":
                w, _ = closest_point(leg.path, obs.tip, cum=leg.cum)
            else:
                w = next_waypoint(leg.path, leg.s, obs.tip, self.reach, cum=leg.cum)
            self.waypoint = w
            d = w - obs.tip
            dist = vnorm(d)
            mag = attraction(dist, self.gain, self.attract_cap)
            if dist > 1e-9 and mag > 0:
                direction = self._sticks(obs, v_tip=d / dist)
                (lx, ly), (rx, ry) = direction.tolist()
                biggest = max(math.sqrt(lx * lx + ly * ly), math.sqrt(rx * rx + ry * ry))
                if biggest > 1e-9:
                    force += direction / biggest * mag
                suggested = m.ik(obs, d / dist * mag * self.layout.tip_speed)
        force += self._limits(obs) + self._obstacles(obs)
        return Blend(
            qd_ref=qd,
            operator_ref=op.qd,
            automation_ref=suggested,
            authority=1.0,
            guidance=_cap_sticks(force, self.stick_cap),
            carrot=self.waypoint,
        )

    def _joints_at(self, obs: Observation, point: np.ndarray) -> np.ndarray:
        """The joint values with the tip at ``point``, one linear step from where it is
        (exact for a gantry, whose tip joints are the tip's coordinates; near enough for
        a boom to tell whether the point lies in a joint's limit band)."""
        return obs.q + self.machine.ik(obs, np.asarray(point, dtype=float) - obs.tip)

    def _limits(self, obs: Observation) -> np.ndarray:
        push: np.ndarray | None = None
        # plain floats (numpy's scalars compute the same, at several times the cost)
        q = obs.q.tolist()
        needed = None if self._needed is None else self._needed.tolist()
        for i, low_band, high_band, band, speed_limit in self._bands:
            lo_edge, lo_width, hi_edge, hi_width = low_band, band, high_band, band
            if needed is not None:
                # the task's own point inside a band: the cue starts past it
                lower, upper = low_band - band, high_band + band
                if lower < needed[i] < low_band:
                    lo_edge, lo_width = needed[i], needed[i] - lower
                if high_band < needed[i] < upper:
                    hi_edge, hi_width = needed[i], upper - needed[i]
            up = (q[i] - hi_edge) / hi_width
            down = (lo_edge - q[i]) / lo_width
            if up > 0:
                value = -min(up, 1.0) * self.repulsion * speed_limit
            elif down > 0:
                value = min(down, 1.0) * self.repulsion * speed_limit
            else:
                continue
            if push is None:
                push = np.zeros(self.machine.n)
            push[i] = value
        if push is None or not push.any():
            return np.zeros((2, 2))
        return self._sticks(obs, qd=push)

    def _obstacles(self, obs: Observation) -> np.ndarray:
        if self.obstacle_margin <= 0:
            return np.zeros((2, 2))
        v = np.zeros(3)
        for k, p in self._near_obstacles(obs):
            dist, away = box_push(p, self.scene.obstacles[k])
            if dist < self.obstacle_margin:
                v += away * (1.0 - dist / self.obstacle_margin) * self.repulsion
        if not v.any():
            return np.zeros((2, 2))
        return self._sticks(obs, v_tip=v * self.layout.tip_speed)

    def _near_obstacles(self, obs: Observation) -> list[tuple[int, np.ndarray]]:
        """(obstacle index, point) pairs, in the order of the loop over obstacles and then
        over tip and grapple, whose distance may be under ``obstacle_margin``. The others
        cannot add a push, so skipping them changes nothing: one vectorised distance to
        every box, with a margin of slack far above its rounding (`box_push` then gives
        the exact distance of the few left)."""
        points = (obs.tip, obs.grapple_pos)
        limit2 = (self.obstacle_margin * (1.0 + 1e-6)) ** 2
        near = _near_boxes(obs.tip, obs.grapple_pos, self._box_lo, self._box_hi, limit2)
        return [(int(c) >> 1, points[int(c) & 1]) for c in near.tolist()]

    def _sticks(
        self, obs: Observation, *, v_tip: np.ndarray | None = None, qd: np.ndarray | None = None
    ) -> np.ndarray:
        """Stick deflections that ask for ``v_tip``/``qd``, without clipping at full
        deflection (the layout's inverse is linear, so evaluate it small and scale back)."""
        k = 1e-3
        a = self.layout.axes_for(
            obs,
            v_tip=None if v_tip is None else v_tip * k,
            qd=None if qd is None else qd * k,
            raw=True,
        )
        return self.layout.guidance(a) / k
