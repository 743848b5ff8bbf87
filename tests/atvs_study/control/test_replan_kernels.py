"""A re-plan's compiled pieces (issue 21 b), each held byte for byte to the code it replaced.

The references are copies of the planner's and the timing's numpy and Python as they were
before (main 2e520ff): the portal's column, the slew around the column and along a path,
the slewing route and its lengths, and `time_path`'s caps. The inputs are random scenes
and paths around a slewing column, with the cases that take each branch: points at the
axis, vertical and short moves, moves the slew range forbids straight, points inside
and on the faces of boxes, signed zeros, NaN and infinities where the old code took them.
"""

from __future__ import annotations

import itertools

import numpy as np

from atvs_study.control import path_caps, planner
from atvs_study.control.planner import (
    _ARC_STEP,
    _EPS,
    Planner,
    _hits,
    _inside,
    _route_lengths,
)
from atvs_study.control.timing import MotionLimits, _numpy_caps
from sims.base import Box, Scene, SlewColumn

# -- the replaced code, as it was ---------------------------------------------------------


def _angle(v):
    return float(np.arctan2(v[1], v[0]))


def _xy_distance(c, a, b):
    """Horizontal distance from point ``c`` to the segment a→b."""
    d = b[:2] - a[:2]
    dd = float(d @ d)
    t = 0.0 if dd == 0 else min(max(float((c - a[:2]) @ d) / dd, 0.0), 1.0)
    return float(np.hypot(*(a[:2] + t * d - c)))


def _old_wrap(a):
    return float(np.pi - (np.pi - a) % (2 * np.pi))


def _old_slew_target(theta, q, lower, upper):
    base = q + _old_wrap(theta - q)
    candidates = [base + k * 2 * np.pi for k in (-1, 0, 1)]
    inside = [c for c in candidates if lower - 1e-9 <= c <= upper + 1e-9]
    if not inside:
        return min(max(base, lower), upper)
    return min(inside, key=lambda c: abs(c - q))


def _old_slew_toward(self, p, q):
    col = self.scene.slew
    theta = _angle(p[:2] - np.array(col.center)) - col.heading
    return _old_slew_target(theta, q, col.lower, col.upper)


def _old_portal(self, p, lo, hi):
    top = p.copy()
    for _ in range(len(lo) + 1):
        inside = _inside(top[None], lo, hi)[0]
        if not inside.any():
            break
        top[2] = hi[inside, 2].max() + _EPS
    else:
        return None, False
    if top[2] == p[2]:
        return None, True
    ok = top[2] <= self._ws_hi[2] + 1e-9
    top[2] = min(top[2], self._ws_hi[2])
    c = self.config.clearance
    ok = ok and not _hits(p[None], top[None], self._lo - c, self._hi + c).any()
    return top, bool(ok)


def _old_around_column(self, pts, slew, lo, hi):
    col = self.scene.slew
    centre = np.array(col.center)
    out = [pts[0]]
    q = slew
    for a, b in itertools.pairwise(pts):
        ra, rb = float(np.hypot(*(a[:2] - centre))), float(np.hypot(*(b[:2] - centre)))
        if float(np.hypot(*(b[:2] - a[:2]))) < 0.1 or min(ra, rb) < 1e-6:
            out.append(b)
            continue
        th_a = _angle(a[:2] - centre) - col.heading
        th_b = _angle(b[:2] - centre) - col.heading
        q_b = _old_slew_toward(self, b, q)
        sweep = q_b - q
        straight = _old_wrap(th_b - th_a)
        near = _xy_distance(centre, a, b) < col.radius
        if near or abs(sweep - straight) > 1e-6:
            n = max(2, int(np.ceil(abs(sweep) / _ARC_STEP)))
            s = np.arange(1, n)[:, None] / n
            ang = col.heading + q + s[:, 0] * sweep
            r = np.maximum(ra + s[:, 0] * (rb - ra), col.radius)
            arc = np.column_stack(
                [
                    centre[0] + r * np.cos(ang),
                    centre[1] + r * np.sin(ang),
                    a[2] + s[:, 0] * (b[2] - a[2]),
                ]
            )
            legs = np.vstack([a, arc])
            if not _hits(legs, np.vstack([arc, b]), lo, hi).any():
                out.extend(arc)
        out.append(b)
        q = q_b
    return np.array(out)


