"""A motion planner for the tip that knows the scene's obstacles (thesis §6.2.3, §7.2.2).

It plans time-independent polylines (as few way points as possible, §6.2.3) for the
controlled point — the loader's hook, the forwarder's boom tip — carrying a body that
hangs below it (grapple and load): a vertical column ``below`` metres long and
``radius`` metres wide. Every obstacle of `sims.base.Scene.obstacles` (poles, stakes,
gates, cab, frames) is grown by that body and by the stated ``clearance``, so a path
whose segments stay outside the grown boxes keeps at least ``clearance`` between the
carried body and every obstacle (growing a box by ``c`` per axis contains the set of
points within Euclidean distance ``c`` of it).

Three strategies; ``style`` says which is tried first, and the visibility graph is
the fallback of both others:

``smooth`` (the default) one blended move: the tip travels the horizontal route (a
          straight line, or the slew arc of a slewing crane) while its height follows the
          lowest profile that keeps the clearance over every grown obstacle under the
          route, rising and falling at most at ``grade`` (height per horizontal metre)
          with the crest rounded to ``crest`` metres radius (`_height_profile`); a free
          end point is left and reached vertically over ``approach`` metres. Lifting,
          slewing and reaching are one motion; the height is a constraint met where it
          is needed, not a fixed transport height.
``lift``  up – across – down, the crane operator's habit and the three states of the
          thesis's loader task (§7.1.1: up from the current store, move to the target
          store, down into it). The travel height is the lowest one at which the straight
          horizontal move clears every grown obstacle under it.
``graph`` a visibility graph over the corners of the grown boxes (clipped to the
          workspace, which makes the loader planar for free: its workspace has no y
          extent), searched with Dijkstra. It goes around what it cannot go over.

End points inside a grown box — a log between the poles of a store, a place between the
bunk's stakes — get a vertical "portal": the path rises straight up until it is clear,
which is what a crane does to leave a store or to enter the bunk. The portal column is
checked against the real obstacles (clearance, no body), so a grapple lowered between
stakes is still collision-free with the stated clearance.

A slewing crane (a scene with a `sims.base.SlewColumn`, the forwarder) cannot make every
move straight: one that passes near the column lies inside the folded crane's reach, and
one whose straight line turns the slew the way its range does not allow would run into
the slew limit. Given the slew angle, such moves are swung around the column as arcs,
the way an operator slews and reaches (`Planner._around_column`).

Everything is vectorised numpy; a plan costs well under a control period (see
``benchmarks/planner_speed.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from atvs_study.control.braking import _maximum
from atvs_study.control.trajectory import (
    Segments,
    _clamp,
    _max2,
    _min2,
    _segment,
    arc_lengths,
    segments,
)
from sims.base import Box, Scene
from sims.jit import IN_1D, IN_2D, jitable, kernel

_EPS = 1e-3  # corners sit this far outside the grown boxes, so face-hugging edges are free


@dataclass(frozen=True, kw_only=True)
class Carried:
    """The body hanging below the controlled point: a box ``below`` tall, ``radius`` wide.

    With ``half_length`` > 0 it can also be planned as what a held log is: the segment
    of the log's axis, ``half_length`` either side of the point below the tip and turned
    to the yaw the plan gives each sample (`Planner.plan`'s ``yaw``), grown by
    ``log_radius`` — together with the disc of ``radius`` (the grapple), a column
    ``below`` tall. ``yaw_tol`` (rad) is how far the executed yaw may stray from the
    planned one: the segment is grown by ``half_length · yaw_tol`` (the farthest its end
    moves), so the clearance holds for any yaw within it. Where no yaw is given the
    body is the disc that holds the log at any yaw (`disc`)."""

    below: float = 0.0
    radius: float = 0.0
    half_length: float = 0.0
    log_radius: float = 0.0
    yaw_tol: float = 0.0

    @property
    def disc(self) -> Carried:
        """The body as planned without a yaw: the disc that holds the log at any yaw."""
        if self.half_length <= 0:
            return self
        return Carried(below=self.below, radius=max(self.radius, self.half_length))


@dataclass(frozen=True, kw_only=True)
class PlannerConfig:
    clearance: float = 0.15  # m between the carried body and any obstacle
    style: str = "smooth"  # "smooth", "lift" (up–across–down first) or "shortest" (graph)
    max_lift: float = np.inf  # m above the higher end point the lift may go
    grade: float = 1.5  # smooth: steepest climb or descent, m of height per horizontal m
    crest: float = 0.6  # smooth: radius (m) the profile's crests are rounded with
    step: float = 0.15  # smooth: horizontal spacing (m) of the profile's way points
    approach: float = 0.5  # smooth: vertical lift-off and set-down (m) at free end points
    tolerance: float = 0.05  # smooth: way points dropped where the path moves less (m)
    # smooth: the height profile bridges its valleys (`bridged`): a move never descends
    # only to climb again; False: the lowest profile (cycle_version 1 to 4)
    bridge: bool = False

    def __post_init__(self) -> None:
        if self.clearance < 0:
            raise ValueError("PlannerConfig.clearance must be >= 0")
        if self.style not in STYLES:
            raise ValueError(f"PlannerConfig.style must be one of {', '.join(STYLES)}")
        if not (self.grade > 0 and self.crest >= 0 and self.step > 0 and self.approach >= 0):
            raise ValueError("PlannerConfig: grade and step > 0, crest and approach >= 0")


STYLES = ("smooth", "lift", "shortest")


@dataclass(frozen=True, kw_only=True)
class Plan:
    """A planned path: way points, what kind of path it is, and whether it is clear."""

    points: np.ndarray  # (k, 3)
    kind: str  # "straight", "smooth", "lift", "graph", "via", "fallback"
    ok: bool  # every segment keeps the clearance
    travel_height: float  # highest z of the path
    # the carried log's yaw (rad, about the vertical) at the start and at the end when
    # the path was planned for the oriented log (`Carried.half_length`): along the path
    # it turns in proportion to the horizontal distance covered (`yaw_at`); None: planned
    # for the disc, any yaw
    yaw: tuple[float, float] | None = None

    @cached_property
    def _horizontal(self) -> np.ndarray:
        """Cumulative horizontal length at each way point (read-only)."""
        d = np.hypot(*np.diff(self.points[:, :2], axis=0).T)
        h = np.concatenate(([0.0], np.cumsum(d)))
        h.flags.writeable = False
        return h

    def yaw_at(self, s: float) -> float:
        """The planned yaw at arc length ``s`` along the path (`yaw_schedule`)."""
        assert self.yaw is not None
        return float(yaw_schedule(self.cum, self._horizontal, self.yaw[0], self.yaw[1], s)[0])

    def yaw_rate(self, s: float) -> float:
        """d(yaw)/ds at arc length ``s`` (rad per metre of path): the turn per metre of
        horizontal travel times the horizontal share of the segment at ``s``."""
        assert self.yaw is not None
        return float(yaw_schedule(self.cum, self._horizontal, self.yaw[0], self.yaw[1], s)[1])

    @cached_property
    def cum(self) -> np.ndarray:
        """`arc_lengths` of ``points``, computed once: trackers and tasks read it every
        control period, and it only changes with a new plan (read-only)."""
        cum = arc_lengths(self.points)
        cum.flags.writeable = False
        return cum

    @cached_property
    def segments(self) -> Segments:
        """The path's `segments` for `closest_point`, kept for the same reason as ``cum``."""
        return segments(self.points, self.cum)


class Planner:
    """Plans for one scene; the grown boxes are cached per carried body."""

    def __init__(self, scene: Scene, config: PlannerConfig | None = None) -> None:
        self.scene = scene
        self.config = config or PlannerConfig()
        obs = scene.obstacles
        self._lo = np.array([np.subtract(b.center, b.half_size) for b in obs]).reshape(-1, 3)
        self._hi = np.array([np.add(b.center, b.half_size) for b in obs]).reshape(-1, 3)
        ws = scene.workspace
        self._ws_lo = np.subtract(ws.center, ws.half_size, dtype=float)
        self._ws_hi = np.add(ws.center, ws.half_size, dtype=float)
        self._cache: dict[Carried, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        # the last body asked for and its boxes: a re-plan asks three times for its leg's
        # body, the same object, which hashing the dataclass found again at 1 µs a time
        self._last: tuple[Carried, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None
        # the real obstacles grown by the clearance alone, which a portal's column keeps
        c = self.config.clearance
        self._lo_c, self._hi_c = self._lo - c, self._hi + c

    # -- geometry ----------------------------------------------------------------------
    def grown(self, body: Carried) -> tuple[np.ndarray, np.ndarray]:
        """Obstacle boxes grown by the carried body and the clearance (tip space)."""
        lo, hi, _ = self._grown(body)
        return lo, hi

    def _grown(self, body: Carried) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        last = self._last
        if last is not None and last[0] is body:
            return last[1]
        boxes = self._grown_for(body)
        self._last = (body, boxes)
        return boxes

    def _grown_for(self, body: Carried) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        body = body.disc
        if body not in self._cache:
            c = self.config.clearance
            r = body.radius + c
            lo = self._lo - np.array([r, r, c])
            hi = self._hi + np.array([r, r, c + body.below])
            corners = _corners(lo - _EPS, hi + _EPS)
            corners = np.clip(corners, self._ws_lo, self._ws_hi)
            corners = np.unique(np.round(corners, 9), axis=0)
            free = ~_inside(corners, lo, hi).any(axis=1)
            self._cache[body] = (lo, hi, corners[free])
        return self._cache[body]

    def clip(self, p: np.ndarray) -> np.ndarray:
        """``p`` moved into the workspace box (np.clip's rules, `_clip_point`)."""
        return _clip_point(np.asarray(p, dtype=float), self._ws_lo, self._ws_hi)

    def segment_clear(self, a: np.ndarray, b: np.ndarray, body: Carried = Carried()) -> bool:
        lo, hi, _ = self._grown(body)
        return not bool(_hits(a[None], b[None], lo, hi).any())

    def walled_in(self, p: np.ndarray, body: Carried = Carried()) -> bool:
        """Whether ``body`` at ``p`` (clipped to the workspace) lies within the obstacles'
        margins (lowered between the forwarder's stakes, say): a point the planner leaves
        and reaches only vertically, through the top of its portal (`_portal`)."""
        lo, hi, _ = self._grown(body)
        return bool(_inside(self.clip(p)[None], lo, hi).any())

    def path_clear(
        self,
        path: np.ndarray,
        body: Carried = Carried(),
        *,
        yaw: tuple[float, float] | None = None,
    ) -> bool:
        """Whether ``path`` keeps the clearance for ``body``: as a disc, or with ``yaw``
        (and a ``half_length``) as the log turned along the path (`yaw_schedule`),
        sampled every ``_CHECK_STEP`` metres (`_oriented_clear`)."""
        if yaw is not None and body.half_length > 0:
            pts = np.ascontiguousarray(path, dtype=float)
            args = _oriented_args(body, self.config)
            return bool(_oriented_clear(pts, yaw[0], yaw[1], self._lo, self._hi, *args))
        lo, hi, _ = self._grown(body)
        return not bool(_hits(path[:-1], path[1:], lo, hi).any())

    # -- planning ----------------------------------------------------------------------
    def plan(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        body: Carried = Carried(),
        *,
        slew: float | None = None,
        lift_off: bool = True,
        yaw: tuple[float, float] | None = None,
    ) -> Plan:
        """A collision-free polyline from ``start`` to ``goal`` (both clipped to the workspace).

        ``yaw``: the carried log's yaw now and at the goal, for a body with a
        ``half_length``: the smooth move is then planned for the log turned along the
        path (`_plan_oriented`, `Plan.yaw`), and for the disc when that finds no clear
        move (or the style is not smooth).

        ``slew``: the slew joint's angle now, for a scene with a `SlewColumn`: moves are
        then swung around the column the way the slew range allows (`_around_column`).
        ``lift_off``: a smooth move leaves a free ``start`` vertically (off a log or the
        ground); False for a path re-planned from a tip already under way.
        """
        start, goal = self.clip(start), self.clip(goal)
        if yaw is not None and body.half_length > 0 and self.config.style == "smooth":
            oriented = self._plan_oriented(start, goal, body, yaw, slew, lift_off)
            if oriented is not None:
                return oriented
        return self._make(*self._path(start, goal, body, slew, lift_off))

    def _path(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        body: Carried,
        slew: float | None,
        lift_off: bool,
    ) -> tuple[np.ndarray, str, bool]:
        """`plan`'s way points for the disc (not yet simplified), kind and clearance,
        from ``start`` to ``goal`` in the workspace."""
        lo, hi, corners = self._grown(body)
        s_top, s_ok = self._portal(start, lo, hi)
        g_top, g_ok = self._portal(goal, lo, hi)
        head = [start] if s_top is None else [start, s_top]
        tail = [goal] if g_top is None else [g_top, goal]
        a, b = head[-1], tail[0]
        ok = s_ok and g_ok
        straight = not _hits(a[None], b[None], lo, hi).any()
        smooth = None
        if not straight and self.config.style == "smooth" and np.hypot(*(b[:2] - a[:2])) > 1e-6:
            # leave and reach the ends vertically for ``approach`` metres (a grapple is set
            # down onto a log and lifted off it, not swept into it sideways)
            up = np.array([0.0, 0.0, self.config.approach])
            if s_top is None and lift_off:
                head.append(self.clip(a + up))
            if g_top is None:
                tail.insert(0, self.clip(b + up))
            a, b = head[-1], tail[0]
            smooth = self._smooth(a, b, lo, hi, slew)
        if smooth is not None:
            # already swung around the column: not passed through `_around_column` again
            return np.array([*head, *smooth, *tail]), "smooth", ok
        if straight:
            pts, kind = np.array([*head, *tail]), "straight"
        else:
            lifted = self._lift(a, b, lo, hi) if self.config.style == "lift" else None
            via = None if lifted is not None else self._graph(a, b, lo, hi, corners)
            if lifted is not None:
                pts, kind = np.array([*head, *lifted, *tail]), "lift"
            elif via is not None:
                pts, kind = np.array([*head, *via, *tail]), "graph"
            else:
                pts, kind, ok = np.array([*head, *tail]), "fallback", False
        if slew is not None and self.scene.slew is not None:
            pts = self._around_column(pts, slew, lo, hi)
        return pts, kind, ok

    def plan_via(
        self,
        start: np.ndarray,
        via: np.ndarray,
        goal: np.ndarray,
        body: Carried = Carried(),
        *,
        slew: float | None = None,
        lift_off: bool = True,
    ) -> Plan:
        """A path that passes through ``via`` (an operator's way point, §6.2.3).

        A way point inside a grown obstacle (pushed aside while lowering between the
        stakes) is taken at the top of its portal: planned as given, the path would climb
        out, come back down to it and climb out again, a zigzag folded onto itself that
        no path tracker can follow in order.
        """
        lo, hi, _ = self._grown(body)
        top, _ = self._portal(self.clip(via), lo, hi)
        if top is not None:
            via = top
        # the two legs as `plan` makes them (without a yaw), their points simplified, not
        # made into plans of their own
        via = self.clip(via)
        first, _, first_ok = self._path(self.clip(start), via, body, slew, lift_off)
        first = _simplify(first)
        at_via = None if slew is None else self._slew_angle(first, slew)
        second, _, second_ok = self._path(via, self.clip(goal), body, at_via, False)
        pts = np.vstack([first, _simplify(second)[1:]])
        return self._make(pts, "via", first_ok and second_ok)

    # -- the oriented log --------------------------------------------------------------
    def _plan_oriented(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        body: Carried,
        yaw: tuple[float, float],
        slew: float | None,
        lift_off: bool,
    ) -> Plan | None:
        """The smooth move (`_smooth`'s route and height profile) for the log at its
        planned yaw, which turns from ``yaw[0]`` to ``yaw[1]`` in proportion to the
        horizontal distance covered (`yaw_schedule`): vertical stretches — leaving the
        start, the portal down into the bunk — keep their yaw. A person carrying a long
        log turns it to pass between posts; the disc of its half length (what the plan
        must assume when the yaw is unknown) is far more than its footprint except
        broadside. None when this finds no clear move: the caller plans for the disc.

        The result is checked once more, sampled finely along its own yaw schedule
        (`_oriented_clear`), since thinning and the schedule's exact split of the turn
        differ slightly from the route the heights were computed on."""
        y0, y1 = yaw
        s_top, s_ok = self._oriented_portal(start, y0, body)
        g_top, g_ok = self._oriented_portal(goal, y1, body)
        if not (s_ok and g_ok):
            return None
        head = [start] if s_top is None else [start, s_top]
        tail = [goal] if g_top is None else [g_top, goal]
        a, b = head[-1], tail[0]
        candidates: list[tuple[np.ndarray, str, tuple[float, ...]]] = []
        if np.hypot(*(b[:2] - a[:2])) > 1e-6:
            up = np.array([0.0, 0.0, self.config.approach])
            if s_top is None and lift_off:
                head.append(self.clip(a + up))
            if g_top is None:
                tail.insert(0, self.clip(b + up))
            a, b = head[-1], tail[0]
            cfg = self.config
            xy = self._route(a, b, slew)
            u = _route_lengths(xy)
            f = u / u[-1] if u[-1] > 0 else np.zeros_like(u)
            yaws = y0 + f * (y1 - y0)
            # between two samples the body is within half a step and half the turn of
            # one of them: the heights are first those the samples need, and grown by
            # that only when the path between them does not keep the clearance (grown
            # at once, the log's end 0.19 m from the gate at the place would lift the
            # whole approach over the gate)
            grow = 0.5 * np.diff(u) + 0.5 * body.half_length * np.abs(np.diff(yaws))
            grow = np.maximum(np.append(grow, 0.0), np.insert(grow, 0, 0.0))
            for g in (np.zeros_like(grow), grow):
                need = _need_oriented(xy, yaws, g, self._lo, self._hi, *_oriented_args(body, cfg))
                z = _height_profile(u, need, a[2], b[2], cfg.grade, cfg.crest)
                if cfg.bridge:
                    z = bridged(u, z)
                if z.max() > self._ws_hi[2] + 1e-9:
                    return None
                full = np.vstack([*head[:-1], a, np.column_stack([xy, z]), b, *tail[1:]])
                candidates.append((full, "smooth", (cfg.tolerance, 0.25 * cfg.tolerance, 0.0)))
        else:
            candidates.append((np.array([*head, *tail]), "straight", (0.0,)))
        for full, kind, tols in candidates:
            full = np.ascontiguousarray(full)
            for tol in tols:
                # thinned as far as the clearance allows: a thinned path may cut a crest
                # by up to ``tol``, so it is checked, and thinned less when it does not
                pts = _simplify(full[_thin(full, tol, _NO_BOX, _NO_BOX)] if tol > 0 else full)
                # the portals are checked as `_portal`'s are (their column against the
                # real obstacles): the log is lowered into the bunk between the stakes
                inner = pts[int(s_top is not None) : len(pts) - int(g_top is not None)]
                if len(inner) < 2 or self.path_clear(inner, body, yaw=yaw):
                    top = float(pts[:, 2].max())
                    return Plan(points=pts, kind=kind, ok=True, travel_height=top, yaw=yaw)
        return None

    def _oriented_portal(
        self, p: np.ndarray, yaw: float, body: Carried
    ) -> tuple[np.ndarray | None, bool]:
        """`_portal` for the oriented log at ``yaw``: the point straight above ``p`` where
        the log clears what its footprint overlaps (None when ``p`` is clear already)."""
        top = p.copy()
        args = _oriented_args(body, self.config)
        for _ in range(len(self._lo) + 1):
            over = _oriented_over(top, yaw, self._lo, self._hi, *args)
            if not math.isfinite(over):
                break
            top[2] = over + _EPS
        else:  # pragma: no cover - bounded by the number of boxes
            return None, False
        if top[2] == p[2]:
            return None, True
        if top[2] > self._ws_hi[2] + 1e-9:
            return None, False
        # the column itself must keep the clearance from the real obstacles (`_portal`)
        c = self.config.clearance
        return top, not bool(_hits(p[None], top[None], self._lo - c, self._hi + c).any())

    # -- the blended move --------------------------------------------------------------
    def _smooth(
        self, a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, slew: float | None
    ) -> list[np.ndarray] | None:
        """Interior way points of one blended move from ``a`` to ``b`` (both clear), or
        None when no such move keeps the clearance inside the workspace (the caller then
        goes around, `_graph`).

        The horizontal route is sampled every ``step`` metres; its height is
        `_height_profile` over the highest grown obstacle under each sample, so a segment
        between two samples can only meet a box at a sample's footprint edge — which is
        why the result is checked against the grown boxes once more before it is taken.
        """
        xy = self._route(a, b, slew)
        u = _route_lengths(xy)
        need = _need_height(xy, lo, hi)
        cfg = self.config
        z = _height_profile(u, need, a[2], b[2], cfg.grade, cfg.crest)
        if cfg.bridge:
            z = bridged(u, z)
        if z.max() > self._ws_hi[2] + 1e-9:
            return None
        pts = np.column_stack([xy, z])
        # a rise or drop the grade cannot make at an end is made vertically there
        pts = np.vstack([a, pts, b])
        if _hits(pts[:-1], pts[1:], lo, hi).any():
            return None
        keep = _thin(pts, cfg.tolerance, lo, hi)
        return list(pts[keep][1:-1])

    def _route(self, a: np.ndarray, b: np.ndarray, slew: float | None) -> np.ndarray:
        """The horizontal route a → b, sampled: a straight line, or for a slewing crane
        the slew arc the range allows (radius blended from end to end, never nearer the
        axis than the column's ``radius``)."""
        col = self.scene.slew
        step = self.config.step
        if col is None or slew is None:
            n = max(2, int(np.ceil(float(np.hypot(*(b[:2] - a[:2]))) / step)) + 1)
            f = np.linspace(0.0, 1.0, n)[:, None]
            return a[:2] + f * (b[:2] - a[:2])
        centre = np.array(col.center)
        th = _directions(np.array([a, b]), centre, col.heading)
        return _slew_route(
            a, b, th, float(slew), centre, col.heading, col.radius, col.lower, col.upper, step
        )

    # -- slewing cranes ----------------------------------------------------------------
    def _around_column(
        self, pts: np.ndarray, slew: float, lo: np.ndarray, hi: np.ndarray
    ) -> np.ndarray:
        """``pts`` with each move that a slewing crane cannot make straight swung around
        the column as an arc (radius and height blended from end to end).

        A straight move cannot be made when it passes nearer the axis than the column's
        ``radius`` (inside the folded crane's reach), or when it would turn the slew the
        other way round than its range allows (from 90° to −120° the straight line passes
        180°, beyond a ±190° slew at −120° = 240°). An arc that would hit an obstacle is
        not taken; the move then stays straight, as it was planned.
        """
        col = self.scene.slew
        assert col is not None
        centre = np.array(col.center)
        pts = np.ascontiguousarray(pts, dtype=float)
        # numpy's parts, as they were: the directions (SVML's arctan2 on this host, not
        # the C library's) and the two products of each move's distance from the axis
        # (`_xy_gap`'s, by `@`: OpenBLAS's fused multiply-add)
        th = _directions(pts, centre, col.heading)
        d = pts[1:, :2] - pts[:-1, :2]
        c = centre - pts[:-1, :2]
        dots = np.array([(d[i] @ d[i], c[i] @ d[i]) for i in range(len(d))]).reshape(-1, 2)
        return _swung(
            pts, th, dots, float(slew), centre, col.heading, col.radius, col.lower, col.upper,
            lo, hi,
        )  # fmt: skip

    def _slew_angle(self, pts: np.ndarray, slew: float) -> float:
        """The slew angle at the end of ``pts`` when the crane starts at ``slew``."""
        col = self.scene.slew
        assert col is not None
        centre = np.array(col.center)
        pts = np.ascontiguousarray(pts, dtype=float)
        th = _directions(pts, centre, col.heading)
        return _slew_along(pts, th, float(slew), centre, col.lower, col.upper)

    def _make(self, pts: np.ndarray, kind: str, ok: bool) -> Plan:
        pts = _simplify(pts)
        return Plan(points=pts, kind=kind, ok=ok, travel_height=float(pts[:, 2].max()))

    def _portal(
        self, p: np.ndarray, lo: np.ndarray, hi: np.ndarray
    ) -> tuple[np.ndarray | None, bool]:
        """If ``p`` is inside grown boxes, the point straight above it that is clear
        (`_portal_top`), and whether the way up keeps the clearance."""
        top, kind = _portal_top(p, lo, hi, self._ws_hi[2], self._lo_c, self._hi_c)
        return (None, kind == _CLEAR) if kind <= _CLEAR else (top, kind == _PORTAL_OK)

    def _lift(
        self, a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray
    ) -> list[np.ndarray] | None:
        z = max(a[2], b[2])
        for _ in range(len(lo) + 1):
            a_up, b_up = np.array([a[0], a[1], z]), np.array([b[0], b[1], z])
            legs = np.array([a, a_up, b_up])
            ends = np.array([a_up, b_up, b])
            hit = _hits(legs, ends, lo, hi)  # (3, m)
            if not hit.any():
                return [a_up, b_up]
            z = hi[hit.any(axis=0), 2].max() + _EPS
            if z > self._ws_hi[2] + 1e-9 or z > max(a[2], b[2]) + self.config.max_lift:
                return None
        return None

    def _graph(
        self, a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, corners: np.ndarray
    ) -> list[np.ndarray] | None:
        nodes = np.vstack([a, b, corners])
        n = len(nodes)
        i, j = np.triu_indices(n, 1)
        free = ~_hits(nodes[i], nodes[j], lo, hi).any(axis=1)
        w = np.full((n, n), np.inf)
        d = np.linalg.norm(nodes[i] - nodes[j], axis=1)
        w[i[free], j[free]] = d[free]
        w[j[free], i[free]] = d[free]
        prev = _dijkstra(w, 0)
        if prev[1] < 0:
            return None
        out = []
        k = int(prev[1])
        while k != 0:
            out.append(nodes[k])
            k = int(prev[k])
        return out[::-1]


# -- the oriented log's footprint ----------------------------------------------------------

_NO_BOX = np.zeros((0, 3))
_CHECK_STEP = 0.02  # m between the samples of the final clear-path check of an oriented log


def _oriented_args(
    body: Carried, cfg: PlannerConfig
) -> tuple[float, float, float, float, float, float]:
    """The body's footprint as the oriented kernels take it: the disc's radius, the
    log's half length and radius, how far its end swings sideways within the yaw
    tolerance (`Carried.yaw_tol`), the column's height and the clearance."""
    wide = body.half_length * math.sin(min(body.yaw_tol, math.pi / 2))
    return body.radius, body.half_length, body.log_radius, wide, body.below, cfg.clearance


def yaw_schedule(
    cum: np.ndarray, horizontal: np.ndarray, y0: float, y1: float, s: float
) -> tuple[float, float]:
    """The yaw at arc length ``s`` of a path with cumulative lengths ``cum`` (3-D) and
    ``horizontal`` (plan view) at its way points, and d(yaw)/ds there: the log turns from
    ``y0`` to ``y1`` in proportion to the horizontal distance covered, so it keeps its
    yaw while the path only rises or descends. A path without horizontal travel turns
    along its length."""
    return _yaw_schedule(cum, horizontal, float(y0), float(y1), float(s))


# read every control period while a log is carried (the rotator's error and its
# feed-forward, up to three times a period): compiled, 4.8 -> 1.1 us a call (issue 21)
@kernel(f"UniTuple(f8, 2)({IN_1D}, {IN_1D}, f8, f8, f8)")
def _yaw_schedule(cum, horizontal, y0, y1, s):
    last = cum.shape[0] - 1
    s = _min2(_max2(s, 0.0), cum[last])  # Python's min(max(s, 0), cum[−1]), not a clip
    k = _segment(cum, s)
    seg = cum[k + 1] - cum[k]
    t = (s - cum[k]) / seg if seg > 0 else 0.0
    total = horizontal[horizontal.shape[0] - 1]
    if total > 1e-9:
        h = horizontal[k] + t * (horizontal[k + 1] - horizontal[k])
        rate = (y1 - y0) / total * ((horizontal[k + 1] - horizontal[k]) / seg if seg > 0 else 0.0)
        return y0 + (y1 - y0) * h / total, rate
    length = cum[last]
    if length <= 0:
        return y1, 0.0
    return y0 + (y1 - y0) * s / length, (y1 - y0) / length


@jitable
def _with_neighbours(top):
    """Each sample's height need raised to its neighbours' (so the segment between two
    samples cannot clip what only one of them sees)."""
    n = top.shape[0]
    need = top.copy()
    for i in range(n):
        if i + 1 < n:
            need[i] = max(need[i], top[i + 1])
        if i > 0:
            need[i] = max(need[i], top[i - 1])
    return need


@jitable
def _rect_gap(px, py, x0, y0, x1, y1):
    """Plan-view distance from the point (px, py) to the rectangle x0..x1 × y0..y1."""
    dx = max(x0 - px, 0.0, px - x1)
    dy = max(y0 - py, 0.0, py - y1)
    return math.sqrt(dx * dx + dy * dy)


@jitable
def _point_segment(px, py, ax, ay, bx, by):
    """Plan-view distance from (px, py) to the segment a–b."""
    dx, dy = bx - ax, by - ay
    dd = dx * dx + dy * dy
    t = 0.0 if dd == 0 else min(max(((px - ax) * dx + (py - ay) * dy) / dd, 0.0), 1.0)
    ex, ey = ax + t * dx - px, ay + t * dy - py
    return math.sqrt(ex * ex + ey * ey)


@jitable
def _segment_rect_gap(ax, ay, bx, by, x0, y0, x1, y1):
    """Plan-view distance from the segment a–b to the rectangle x0..x1 × y0..y1: 0 when
    they meet (slab test), otherwise attained at an end of the segment or a corner of
    the rectangle (two disjoint convex polygons)."""
    enter, leave = 0.0, 1.0
    meets = True
    for p, d, lo, hi in ((ax, bx - ax, x0, x1), (ay, by - ay, y0, y1)):
        if d == 0:
            if p < lo or p > hi:
                meets = False
        else:
            t1, t2 = (lo - p) / d, (hi - p) / d
            enter = max(enter, min(t1, t2))
            leave = min(leave, max(t1, t2))
    if meets and enter <= leave:
        return 0.0
    gap = min(_rect_gap(ax, ay, x0, y0, x1, y1), _rect_gap(bx, by, x0, y0, x1, y1))
    for cx, cy in ((x0, y0), (x0, y1), (x1, y0), (x1, y1)):
        gap = min(gap, _point_segment(cx, cy, ax, ay, bx, by))
    return gap


@jitable
def _footprint_gap(x, y, yaw, lo, hi, radius, half, rlog, wide):
    """Plan-view gap between the body below the tip at (x, y) — the disc of ``radius``
    and the log along ``yaw``, ``half`` either side, ``rlog`` thick — and the box lo..hi.
    Within a yaw tolerance the log sweeps a rectangle ``half`` long either side and
    ``wide`` (= half · sin tol) to each side of its axis, never longer: it is taken as
    five parallel axes across that width, each grown by a quarter of it (every point of
    the rectangle is that near one of them)."""
    gap = _rect_gap(x, y, lo[0], lo[1], hi[0], hi[1]) - radius
    if half > 0:
        c, s = math.cos(yaw), math.sin(yaw)
        ux, uy = half * c, half * s
        n = 5 if wide > 0 else 1
        for k in range(n):
            off = 0.0 if n == 1 else wide * (k - 2) / 2.0
            ox, oy = -s * off, c * off
            g = _segment_rect_gap(
                x + ox - ux, y + oy - uy, x + ox + ux, y + oy + uy, lo[0], lo[1], hi[0], hi[1]
            )
            gap = min(gap, g - rlog - 0.25 * wide)
    return gap


@kernel("f8[::1](f8[:], f8[::1], f8[::1])")
def _clip_point(p, lo, hi):
    """``np.clip(p, lo, hi)`` for one point, element by element with numpy's rules
    (`trajectory.clamp`: NaN passes, a signed zero at a bound resolves as numpy's):
    a re-plan clips its ends and way points a few times, where np.clip's wrapper cost
    twice the kernel's call on three numbers."""
    out = np.empty(p.shape[0])
    for k in range(p.shape[0]):
        out[k] = _clamp(p[k], lo[k], hi[k])
    return out


@kernel("f8[::1](f8[:, :], f8[::1], f8[::1], f8[:, :], f8[:, :], f8, f8, f8, f8, f8, f8)")
def _need_oriented(xy, yaw, grow, lo, hi, radius, half, rlog, wide, below, clearance):
    """`_need_height` for the oriented log: at each route sample, just over the highest
    obstacle (its top + clearance + the column's height) that the body's footprint at the
    sample's yaw, grown by ``grow`` (what lies between samples), comes within the
    clearance of; the neighbours' too, as in `_need_height`. −inf where none does."""
    n = xy.shape[0]
    top = np.full(n, -np.inf)
    for i in range(n):
        for m in range(lo.shape[0]):
            gap = _footprint_gap(xy[i, 0], xy[i, 1], yaw[i], lo[m], hi[m], radius, half, rlog, wide)
            if gap < clearance + grow[i]:
                top[i] = max(top[i], hi[m, 2] + clearance + below + 2 * _EPS)
    return _with_neighbours(top)


@kernel("f8(f8[::1], f8, f8[:, :], f8[:, :], f8, f8, f8, f8, f8, f8)")
def _oriented_over(p, yaw, lo, hi, radius, half, rlog, wide, below, clearance):
    """The height the tip at ``p`` must rise to so that the oriented body clears every
    box it is within the clearance of (column ``below`` under the tip against each box
    grown by the clearance) — −inf when none is."""
    top = -np.inf
    for m in range(lo.shape[0]):
        if not (p[2] - below < hi[m, 2] + clearance and p[2] > lo[m, 2] - clearance):
            continue
        if _footprint_gap(p[0], p[1], yaw, lo[m], hi[m], radius, half, rlog, wide) < clearance:
            top = max(top, hi[m, 2] + clearance + below)
    return top


@kernel("b1(f8[:, ::1], f8, f8, f8[:, :], f8[:, :], f8, f8, f8, f8, f8, f8)")
def _oriented_clear(pts, y0, y1, lo, hi, radius, half, rlog, wide, below, clearance):
    """Whether the path ``pts`` keeps the clearance for the oriented body along its yaw
    schedule (`yaw_schedule`), sampled every ``_CHECK_STEP`` m; each sample's test is
    grown by what lies between it and the next, so the whole path is covered."""
    k = pts.shape[0]
    hor = np.zeros(k)
    cum = np.zeros(k)
    for j in range(1, k):
        dx, dy, dz = pts[j, 0] - pts[j - 1, 0], pts[j, 1] - pts[j - 1, 1], pts[j, 2] - pts[j - 1, 2]
        hor[j] = hor[j - 1] + math.sqrt(dx * dx + dy * dy)
        cum[j] = cum[j - 1] + math.sqrt(dx * dx + dy * dy + dz * dz)
    total_h, total = hor[k - 1], cum[k - 1]
    for j in range(k - 1):
        seg = cum[j + 1] - cum[j]
        n = max(1, math.ceil(seg / _CHECK_STEP))
        for i in range(n + 1):
            t = i / n
            x = pts[j, 0] + t * (pts[j + 1, 0] - pts[j, 0])
            y = pts[j, 1] + t * (pts[j + 1, 1] - pts[j, 1])
            z = pts[j, 2] + t * (pts[j + 1, 2] - pts[j, 2])
            if total_h > 1e-9:
                f = (hor[j] + t * (hor[j + 1] - hor[j])) / total_h
                df = (hor[j + 1] - hor[j]) / n / total_h
            elif total > 0:
                f = (cum[j] + t * seg) / total
                df = seg / n / total
            else:
                f, df = 1.0, 0.0
            yaw = y0 + f * (y1 - y0)
            # what lies between samples is within half a sample's climb of this one's
            # height, and within half its horizontal travel and half its turn's swing
            # of the log's end of its footprint
            rise = 0.5 * abs(pts[j + 1, 2] - pts[j, 2]) / n
            grow = 0.5 * (hor[j + 1] - hor[j]) / n + 0.5 * half * abs(y1 - y0) * df
            for m in range(lo.shape[0]):
                if not (
                    z - below - rise < hi[m, 2] + clearance and z + rise > lo[m, 2] - clearance
                ):
                    continue
                gap = _footprint_gap(x, y, yaw, lo[m], hi[m], radius, half, rlog, wide)
                if gap < clearance + grow:
                    return False
    return True


@jitable
def _hit(a, b, lo, hi):
    """Segment a→b passes through the open interior of the box lo..hi (slab test).

    Per axis the segment's parameter t enters the slab at min(t1, t2) and leaves at
    max(t1, t2); parallel to a slab (d = 0) it is inside it for every t or for none.
    A NaN (numpy's minimum and maximum propagate it) is no hit."""
    enter, leave = -np.inf, np.inf
    for k in range(3):
        p = a[k]
        d = b[k] - p
        if d == 0:  # parallel to the slab: inside it or never
            if not (p > lo[k] and p < hi[k]):
                return False
            continue
        t1 = (lo[k] - p) / d
        t2 = (hi[k] - p) / d
        if t1 != t1 or t2 != t2:
            return False
        enter = max(enter, min(t1, t2))
        leave = min(leave, max(t1, t2))
    # A tolerance so that segments that merely touch a face do not count as hits.
    return enter < leave - 1e-9 and leave > 1e-9 and enter < 1.0 - 1e-9


@jitable
def _hit_any(a, b, lo, hi):
    """`_hits` of the one segment a→b: does it pass through any of the boxes?"""
    for m in range(lo.shape[0]):
        if _hit(a, b, lo[m], hi[m]):
            return True
    return False


@kernel("b1[:, ::1](f8[:, :], f8[:, :], f8[:, :], f8[:, :])")
def _hits(a, b, lo, hi):
    """(n, m): segment a[n]→b[n] passes through the open interior of box m (`_hit`)."""
    out = np.zeros((a.shape[0], lo.shape[0]), dtype=np.bool_)
    for i in range(a.shape[0]):
        for m in range(lo.shape[0]):
            out[i, m] = _hit(a[i], b[i], lo[m], hi[m])
    return out


@kernel("i8[::1](f8[:, ::1], f8, f8[:, ::1], f8[:, ::1])")
def _thin(pts, tol, lo, hi):
    """Indices of the way points to keep (Douglas–Peucker): a point is dropped when the
    chord that replaces it stays within ``tol`` of it and keeps the clearance (misses
    the grown boxes ``lo``, ``hi``). As few way points as the shape needs (§6.2.3) —
    the guidance's way points and the blending's segments are these. Each open stretch
    ``i..j`` is split at its farthest interior point from its chord (the first of
    equal ones), the distance ‖rel × unit‖ with the sums in numpy's order (the
    vectorised version this replaced; the tests hold it to that). Compiled: a re-plan
    thins every period while an operator co-drives (`sims.jit`)."""
    n = pts.shape[0]
    keep = np.zeros(n, dtype=np.bool_)
    keep[0] = keep[n - 1] = True
    stack = [(0, n - 1)]
    while len(stack):
        i, j = stack.pop()
        if j - i < 2:
            continue
        d0, d1, d2 = pts[j, 0] - pts[i, 0], pts[j, 1] - pts[i, 1], pts[j, 2] - pts[i, 2]
        norm = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        line = norm > 1e-12
        u0, u1, u2 = (d0 / norm, d1 / norm, d2 / norm) if line else (0.0, 0.0, 0.0)
        far, mid = -np.inf, i + 1
        for k in range(i + 1, j):
            r0, r1, r2 = pts[k, 0] - pts[i, 0], pts[k, 1] - pts[i, 1], pts[k, 2] - pts[i, 2]
            if line:
                c0, c1, c2 = r1 * u2 - r2 * u1, r2 * u0 - r0 * u2, r0 * u1 - r1 * u0
                off = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
            else:
                off = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
            if off > far:
                far, mid = off, k
        if far > tol or _hit_any(pts[i], pts[j], lo, hi):
            keep[mid] = True
            stack.append((i, mid))
            stack.append((mid, j))
    return np.flatnonzero(keep)


@kernel("f8[::1](f8[:, :], f8[:, :], f8[:, :])")
def _need_height(xy, lo, hi):
    """(n,): the height a point must keep above each route sample — just over the top of
    the highest grown box whose footprint holds the sample (or its neighbour's, so the
    segment between two samples cannot clip a box corner) — −inf where none does."""
    n = xy.shape[0]
    top = np.full(n, -np.inf)
    for i in range(n):
        for m in range(lo.shape[0]):
            over = lo[m, 0] <= xy[i, 0] <= hi[m, 0] and lo[m, 1] <= xy[i, 1] <= hi[m, 1]
            if over:
                top[i] = max(top[i], hi[m, 2] + 2 * _EPS)
    return _with_neighbours(top)


@kernel("f8[::1](f8[::1], f8[::1], f8, f8, f8, f8)")
def _height_profile(u, need, za, zb, grade, crest):
    """The lowest height profile over route distances ``u`` that keeps above ``need``,
    climbs and descends at most at ``grade``, has crests rounded with radius ``crest``,
    and otherwise runs straight from ``za`` to ``zb``.

    It is the max-plus dilation of ``need`` by a cap: a circle of radius ``crest`` near
    its top and its tangent lines of slope ``grade`` beyond, so the result is never below
    ``need`` (the cap is 0 at distance 0) and is as smooth as the cap (C¹). The straight
    line between the ends is the floor: the move never dips below its end points.
    Compiled (each of the n² cap values as numpy computed it; the max picks one of them).
    """
    n = u.shape[0]
    r = crest
    d_t = r * grade / math.sqrt(1.0 + grade * grade)  # where the circle's slope is grade
    drop_t = r - math.sqrt(max(r * r - d_t * d_t, 0.0))
    end = u[n - 1]
    z = np.empty(n)
    for i in range(n):
        env = -np.inf
        for j in range(n):
            if not math.isfinite(need[j]):
                continue
            d = abs(u[i] - u[j])
            if r > 0:
                cap = (
                    r - math.sqrt(max(r * r - d * d, 0.0))
                    if d <= d_t
                    else drop_t + grade * (d - d_t)
                )
            else:
                cap = grade * d
            env = max(env, need[j] - cap)
        floor = za + (zb - za) * (u[i] / end if end > 0 else 0.0)
        z[i] = max(env, floor)
    z[0], z[n - 1] = max(za, z[0]), max(zb, z[n - 1])
    return z


def bridged(u: np.ndarray, z: np.ndarray) -> np.ndarray:
    """The height profile ``z`` over route distances ``u`` (increasing) with its valleys
    bridged: its upper concave hull, the least profile over ``z`` that never turns from
    descending to climbing. The lowest profile runs down the straight line between the
    ends and climbs again over what stands in the way (the forwarder's first leg: 0.7 m
    down toward the cab, 0.5 m up over the engine), two bends the timing slows for and
    a height the tip gives up only to win it back; an operator holds the height instead.
    Never below ``z`` (so never nearer an obstacle below) nor above its highest point."""
    keep = _hull(np.ascontiguousarray(u, dtype=float), np.ascontiguousarray(z, dtype=float))
    return np.maximum(np.interp(u, u[keep], z[keep]), z)


@kernel("i8[::1](f8[::1], f8[::1])")
def _hull(u, z):
    """Indices of the samples of `bridged`'s upper hull, in order: each sample in turn,
    after dropping the last kept one while it lies on or under the chord to it (the
    products of the same differences as the Python loop this replaced, so the same
    comparisons). Compiled: the loop indexed numpy scalars, a re-plan's costliest
    Python after the kernels (issue 21)."""
    n = u.shape[0]
    keep = np.empty(n, dtype=np.int64)
    k = 0
    for i in range(n):
        while k >= 2:
            i0, i1 = keep[k - 2], keep[k - 1]
            if (z[i1] - z[i0]) * (u[i] - u[i0]) <= (z[i] - z[i0]) * (u[i1] - u[i0]):
                k -= 1
            else:
                break
        keep[k] = i
        k += 1
    return keep[:k].copy()


_ARC_STEP = np.radians(5.0)  # way points along a slew arc: kinks small enough to track smoothly


@jitable
def _wrap(a: float) -> float:
    """``a`` in (−π, π] (Python's float modulo, which a kernel's copies)."""
    return float(np.pi - (np.pi - a) % (2 * np.pi))


@jitable
def _slew_target(theta: float, q: float, lower: float, upper: float) -> float:
    """The slew angle pointing at direction ``theta`` that is nearest ``q`` within
    ``lower``..``upper`` (a ±190° slew reaches 170°–190° two ways round): of the turns
    one back, none and one on, the first nearest of those in range, else the nearest
    limit."""
    base = q + _wrap(theta - q)
    best, found = base, False
    for k in (-1, 0, 1):
        c = base + k * 2 * np.pi
        if lower - 1e-9 <= c <= upper + 1e-9 and (not found or abs(c - q) < abs(best - q)):
            best, found = c, True
    if not found:  # not reachable: the nearest limit (Python's min(max(...)))
        return _min2(_max2(base, lower), upper)
    return best


@jitable
def _xy_gap(c, a, b, dd, cd):
    """The horizontal distance from point ``c`` to the segment a→b, given its two
    products ``dd`` = d·d and ``cd`` = (c − a)·d (d = b − a, horizontal), which stay
    numpy's (`@`)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    t = 0.0 if dd == 0 else _min2(_max2(cd / dd, 0.0), 1.0)
    return math.hypot(a[0] + t * dx - c[0], a[1] + t * dy - c[1])


def _directions(pts: np.ndarray, centre: np.ndarray, heading: float) -> np.ndarray:
    """The direction of each point from the column's axis against its heading (rad):
    numpy's arctan2, which a kernel cannot copy (SVML's on an AVX-512 host)."""
    return np.arctan2(pts[:, 1] - centre[1], pts[:, 0] - centre[0]) - heading


@kernel(f"f8[::1]({IN_2D})")
def _route_lengths(xy):
    """The horizontal distance along the route ``xy`` to each sample, from 0: each
    step's hypot, summed in order as numpy's cumsum adds them."""
    n = xy.shape[0]
    u = np.empty(max(n, 1))  # no samples: the 0 alone, as the concatenation gave it
    u[0] = 0.0
    for i in range(1, n):
        step = math.hypot(xy[i, 0] - xy[i - 1, 0], xy[i, 1] - xy[i - 1, 1])
        u[i] = step if i == 1 else u[i - 1] + step
    return u


@kernel("f8[:, ::1](f8[::1], f8[::1], f8[::1], f8, f8[::1], f8, f8, f8, f8, f8)")
def _slew_route(a, b, th, slew, centre, heading, radius, lower, upper, step):
    """`Planner._route` of a slewing crane: the slew arc a → b the range allows from
    ``slew`` (`_slew_target`; ``th``: `_directions` of a and b), sampled about every
    ``step`` metres of its length, the radius blended from end to end and never nearer
    the axis than ``radius`` between the ends. The fractions are np.linspace(0, 1, n)'s
    (i times the step 1/(n − 1), the last one 1), the rest numpy's elementwise sums."""
    ra = math.hypot(a[0] - centre[0], a[1] - centre[1])
    rb = math.hypot(b[0] - centre[0], b[1] - centre[1])
    qa = _slew_target(th[0], slew, lower, upper) if ra > 1e-6 else slew
    qb = _slew_target(th[1], qa, lower, upper) if rb > 1e-6 else qa
    length = abs(qb - qa) * _max2(ra, rb) + abs(rb - ra)
    n = max(2, math.ceil(length / step) + 1)
    df = 1.0 / (n - 1)
    xy = np.empty((n, 2))
    for i in range(n):
        f = i * df + 0.0 if i < n - 1 else 1.0
        ang = heading + qa + f * (qb - qa)
        r = ra + f * (rb - ra)
        if f > 0 and f < 1:
            r = _maximum(r, radius)
        xy[i, 0] = centre[0] + r * math.cos(ang)
        xy[i, 1] = centre[1] + r * math.sin(ang)
    xy[0, 0], xy[0, 1] = a[0], a[1]
    xy[n - 1, 0], xy[n - 1, 1] = b[0], b[1]
    return xy


@kernel(f"f8({IN_2D}, {IN_1D}, f8, f8[::1], f8, f8)")
def _slew_along(pts, th, q, centre, lower, upper):
    """`Planner._slew_angle`: the slew angle at the end of ``pts`` from ``q``, turned
    toward every point off the axis in turn (`_slew_target`; ``th`` `_directions`)."""
    for i in range(1, pts.shape[0]):
        if math.hypot(pts[i, 0] - centre[0], pts[i, 1] - centre[1]) > 1e-6:
            q = _slew_target(th[i], q, lower, upper)
    return q


@kernel(
    f"f8[:, ::1](f8[:, ::1], {IN_1D}, f8[:, ::1], f8, f8[::1], f8, f8, f8, f8, f8[:, :], f8[:, :])"
)
def _swung(pts, th, dots, q, centre, heading, radius, lower, upper, lo, hi):
    """`Planner._around_column`'s path: each move a→b that passes ``near`` the axis or
    whose straight line turns the slew the other way than the range allows (from
    slew ``q``, `_slew_target`) swung around it as an arc of 5° steps, radius (at
    least the column's) and height blended from end to end, unless the arc hits a
    box; vertical moves (under 0.1 m across) and moves from the axis left straight.
    ``th``: `_directions`; ``dots``: per move, the products d·d and (centre − a)·d of
    the distance from the axis (`_xy_gap`), which passes ``near`` it within ``radius``. The sums
    as numpy's arc took them, cos and sin the C library's as numpy's are."""
    k = pts.shape[0]
    if k == 0:
        return pts.copy()
    out = np.empty((4 * k, 3))
    out[0] = pts[0]
    m = 1
    for i in range(k - 1):
        a, b = pts[i], pts[i + 1]
        ra = math.hypot(a[0] - centre[0], a[1] - centre[1])
        rb = math.hypot(b[0] - centre[0], b[1] - centre[1])
        arc = np.empty((0, 3))
        if not (math.hypot(b[0] - a[0], b[1] - a[1]) < 0.1 or _min2(ra, rb) < 1e-6):
            q_b = _slew_target(th[i + 1], q, lower, upper)
            sweep = q_b - q
            straight = _wrap(th[i + 1] - th[i])
            near = _xy_gap(centre, a, b, dots[i, 0], dots[i, 1]) < radius
            if near or abs(sweep - straight) > 1e-6:
                n = max(2, math.ceil(abs(sweep) / _ARC_STEP))
                arc = np.empty((n - 1, 3))
                for j in range(1, n):
                    s = j / n
                    ang = heading + q + s * sweep
                    r = _maximum(ra + s * (rb - ra), radius)
                    arc[j - 1, 0] = centre[0] + r * math.cos(ang)
                    arc[j - 1, 1] = centre[1] + r * math.sin(ang)
                    arc[j - 1, 2] = a[2] + s * (b[2] - a[2])
                clear = not _hit_any(a, arc[0], lo, hi)
                for j in range(n - 2):
                    clear = clear and not _hit_any(arc[j], arc[j + 1], lo, hi)
                if not (clear and not _hit_any(arc[n - 2], b, lo, hi)):
                    arc = np.empty((0, 3))
            q = q_b
        if m + arc.shape[0] + 1 > out.shape[0]:
            grown = np.empty((2 * (m + arc.shape[0] + 1), 3))
            grown[:m] = out[:m]
            out = grown
        out[m : m + arc.shape[0]] = arc
        m += arc.shape[0]
        out[m] = b
        m += 1
    return out[:m].copy()


def _dijkstra(w: np.ndarray, source: int) -> np.ndarray:
    """Predecessors on shortest paths from ``source`` over a dense weight matrix."""
    n = len(w)
    dist = np.full(n, np.inf)
    dist[source] = 0.0
    prev = np.full(n, -1)
    done = np.zeros(n, dtype=bool)
    for _ in range(n):
        cand = np.where(done, np.inf, dist)
        u = int(np.argmin(cand))
        if not np.isfinite(cand[u]):
            break
        done[u] = True
        alt = dist[u] + w[u]
        better = alt < dist
        dist[better] = alt[better]
        prev[better] = u
    return prev


def _corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    sel = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=bool)
    return np.where(sel[None], hi[:, None, :], lo[:, None, :]).reshape(-1, 3)


@kernel("b1[:, ::1](f8[:, :], f8[:, :], f8[:, :])")
def _inside(p, lo, hi):
    """(n, m): point n strictly inside box m."""
    out = np.zeros((p.shape[0], lo.shape[0]), dtype=np.bool_)
    for i in range(p.shape[0]):
        for m in range(lo.shape[0]):
            out[i, m] = (
                lo[m, 0] < p[i, 0] < hi[m, 0]
                and lo[m, 1] < p[i, 1] < hi[m, 1]
                and lo[m, 2] < p[i, 2] < hi[m, 2]
            )
    return out


_CLEAR, _WALLED, _PORTAL, _PORTAL_OK = 0, -1, 1, 2  # what `_portal_top` found


@kernel("Tuple((f8[::1], i8))(f8[::1], f8[:, :], f8[:, :], f8, f8[:, :], f8[:, :])")
def _portal_top(p, lo, hi, ws_top, lo_c, hi_c):
    """`Planner._portal`'s column: from ``p`` straight up, over the highest of the grown
    boxes ``lo``..``hi`` the point is strictly inside, again from there, until clear
    (at most one box more than there are). Returns the top (at most the workspace's
    ``ws_top``) and what it is: ``_CLEAR`` (``p`` is outside every box), ``_WALLED``
    (no clear point found), ``_PORTAL`` (too high, or the column from ``p`` meets the
    real boxes grown by the clearance alone, ``lo_c``..``hi_c``) or ``_PORTAL_OK``."""
    top = p.copy()
    found = False
    for _ in range(lo.shape[0] + 1):
        high, inside = -np.inf, False
        for m in range(lo.shape[0]):
            if (
                lo[m, 0] < top[0] < hi[m, 0]
                and lo[m, 1] < top[1] < hi[m, 1]
                and lo[m, 2] < top[2] < hi[m, 2]
            ):
                # numpy's max of the boxes' tops: a NaN one wins
                if high == high and (hi[m, 2] > high or hi[m, 2] != hi[m, 2]):
                    high = hi[m, 2]
                inside = True
        if not inside:
            found = True
            break
        top[2] = high + _EPS
    if not found:
        return top, _WALLED
    if top[2] == p[2]:
        return top, _CLEAR
    ok = top[2] <= ws_top + 1e-9
    top[2] = _min2(top[2], ws_top)
    return top, _PORTAL_OK if ok and not _hit_any(p, top, lo_c, hi_c) else _PORTAL


def _simplify(pts: np.ndarray) -> np.ndarray:
    """Drop repeated and collinear interior way points (§6.2.3: as few points as possible)."""
    return pts[_simplified(np.ascontiguousarray(pts, dtype=float))]


@kernel("i8[::1](f8[:, ::1])")
def _simplified(pts):
    """The rows `_simplify` keeps: a point repeating the one before (step ≤ 1e-9) goes,
    then of the rest every interior point where the path goes straight on (u × v ≈ 0
    and u·v ≥ 0 for the steps u in and v out; a neighbour before that was dropped too
    lies on the same line); a single point is kept twice. The sums in numpy's order
    (the vectorised version this replaced)."""
    n = pts.shape[0]
    rows = np.empty(n, dtype=np.int64)
    m = 1
    rows[0] = 0
    for k in range(1, n):
        s0, s1, s2 = pts[k, 0] - pts[k - 1, 0], pts[k, 1] - pts[k - 1, 1], pts[k, 2] - pts[k - 1, 2]
        if math.sqrt(s0 * s0 + s1 * s1 + s2 * s2) > 1e-9:
            rows[m] = k
            m += 1
    if m == 1:
        return np.zeros(2, dtype=np.int64)
    out = np.empty(m, dtype=np.int64)
    out[0] = rows[0]
    kept = 1
    for k in range(1, m - 1):
        a, b, c = rows[k - 1], rows[k], rows[k + 1]
        u0, u1, u2 = pts[b, 0] - pts[a, 0], pts[b, 1] - pts[a, 1], pts[b, 2] - pts[a, 2]
        v0, v1, v2 = pts[c, 0] - pts[b, 0], pts[c, 1] - pts[b, 1], pts[c, 2] - pts[b, 2]
        c0, c1, c2 = u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0
        cross = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        nu = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        nv = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        if cross > 1e-9 * nu * nv or u0 * v0 + u1 * v1 + u2 * v2 < 0:
            out[kept] = b
            kept += 1
    out[kept] = rows[m - 1]
    return out[: kept + 1]


def box_distance(p: np.ndarray, box: Box) -> float:
    """Euclidean distance from a point to a box (0 inside)."""
    d = np.abs(np.asarray(p, dtype=float) - np.asarray(box.center)) - np.asarray(box.half_size)
    return float(np.linalg.norm(np.maximum(d, 0.0)))


def box_push(p: np.ndarray, box: Box) -> tuple[float, np.ndarray]:
    """Distance from ``p`` to ``box`` and the unit direction pointing away from it."""
    c = np.asarray(box.center)
    h = np.asarray(box.half_size)
    q = np.asarray(p, dtype=float)
    nearest = np.clip(q, c - h, c + h)
    away = q - nearest
    dist = float(np.linalg.norm(away))
    if dist > 1e-12:
        return dist, away / dist
    # Inside: push out through the nearest face.
    depth = h - np.abs(q - c)
    k = int(np.argmin(depth))
    n = np.zeros(3)
    n[k] = 1.0 if q[k] >= c[k] else -1.0
    return 0.0, n
