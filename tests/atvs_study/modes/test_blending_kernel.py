"""`blending._direction` against the numpy `Blending._automation` it replaced (issue 21):
runs of periods on random paths, the velocity and the rejoin state bit for bit."""

from __future__ import annotations

import numpy as np

from atvs_study.control.trajectory import (
    SpeedProfile,
    arc_lengths,
    point_at,
    segment_index,
    vnorm,
)
from atvs_study.modes import blending
from atvs_study.modes.blending import CORNER_MIN, ROUNDING, across, rejoin
from sims import jit


class _Old:
    """`Blending._automation` and `_rejoin` as they were (the IK left out): the reference."""

    def __init__(self, profile, feedback, rejoins, every_segment):
        self.profile, self.feedback = profile, feedback
        self.rejoins, self.every_segment = rejoins, every_segment
        self._offset = np.zeros(3)
        self._offset_path = None
        self._offset_segment = -1
        self._steer = np.zeros(3)
        self._u_last = np.zeros(3)

    def automation(self, path, cum, s, tip, command, timed, dt):
        i = segment_index(path, s, cum=cum)
        end = path[i + 1]
        to_go = float(cum[-1] - s)
        if i == len(path) - 2:
            to_go = vnorm(end - tip)
        speed = self.profile.speed(s, to_go)
        if timed:
            speed = min(command, to_go / self.profile.settle) if i == len(path) - 2 else command
        ahead = point_at(path, s + max(CORNER_MIN, ROUNDING * speed), cum=cum)
        if self.feedback:
            d = ahead - tip
        else:
            d = ahead - point_at(path, s, cum=cum)
            if self.rejoins:
                d = self._rejoin(d, path, i, tip, speed * dt)
            if i == len(path) - 2 and float((end - tip).dot(end - path[i])) <= 0:
                d = np.zeros(3)
        n = vnorm(d)
        return d / n * speed if n > 1e-9 else np.zeros(3)

    def _rejoin(self, d, path, i, tip, step):
        if i != len(path) - 2 and not self.every_segment:
            self._offset_path = None
            return d
        u = path[i + 1] - path[i]
        u = u / vnorm(u)
        self._u_last = u
        if self._offset_path is not path or self._offset_segment != i:
            if self._offset_path is not path:
                self._steer = np.zeros(3)
            self._offset_path, self._offset_segment = path, i
            self._offset = across(tip - path[i], u)
        if not self.every_segment:
            return rejoin(d, across(self._offset, u))
        self._steer = blending._steered(self._steer, self._offset, u, float(step))
        return rejoin(d, self._steer)


class _New(_Old):
    def automation(self, path, cum, s, tip, command, timed, dt):
        p = self.profile
        v = np.empty(3)
        i, kept = blending._direction(
            path, cum, s, tip, command, timed, p.cruise, p.accel, p.decel,
            p.start_fraction, p.settle, self.feedback, self.rejoins, self.every_segment, dt,
            self._offset_path is not path, self._offset_segment, self._steer, self._offset,
            self._u_last, v, self._fused,
        )  # fmt: skip
        if kept == blending._OFFSET_DROPPED:
            self._offset_path = None
        elif kept == blending._OFFSET_KEPT:
            self._offset_path, self._offset_segment = path, i
        return v


def _same(a, b) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    nan = np.isnan(a) & np.isnan(b)
    return bool(np.all(nan | (a.view(np.int64) == b.view(np.int64))))


def _path(rng: np.random.Generator) -> np.ndarray:
    k = int(rng.integers(2, 7))
    path = np.cumsum(rng.normal(size=(k, 3)) * rng.uniform(0.2, 3.0), axis=0)
    if rng.random() < 0.15:
        j = int(rng.integers(0, k - 1))
        path[j + 1] = path[j]  # a zero-length segment (its direction NaN, as numpy has it)
    return path


def _run(fused: bool, seed: int, cases: int) -> tuple[int, int]:
    """Cases run and periods whose velocity or state differed from the reference."""
    rng = np.random.default_rng(seed)
    differ = 0
    for _case in range(cases):
        profile = SpeedProfile(cruise=rng.uniform(0.3, 2.0), accel=0.8, decel=0.8)
        flags = (bool(rng.random() < 0.2), bool(rng.random() < 0.8), bool(rng.random() < 0.6))
        old, new = _Old(profile, *flags), _New(profile, *flags)
        new._fused = fused
        paths = [_path(rng), _path(rng)]
        path = paths[0]
        s = 0.0
        for _period in range(40):
            if rng.random() < 0.05:
                path = paths[int(rng.integers(0, 2))]  # a re-plan, or back to a path
            cum = arc_lengths(path)
            s = min(s + float(rng.uniform(0.0, 0.3)), float(cum[-1]) + 0.1)
            if rng.random() < 0.1:
                s = float(rng.uniform(0.0, cum[-1]))
            tip = point_at(path, s, cum=cum) + rng.normal(size=3) * 0.2
            if rng.random() < 0.05:
                tip = path[-1] + rng.normal(size=3) * 1e-3  # on the end
            command, timed, dt = float(rng.uniform(0.0, 2.0)), bool(rng.random() < 0.6), 0.01
            with np.errstate(all="ignore"):
                want = old.automation(path, cum, s, tip, command, timed, dt)
                got = new.automation(path, cum, s, tip, command, timed, dt)
            state_same = (
                _same(got, want)
                and _same(new._steer, old._steer)
                and _same(new._offset, old._offset)
                and _same(new._u_last, old._u_last)
                and new._offset_path is old._offset_path
                and new._offset_segment == old._offset_segment
            )
            differ += not state_same
            # carry on from the same state (the reference's) after a difference
            new._steer, new._offset = old._steer.copy(), old._offset.copy()
            new._u_last = old._u_last.copy()
    return cases, differ


def test_direction_is_the_numpy_automation_bit_for_bit() -> None:
    jit.load()
    _, differ = _run(jit.dot_fused(), 808, 600)
    assert differ == 0


def test_direction_by_the_other_dot_rule_differs() -> None:
    """The rounding variant the test above catches: numpy's dot by the other rule."""
    jit.load()
    _, differ = _run(not jit.dot_fused(), 808, 600)
    assert differ > 0