def _old_slew_angle(self, pts, slew):
    col = self.scene.slew
    q = slew
    for b in pts[1:]:
        if float(np.hypot(b[0] - col.center[0], b[1] - col.center[1])) > 1e-6:
            q = _old_slew_toward(self, b, q)
    return q


def _old_route(self, a, b, slew):
    col = self.scene.slew
    step = self.config.step
    centre = np.array(col.center)
    ra, rb = float(np.hypot(*(a[:2] - centre))), float(np.hypot(*(b[:2] - centre)))
    qa = _old_slew_toward(self, a, slew) if ra > 1e-6 else slew
    qb = _old_slew_toward(self, b, qa) if rb > 1e-6 else qa
    length = abs(qb - qa) * max(ra, rb) + abs(rb - ra)
    n = max(2, int(np.ceil(length / step)) + 1)
    f = np.linspace(0.0, 1.0, n)
    ang = col.heading + qa + f * (qb - qa)
    r = ra + f * (rb - ra)
    inner = (f > 0) & (f < 1)
    r = np.where(inner, np.maximum(r, col.radius), r)
    xy = np.column_stack([centre[0] + r * np.cos(ang), centre[1] + r * np.sin(ang)])
    xy[0], xy[-1] = a[:2], b[:2]
    return xy


def _old_route_lengths(xy):
    return np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))))


# -- random scenes around a slewing column ------------------------------------------------


def _column_planner(rng: np.random.Generator) -> Planner:
    """A slewing column somewhere (heading and slew range random, ±190° among them)
    among a few boxes, in a workspace that clips some of the points drawn."""
    lim = float(rng.choice([np.radians(190), np.radians(120), np.pi]))
    column = SlewColumn(
        center=tuple(rng.uniform(-1.0, 1.0, 2)),
        radius=float(rng.uniform(0.5, 2.5)),
        joint="slew",
        lower=-lim,
        upper=float(rng.choice([lim, 0.5 * lim])),
        heading=float(rng.choice([0.0, 0.3, -2.0])),
    )
    boxes = tuple(
        Box(
            name=f"b{i}",
            center=tuple(rng.uniform(-6, 6, 3)),
            half_size=tuple(rng.uniform(0.1, 1.2, 3)),
        )
        for i in range(int(rng.integers(0, 8)))
    )
    ws = Box(name="ws", center=(0.0, 0.0, 3.0), half_size=(8.0, 8.0, float(rng.uniform(2.0, 4.0))))
    return Planner(Scene(regions=(), obstacles=boxes, workspace=ws, slew=column))


def _column_path(rng: np.random.Generator, column: SlewColumn) -> np.ndarray:
    """2–6 way points around the column: some at the axis, some straight above the one
    before (vertical moves) or within 0.1 m of it, the rest anywhere around."""
    n = int(rng.integers(1, 7))
    pts = []
    for _ in range(n):
        r = float(
            rng.choice([0.0, rng.uniform(0.2, 8.0), rng.uniform(2.0, 6.0)], p=[0.05, 0.45, 0.5])
        )
        th = float(rng.uniform(-np.pi, np.pi))
        p = np.array(
            [
                column.center[0] + r * np.cos(th),
                column.center[1] + r * np.sin(th),
                rng.uniform(0.0, 6.0),
            ]
        )
        if pts and rng.random() < 0.25:
            p[:2] = pts[-1][:2] + rng.choice([0.0, 0.05]) * rng.normal(size=2)
        pts.append(p)
    return np.array(pts)


