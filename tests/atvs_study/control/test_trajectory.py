"""Polyline utilities and the follow-the-carrot tracker (thesis alg. 3) as pure functions."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from atvs_study.control.trajectory import (
    SpeedProfile,
    _search_right,
    _segment_of,
    arc_lengths,
    clamp,
    closest_point,
    follow_the_carrot,
    length,
    point_at,
    segments,
    tangent_at,
)

L_PATH = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 2.0], [4.0, 0.0, 2.0]])  # up 2, across 4


def test_arc_length_point_and_tangent():
    assert_allclose(arc_lengths(L_PATH), [0.0, 2.0, 6.0])
    assert length(L_PATH) == 6.0
    assert_allclose(point_at(L_PATH, 1.0), [0, 0, 1])
    assert_allclose(point_at(L_PATH, 3.5), [1.5, 0, 2])
    assert_allclose(point_at(L_PATH, 99.0), [4, 0, 2])  # clamped
    assert_allclose(point_at(L_PATH, -1.0), [0, 0, 0])
    assert_allclose(tangent_at(L_PATH, 0.5), [0, 0, 1])
    assert_allclose(tangent_at(L_PATH, 5.0), [1, 0, 0])


def test_closest_point_and_its_window():
    c, s = closest_point(L_PATH, np.array([2.0, 0.0, 3.0]))
    assert_allclose(c, [2, 0, 2])
    assert s == pytest.approx(4.0)
    # A path that doubles back: without a window the far branch wins, with one it does not.
    back = np.array([[0.0, 0, 0], [4.0, 0, 0], [4.0, 0, 1], [0.0, 0, 1]])
    p = np.array([1.0, 0.0, 0.6])
    _, s_free = closest_point(back, p)
    _, s_win = closest_point(back, p, s_min=0.0, s_max=2.0)
    assert s_free == pytest.approx(8.0)  # on the returning branch at z = 1
    assert s_win == pytest.approx(1.0)  # on the first branch at z = 0


def test_closest_point_with_kept_segments_is_bit_identical():
    # `Plan.segments` is a cache: with it, closest_point must give the very same bits
    rng = np.random.default_rng(7)
    for _ in range(300):
        path = np.round(rng.normal(size=(int(rng.integers(1, 7)), 3)), int(rng.integers(0, 3)))
        if len(path) > 2:
            path[1] = path[0]  # a zero-length segment
        cum = arc_lengths(path)
        p = path[int(rng.integers(len(path)))] if rng.random() < 0.3 else rng.normal(size=3)
        lo, hi = np.sort(rng.normal(size=2) * 3)
        c0, s0 = closest_point(path, p, s_min=lo, s_max=hi, cum=cum)
        c1, s1 = closest_point(path, p, s_min=lo, s_max=hi, segs=segments(path, cum))
        assert c0.tobytes() == c1.tobytes() and repr(s0) == repr(s1)


def test_kept_feet_are_the_einsum_of_the_point_asked_for():
    # `Segments.feet` keeps the last point's answer: the progress and the tracker share it,
    # so it must be the einsum of exactly that point (±0 and NaN are other bytes, another
    # point), and a tracker step after a progress step gives the bits of a fresh path
    rng = np.random.default_rng(35)
    path = np.round(rng.normal(size=(9, 3)), 2)
    segs = segments(path)
    for p in (
        rng.normal(size=3),
        np.array([0.0, 0.0, 0.0]),
        np.array([-0.0, 0.0, 0.0]),
        np.array([np.nan, 1.0, 2.0]),
        np.array([np.inf, -np.inf, 0.0]),
        path[3].copy(),
    ):
        for q in (p, p.copy(), rng.normal(size=3), p):
            want = np.einsum("ij,ij->i", q - segs.a, segs.d)
            assert segs.feet(q).tobytes() == want.tobytes()
    prof = SpeedProfile(cruise=0.5)
    for _ in range(200):
        p = rng.normal(size=3)
        kept = segments(path)
        closest_point(path, p, s_min=-1.0, s_max=3.0, segs=kept)
        a = follow_the_carrot(path, p, profile=prof, s_hint=1.0, segs=kept)
        b = follow_the_carrot(path, p, profile=prof, s_hint=1.0, segs=segments(path))
        assert a.velocity.tobytes() == b.velocity.tobytes() and a.s == b.s


def _numpy_closest_point(path, p, s_min, s_max):
    """`closest_point` as numpy computed it before the compiled `_closest` (issue 21)."""
    if len(path) == 1:
        return path[0].copy(), 0.0
    segs = segments(path)
    s_min, s_max = max(float(s_min), 0.0), min(float(s_max), segs.total)
    s_min = min(s_min, s_max)
    a, d, c0 = segs.a, segs.d, segs.c0
    f = np.where(segs.pos, np.einsum("ij,ij->i", p - a, d) / segs.dd_safe, 0.0)
    window = np.array([[s_min], [s_max]])
    lo, hi = np.clip(np.where(segs.good, (window - c0) / segs.seg_safe, 0.0), 0.0, 1.0)
    inside = (segs.c1 >= s_min) & (c0 <= s_max)
    f = np.clip(f, lo, hi)
    pts = a + f[:, None] * d
    r = pts - p
    dist = np.where(inside, np.sqrt(np.add.reduce(r * r, axis=1)), np.inf)
    i = int(dist.argmin())
    return pts[i].copy(), float(c0[i] + f[i] * segs.seg[i])


def test_compiled_closest_point_is_bit_identical_to_numpy():
    rng = np.random.default_rng(21)
    for _ in range(500):
        path = np.round(rng.normal(size=(int(rng.integers(1, 40)), 3)), int(rng.integers(0, 3)))
        if len(path) > 3:
            path[2] = path[1]  # a zero-length segment
        p = path[int(rng.integers(len(path)))] if rng.random() < 0.3 else rng.normal(size=3)
        lo, hi = np.sort(rng.normal(size=2) * 3)
        if rng.random() < 0.2:
            lo, hi = hi, lo  # an empty window
        c0, s0 = _numpy_closest_point(path, p, lo, hi)
        c1, s1 = closest_point(path, p, s_min=lo, s_max=hi)
        assert c0.tobytes() == c1.tobytes() and repr(s0) == repr(s1)


def test_speed_profile_ramps_up_cruises_and_stops():
    prof = SpeedProfile(cruise=0.5, accel=0.5, decel=0.5, start_fraction=0.2, settle=0.3)
    assert prof.speed(0.0, 10.0) == pytest.approx(0.1)
    assert prof.speed(0.1, 10.0) == pytest.approx(np.sqrt(0.01 + 0.1))
    assert prof.speed(5.0, 5.0) == pytest.approx(0.5)
    assert prof.speed(5.0, 0.16) == pytest.approx(0.4)  # sqrt(2·0.5·0.16)
    assert prof.speed(5.0, 0.03) == pytest.approx(0.1)  # linear settle: 0.03 / 0.3
    assert prof.speed(5.0, 0.0) == 0.0
    assert prof.speed(5.0, 5.0, scale=2.0) == pytest.approx(1.0)


def test_carrot_on_the_path_points_along_it():
    prof = SpeedProfile(cruise=0.5)
    c = follow_the_carrot(L_PATH, np.array([1.0, 0, 2.0]), profile=prof, lookahead_min=0.3)
    assert c.deviation == pytest.approx(0.0)
    assert_allclose(c.carrot, [1.3, 0, 2])
    assert_allclose(c.velocity, [0.5, 0, 0])


def test_lookahead_grows_with_deviation_and_velocity_returns_to_the_path():
    prof = SpeedProfile(cruise=0.5)
    kw = {"profile": prof, "lookahead_min": 0.3, "lookahead_gain": 1.5}
    near = follow_the_carrot(L_PATH, np.array([1.0, 0, 2.2]), **kw)
    far = follow_the_carrot(L_PATH, np.array([1.0, 0, 2.8]), **kw)
    assert near.lookahead == pytest.approx(0.3 + 1.5 * 0.2)
    assert far.lookahead == pytest.approx(0.3 + 1.5 * 0.8)
    assert_allclose(far.carrot, [1.0 + 1.5, 0, 2])
    assert far.velocity[2] < 0 and far.velocity[0] > 0  # back down toward the path, onward
    assert np.linalg.norm(far.velocity) == pytest.approx(0.5)


def test_negative_direction_backs_up_along_the_path():
    prof = SpeedProfile(cruise=0.5)
    c = follow_the_carrot(L_PATH, np.array([2.0, 0, 2.0]), profile=prof, direction=-1.0)
    assert_allclose(c.carrot, [1.7, 0, 2])
    assert_allclose(c.velocity, [-0.5, 0, 0])
    still = follow_the_carrot(L_PATH, np.array([2.0, 0, 2.0]), profile=prof, direction=0.0)
    assert_allclose(still.velocity, 0.0)


def test_speed_goes_to_zero_at_the_end_of_the_path():
    prof = SpeedProfile(cruise=0.5, accel=0.5, decel=0.5, settle=0.3)
    speeds = [
        np.linalg.norm(follow_the_carrot(L_PATH, np.array([x, 0, 2.0]), profile=prof).velocity)
        for x in (2.0, 3.5, 3.9, 3.99, 4.0)
    ]
    assert speeds[0] == pytest.approx(0.5)
    assert speeds[1] == pytest.approx(0.5)  # sqrt(2·0.5·0.5) = 0.707 > cruise
    assert speeds[2] == pytest.approx(min(np.sqrt(0.1), 0.1 / 0.3))
    assert speeds[3] == pytest.approx(0.01 / 0.3)
    assert speeds[4] == 0.0


def test_the_end_loop_caps_a_timed_speed_that_has_not_come_down_at_the_end():
    """Issue 24: a timed speed of 0.3 m/s with the tip 1 cm from the end drove the tip
    across the end point and back every period; with ``end_loop`` the final linear
    approach (to_go / settle) caps it, and the creep still presses the tip on."""
    path = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    profile = SpeedProfile(cruise=1.0, accel=1.0, decel=1.0, start_fraction=0.15, settle=0.3)
    tip = np.array([0.99, 0.0, 0.0])
    old = follow_the_carrot(path, tip, profile=profile, speed=0.3)
    new = follow_the_carrot(path, tip, profile=profile, speed=0.3, end_loop=True)
    np.testing.assert_allclose(old.velocity, [0.3, 0.0, 0.0])
    np.testing.assert_allclose(new.velocity, [0.01 / 0.3, 0.0, 0.0])
    # far from the end the timed speed is kept
    mid = np.array([0.5, 0.0, 0.0])
    far = follow_the_carrot(path, mid, profile=profile, speed=0.3, end_loop=True)
    np.testing.assert_allclose(far.velocity, [0.3, 0.0, 0.0])


def _numpy_point_at(path, s, cum):
    """`point_at` as numpy computed it before the compiled `_point_at` (issue 21)."""
    s = clamp(float(s), 0.0, float(cum[-1]))
    i = min(max(int(cum.searchsorted(s, side="right")) - 1, 0), len(cum) - 2)
    seg = cum[i + 1] - cum[i]
    f = 0.0 if seg <= 0 else (s - cum[i]) / seg
    return path[i] + f * (path[i + 1] - path[i])


def _numpy_tangent_at(path, s, cum):
    s = clamp(float(s), 0.0, float(cum[-1]))
    i = min(max(int(cum.searchsorted(s, side="right")) - 1, 0), len(cum) - 2)
    for j in [*range(i, len(path) - 1), *range(i - 1, -1, -1)]:
        d = path[j + 1] - path[j]
        n = float(np.linalg.norm(d))
        if n > 1e-12:
            return d / n
    return np.zeros(3)


def random_paths(rng, count):
    """Paths of 2–30 points, rounded so that some points repeat (zero-length segments,
    a whole path of one point repeated), with the progress to read them at: their ends,
    their vertices, between them, beyond both ends, NaN."""
    for _ in range(count):
        path = np.round(rng.normal(size=(int(rng.integers(2, 30)), 3)), int(rng.integers(0, 3)))
        if len(path) > 3:
            path[2] = path[1]
        if rng.random() < 0.05:
            path[:] = path[0]
        cum = arc_lengths(path)
        if rng.random() < 0.5:  # as a `Plan` keeps them
            path.flags.writeable = cum.flags.writeable = False
        ss = [*cum, *rng.uniform(-1.0, cum[-1] + 1.0, 10), -0.0, np.nan, np.inf, -np.inf]
        yield path, cum, ss


def test_compiled_point_and_tangent_are_bit_identical_to_numpy():
    rng = np.random.default_rng(34)
    for path, cum, ss in random_paths(rng, 400):
        for s in ss:
            with np.errstate(invalid="ignore"):
                want_p, want_t = _numpy_point_at(path, s, cum), _numpy_tangent_at(path, s, cum)
            assert point_at(path, s, cum=cum).tobytes() == want_p.tobytes()
            assert tangent_at(path, s, cum=cum).tobytes() == want_t.tobytes()
        # a path that is not contiguous (every other point of a longer one) reads the same
        wide = np.repeat(path, 2, axis=0)[::2]
        assert point_at(wide, ss[1], cum=cum).tobytes() == point_at(path, ss[1], cum=cum).tobytes()


def test_the_compiled_search_is_numpys_searchsorted():
    rng = np.random.default_rng(35)
    for _ in range(300):
        a = np.sort(np.round(rng.uniform(-2.0, 2.0, int(rng.integers(0, 12))), 1))  # ties
        if rng.random() < 0.2:
            a = np.concatenate([a, [np.nan, np.nan]])  # numpy sorts NaN last
        for x in [*a, *rng.uniform(-2.5, 2.5, 6), np.nan, np.inf, -np.inf, -0.0]:
            assert _search_right(a, float(x)) == int(np.searchsorted(a, x, side="right"))
            if len(a) >= 2 and not np.isnan(a).any():
                want = min(max(int(np.searchsorted(a, x, side="right")) - 1, 0), len(a) - 2)
                assert _segment_of(a, float(x)) == want


def _python_speed(prof, s_from_start, to_go, scale=1.0):
    """`SpeedProfile.speed` as Python computed it before it was shared with a kernel."""
    cruise = prof.cruise * max(scale, 0.0)
    v0 = prof.start_fraction * cruise
    up = np.sqrt(v0 * v0 + 2.0 * prof.accel * max(s_from_start, 0.0))
    to_go = max(to_go, 0.0)
    down = min(np.sqrt(2.0 * prof.decel * to_go), to_go / prof.settle)
    return float(min(cruise, up, down))


def _python_carrot(path, p, prof, la_min, la_gain, s_hint, window, direction, tb, speed, end):
    """`follow_the_carrot` as numpy and Python computed it before the compiled `_carrot`
    (issue 21), on the numpy references of the functions it called; returns its fields."""
    cum = arc_lengths(path)
    total = float(cum[-1])
    if s_hint is None:
        c, s = _numpy_closest_point(path, p, -np.inf, np.inf)
    else:
        w = window + float(np.linalg.norm(_numpy_point_at(path, s_hint, cum) - p))
        c, s = _numpy_closest_point(path, p, s_hint - w, s_hint + w)
    e = float(np.linalg.norm(c - p))
    lookahead = la_min + la_gain * e
    forward = direction >= 0
    s_carrot = min(s + lookahead, total) if forward else max(s - lookahead, 0.0)
    target = _numpy_point_at(path, s_carrot, cum)
    delta = target - p
    dist = float(np.linalg.norm(delta))
    to_go = (total - s) if forward else s
    at_end = s_carrot >= total - 1e-12 if forward else s_carrot <= 1e-12
    if at_end:
        to_go = dist
    travelled = s + tb if forward else total - s
    profiled = speed is None
    if speed is None:
        speed = _python_speed(prof, travelled, to_go, abs(direction))
    elif at_end:
        creep = prof.start_fraction * prof.cruise
        settle = to_go / prof.settle
        speed = max(min(speed, settle) if end else speed, min(settle, creep))
    v = delta / dist * speed if dist > 1e-9 else np.zeros(3)
    return (v, c, target, s, e, lookahead), (at_end, forward, profiled, dist > 1e-9)


def test_the_compiled_speed_profile_is_the_python_one():
    rng = np.random.default_rng(36)
    edge = [0.0, -0.0, 1e-300, -1.0, np.inf]
    for _ in range(3000):
        prof = SpeedProfile(
            cruise=float(rng.choice([0.0, rng.uniform(0, 2)])),
            accel=float(rng.uniform(0.05, 2)),
            decel=float(rng.uniform(0.05, 2)),
            start_fraction=float(rng.uniform(0, 0.5)),
            settle=float(rng.uniform(0.05, 1)),
        )
        s0, to_go = (float(rng.choice([*edge, *rng.uniform(-1, 10, 5)])) for _ in range(2))
        scale = float(rng.choice([1.0, 0.0, -0.0, -0.5, rng.uniform(0, 2)]))
        want = _python_speed(prof, s0, to_go, scale)
        assert repr(prof.speed(s0, to_go, scale)) == repr(want)


def test_the_compiled_tracker_is_bit_identical_to_the_numpy_one():
    rng = np.random.default_rng(37)
    seen = {}
    for path, cum, ss in random_paths(rng, 300):
        segs = segments(path, cum)
        for _ in range(12):
            prof = SpeedProfile(
                cruise=float(rng.uniform(0.1, 1)),
                accel=float(rng.uniform(0.1, 1)),
                decel=float(rng.uniform(0.1, 1)),
                start_fraction=float(rng.uniform(0, 0.3)),
                settle=float(rng.uniform(0.1, 0.5)),
            )
            s_hint = None if rng.random() < 0.2 else float(rng.choice(ss[:-3]))
            k = int(rng.integers(len(path)))
            if rng.random() < 0.25:
                p = path[k].copy()  # on a vertex (the end one: no distance to the carrot)
            else:
                p = path[k] + rng.normal(size=3) * float(rng.choice([1e-3, 0.1, 1.0]))
            direction = float(rng.choice([1.0, 0.0, -0.0, -1.0, rng.uniform(-1.5, 1.5)]))
            speed = None if rng.random() < 0.5 else float(rng.choice([0.0, rng.uniform(0, 1)]))
            args = dict(
                la_min=float(rng.choice([0.0, 0.3, rng.uniform(0, 1)])),
                la_gain=float(rng.uniform(0, 2)),
                window=float(rng.uniform(0, 2)),
                tb=float(rng.choice([0.0, rng.uniform(0, 5)])),
                end=bool(rng.random() < 0.5),
            )
            with np.errstate(invalid="ignore", divide="ignore"):
                want, branches = _python_carrot(
                    path, p, prof, s_hint=s_hint, direction=direction, speed=speed, **args
                )
            got = follow_the_carrot(
                path,
                p,
                profile=prof,
                lookahead_min=args["la_min"],
                lookahead_gain=args["la_gain"],
                s_hint=s_hint,
                window=args["window"],
                direction=direction,
                cum=cum if rng.random() < 0.8 else None,
                segs=segs if rng.random() < 0.8 else None,
                travelled_before=args["tb"],
                speed=speed,
                end_loop=args["end"],
            )
            fields = (got.velocity, got.closest, got.carrot, got.s, got.deviation, got.lookahead)
            for a, b in zip(fields, want, strict=True):
                assert np.asarray(a).tobytes() == np.asarray(b).tobytes()
            for key in [branches, (branches[0], branches[2])]:
                seen[key] = seen.get(key, 0) + 1
    # every branch taken: at the end or not, forward or back, profile or timed speed,
    # a tip on its carrot
    for at_end in (True, False):
        for forward in (True, False):
            for profiled in (True, False):
                assert seen.get((at_end, profiled), 0) > 20
                assert sum(n for k, n in seen.items() if k[:3] == (at_end, forward, profiled)) > 5
    assert sum(n for k, n in seen.items() if len(k) == 4 and not k[3]) > 20