def _same(x, y) -> bool:
    return np.asarray(x).tobytes() == np.asarray(y).tobytes() and np.shape(x) == np.shape(y)


def test_the_slew_around_the_column_and_along_a_path_is_the_python_one() -> None:
    rng = np.random.default_rng(41)
    swung = 0
    for _ in range(1500):
        p = _column_planner(rng)
        col = p.scene.slew
        lo, hi, _ = p._grown(planner.Carried(below=float(rng.uniform(0, 2)), radius=0.3))
        pts = _column_path(rng, col)
        slew = float(
            rng.choice([rng.uniform(col.lower, col.upper), col.lower, col.upper, 0.0, -0.0])
        )
        got = p._around_column(pts, slew, lo, hi)
        want = _old_around_column(p, pts, slew, lo, hi)
        assert _same(got, want)
        swung += len(got) > len(pts)
        got_q = p._slew_angle(pts, slew)
        want_q = _old_slew_angle(p, pts, slew)
        assert np.float64(got_q).tobytes() == np.float64(want_q).tobytes()
    assert swung > 100  # arcs were taken, not only straight moves


def test_the_slewing_route_and_its_lengths_are_numpys() -> None:
    rng = np.random.default_rng(42)
    for _ in range(1500):
        p = _column_planner(rng)
        pts = _column_path(rng, p.scene.slew)
        a, b = pts[0], pts[-1]
        slew = float(rng.uniform(p.scene.slew.lower, p.scene.slew.upper))
        xy = p._route(a, b, slew)
        assert _same(xy, _old_route(p, a, b, slew))
        assert _same(_route_lengths(xy), _old_route_lengths(xy))
    # lengths of zero, signed-zero, repeated, infinite and NaN steps; one sample, none
    odd = np.array(
        [
            [0.0, -0.0],
            [0.0, 0.0],
            [1e-300, 0.0],
            [3.0, 4.0],
            [3.0, 4.0],
            [np.inf, 1.0],
            [np.nan, 0.0],
            [1.0, 1.0],
        ]
    )
    for k in range(len(odd) + 1):
        assert _same(_route_lengths(odd[:k]), _old_route_lengths(odd[:k]))


def test_the_slew_target_is_the_python_one() -> None:
    rng = np.random.default_rng(43)
    limits = [(-np.radians(190), np.radians(190)), (-np.pi, np.pi), (-1.0, 0.5)]
    values = [*rng.uniform(-12.0, 12.0, 3000), 0.0, -0.0, np.pi, -np.pi, 2 * np.pi, 1e-17, -1e-17]
    for theta in values:
        for lower, upper in limits:
            for q in (rng.uniform(lower, upper), lower, upper, upper + 1e-9, 0.0, -0.0):
                got = planner._slew_target(float(theta), float(q), lower, upper)
                want = _old_slew_target(float(theta), float(q), lower, upper)
                assert np.float64(got).tobytes() == np.float64(want).tobytes()
    # compiled, as `_swung`, `_slew_along` and `_slew_route` take it in
    for theta, q in zip(values[:300], rng.uniform(-3.5, 3.5, 300), strict=True):
        pts = np.array([[0.0, 0.0, 0.0], [np.cos(theta), np.sin(theta), 0.0]])
        p = Planner(
            Scene(
                regions=(),
                obstacles=(),
                workspace=Box(name="ws", center=(0, 0, 0), half_size=(9, 9, 9)),
                slew=SlewColumn(
                    center=(0.0, 0.0),
                    radius=0.5,
                    joint="s",
                    lower=-np.radians(190),
                    upper=np.radians(190),
                ),
            )
        )
        assert (
            np.float64(p._slew_angle(pts, float(q))).tobytes()
            == np.float64(_old_slew_angle(p, pts, float(q))).tobytes()
        )


def test_the_portal_column_is_the_numpy_one() -> None:
    rng = np.random.default_rng(44)
    kinds = set()
    for _ in range(2000):
        p = _column_planner(rng)
        body = planner.Carried(
            below=float(rng.uniform(0.0, 2.0)), radius=float(rng.uniform(0.0, 0.5))
        )
        lo, hi, _ = p._grown(body)
        if len(lo) and rng.random() < 0.5:
            m = int(rng.integers(len(lo)))
            # inside a box, on its faces, just under its top, at the workspace's top
            q = rng.uniform(lo[m], hi[m])
            choice = int(rng.integers(4))
            if choice == 1:
                q[0] = lo[m, 0]
            elif choice == 2:
                q[2] = np.nextafter(hi[m, 2], -np.inf)
            elif choice == 3:
                q[2] = p._ws_hi[2]
        else:
            q = rng.uniform(-8.0, 8.0, 3)
        q = p.clip(q)
        got, want = p._portal(q, lo, hi), _old_portal(p, q, lo, hi)
        assert (got[0] is None) == (want[0] is None) and got[1] == want[1]
        if got[0] is not None:
            assert _same(got[0], want[0])
        kinds.add((got[0] is None, got[1]))
    assert kinds == {(True, True), (False, True), (False, False)}
    # NaN, ±inf and signed zeros where the numpy took them
    p = _column_planner(np.random.default_rng(5))
    lo, hi = np.array([[-1.0, -1.0, -1.0]]), np.array([[1.0, 1.0, np.inf]])
    for q in (
        [0.0, -0.0, 0.0],
        [np.nan, 0.0, 0.0],
        [0.0, 0.0, -np.inf],
        [0.5, 0.5, 0.5],
        [-0.0, 0.0, -0.0],
    ):
        q = np.array(q)
        got, want = p._portal(q, lo, hi), _old_portal(p, q, lo, hi)
        assert got[1] == want[1] and (got[0] is None) == (want[0] is None)
        if got[0] is not None:
            assert _same(got[0], want[0])
    nan_top = np.array([[1.0, 1.0, np.nan]])  # a NaN top: numpy's max takes it
    q = np.array([0.0, 0.0, 0.0])
    got, want = p._portal(q, lo, nan_top), _old_portal(p, q, lo, nan_top)
    assert got[1] == want[1] and (got[0] is None) == (want[0] is None)


# -- time_path's caps ---------------------------------------------------------------------


def _limits(rng, m):
    return MotionLimits(
        velocity=rng.uniform(0.2, 1.0, m),
        acceleration=rng.uniform(0.5, 3.0, m),
        jerk=rng.uniform(1.0, 20.0, m),
    )


def _path(rng):
    n = int(rng.integers(2, 90))
    s = np.linspace(0.0, float(rng.choice([0.2, 0.15, 1e-3])) * (n - 1), n)
    m = int(rng.choice([1, 3, 4]))
    q = np.cumsum(rng.normal(0.0, 0.05, (n, m)), axis=0)
    q[:, rng.random(m) < 0.25] = 0.3
    if rng.random() < 0.3:
        q[:, 0] = 1e-12 * np.arange(n)
    tip = np.cumsum(rng.normal(0.0, 0.2, (n, 3)), axis=0)
    if rng.random() < 0.2:
        tip[:] = tip[0]  # no curvature anywhere
    return s, q, tip


def _caps_equal(got, want) -> bool:
    return _same(got[0], want[0]) and all(
        np.float64(x).tobytes() == np.float64(y).tobytes()
        for x, y in zip(got[1:], want[1:], strict=True)
    )


def test_the_compiled_caps_are_the_numpy_caps() -> None:
    rng = np.random.default_rng(45)
    for _ in range(800):
        s, q, tip = _path(rng)
        lim = _limits(rng, q.shape[1])
        lims = (lim.velocity, lim.acceleration, lim.jerk)
        window = float(rng.choice([0.0, 0.1, 0.3, 0.75, 3.0]))
        kw = {
            "tip_speed": float(rng.choice([1.5, 0.4])),
            "tip_accel": float(rng.choice([0.0, 0.8, 3.0])),
            "swing": float(rng.choice([0.0, 1e-4, 2.3])),
        }
        got = path_caps.compiled_caps(s, q, tip, lims, window, **kw)
        assert got is not None and _caps_equal(got, _numpy_caps(s, q, tip, lims, window, **kw))


def test_the_compiled_caps_take_numpys_nan_infinities_and_signed_zeros() -> None:
    rng = np.random.default_rng(46)
    n = 12
    s = np.linspace(0.0, 2.2, n)
    lim = _limits(rng, 3)
    lims = (lim.velocity, lim.acceleration, lim.jerk)
    kw = {"tip_speed": 1.5, "tip_accel": 0.8, "swing": 2.0}
    base_q = np.cumsum(rng.normal(0.0, 0.05, (n, 3)), axis=0)
    base_tip = np.cumsum(rng.normal(0.0, 0.2, (n, 3)), axis=0)
    for where, value in itertools.product(
        [(0, 0), (5, 1), (n - 1, 2)], [np.nan, np.inf, -np.inf, -0.0, 1e300]
    ):
        for target in ("q", "tip"):
            q, tip = base_q.copy(), base_tip.copy()
            (q if target == "q" else tip)[where] = value
            with np.errstate(all="ignore"):
                want = _numpy_caps(s, q, tip, lims, 0.3, **kw)
            got = path_caps.compiled_caps(s, q, tip, lims, 0.3, **kw)
            assert _caps_equal(got, want), (where, value, target)
    # infinite limits, a tip speed of −0 and of NaN
    inf_lims = (np.full(3, np.inf), lim.acceleration, np.full(3, np.inf))
    # (no tip acceleration: every cap 0, met by a tip speed of −0, the second of equals)
    for lims_, speed, accel in ((inf_lims, 1.5, 0.8), (lims, -0.0, 0.0), (lims, np.nan, 0.8)):
        kw2 = {**kw, "tip_speed": speed, "tip_accel": accel}
        with np.errstate(all="ignore"):
            want = _numpy_caps(s, base_q, base_tip, lims_, 0.3, **kw2)
        assert _caps_equal(path_caps.compiled_caps(s, base_q, base_tip, lims_, 0.3, **kw2), want)


def test_paths_the_kernels_do_not_take_are_left_to_the_numpy() -> None:
    rng = np.random.default_rng(47)
    s, q, tip = _path(rng)
    lim = _limits(rng, q.shape[1])
    lims = (lim.velocity, lim.acceleration, lim.jerk)
    kw = {"tip_speed": 1.5, "tip_accel": 0.8, "swing": 2.0}
    uneven = s.copy()
    uneven[1] += 0.01
    for args in (
        (uneven, q, tip),  # unevenly spaced: np.gradient with the coordinates
        (s, q, None),  # no tip samples
        (s[:1], q[:1], tip[:1]),  # one sample
        (np.zeros(len(s)), q, tip),  # no length
        (s.astype(np.float32), q, tip),
        (np.where(np.arange(len(s)) == 3, np.nan, s), q, tip),
    ):
        assert path_caps.compiled_caps(*args, lims, 0.3, **kw) is None
    assert path_caps._even_step(s) == s[1] - s[0]


# -- joint_path's samples ---------------------------------------------------------------


def _old_samples(points, cum, n):
    s = np.linspace(0.0, float(cum[-1]), n)
    return s, np.column_stack([np.interp(s, cum, points[:, k]) for k in range(3)])


def test_the_resampled_path_is_linspace_and_interp() -> None:
    rng = np.random.default_rng(48)
    for _ in range(1500):
        k = int(rng.integers(1, 12))
        pts = np.cumsum(
            rng.normal(0.0, 1.0, (k, 3))
            * rng.choice([0.0, 1e-12, 1.0], (k, 1), p=[0.15, 0.05, 0.8]),
            axis=0,
        )
        cum = planner.arc_lengths(pts)
        n = int(rng.choice([2, 3, int(rng.integers(2, 120))]))
        s, p = path_caps._resampled(pts, cum, n)
        want_s, want_p = _old_samples(pts, cum, n)
        assert _same(s, want_s) and _same(p, want_p)
    # no length, a length of −0 (a NaN way point spreads NaN), denormal steps
    for pts, cum in (
        (np.zeros((2, 3)), np.array([0.0, 0.0])),
        (np.zeros((2, 3)), np.array([0.0, -0.0])),
        (
            np.array([[0.0, 0.0, 0.0], [np.nan, 1.0, 2.0], [1.0, 1.0, 1.0]]),
            np.array([0.0, 1.0, 2.0]),
        ),
        (np.ones((3, 3)), np.array([0.0, 5e-324, 1e-323])),
        (np.ones((1, 3)), np.array([0.0])),
    ):
        for n in (2, 3, 7):
            s, p = path_caps._resampled(pts, cum, n)
            want_s, want_p = _old_samples(pts, cum, n)
            assert _same(s, want_s) and _same(p, want_p)


def test_the_compiled_arc_lengths_are_numpys() -> None:
    from atvs_study.control.trajectory import arc_lengths

    def old(path):
        return np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))))

    rng = np.random.default_rng(50)
    for _ in range(2000):
        k = int(rng.integers(0, 40))
        scale = np.exp(rng.uniform(-30.0, 30.0, (k, 3)))
        path = np.cumsum(rng.normal(size=(k, 3)) * scale * (rng.random((k, 1)) < 0.9), axis=0)
        assert _same(arc_lengths(path), old(path))
    odd = np.array(
        [
            [0.0, -0.0, 0.0],
            [-0.0, 0.0, -0.0],
            [np.inf, 0.0, 1.0],
            [np.nan, 1.0, 2.0],
            [1.0, 2.0, 3.0],
            [1e308, 1e308, 0.0],
            [-1e308, 0.0, 0.0],
        ]
    )
    for i, j in itertools.combinations(range(len(odd) + 1), 2):
        with np.errstate(all="ignore"):
            assert _same(arc_lengths(odd[i:j]), old(odd[i:j]))
    frozen = np.cumsum(rng.normal(size=(9, 3)), axis=0)
    frozen.flags.writeable = False  # a plan's points may be read-only
    assert _same(arc_lengths(frozen), old(frozen))
    planar = rng.normal(size=(6, 2))  # not 3-D: the numpy
    assert _same(arc_lengths(planar), old(planar))


def test_the_distance_from_the_axis_is_xy_distances_given_its_products() -> None:
    """`_xy_gap` (compiled, as `_swung` takes it in) against `_xy_distance`, whose two
    products it is handed: moves past, onto and away from the point, of no length."""
    import numba

    from sims import jit as sims_jit

    sims_jit.load()
    gap = numba.njit(cache=False)(planner._xy_gap)
    rng = np.random.default_rng(51)
    c = rng.normal(size=(4000, 2)) * 3.0
    a = rng.normal(size=(4000, 3)) * 4.0
    b = a + rng.normal(size=(4000, 3)) * rng.choice([0.0, 1e-9, 1.0, 5.0], (4000, 1))
    b[::7, :2] = c[::7]  # ending on the point
    for ci, ai, bi in zip(c, a, b, strict=True):
        d = bi[:2] - ai[:2]
        got = gap(ci, ai, bi, float(d @ d), float((ci - ai[:2]) @ d))
        assert np.float64(got).tobytes() == np.float64(_xy_distance(ci, ai, bi)).tobytes()
