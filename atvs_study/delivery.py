"""When a log counts as delivered: one rule, used by the trial monitor, the work cycle and
the simulated operator's task plan.

    placed      the log's centre lies inside the target region (no margin) and the
                grapple does not hold it                           `placed`
    delivered   placed, and at rest (speed <= ``rest_speed``) for ``settle_time``
                without a break; picked up again, it must be delivered again
                                                                   `DeliveryWatch`

The work cycle and the simulated operator act on `placed`: they move on to the next log
as soon as one lies in the target (waiting for it to settle would leave the crane idle,
and a log on a pole top 1 cm above the store is not placed for either of them, so they
fetch it again). Whether the trial counts it is `DeliveryWatch`'s decision, and only the
trial monitor uses it and writes the ``delivered`` event.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass

import numpy as np

from sims.base import Box


@dataclass(frozen=True, slots=True)
class TargetBox:
    """A target region as plain floats: `placed` runs every control period."""

    center: tuple[float, float, float]
    half_size: tuple[float, float, float]

    @staticmethod
    def of(region: Box) -> TargetBox:
        c = tuple(float(v) for v in np.asarray(region.center, dtype=float))
        h = tuple(float(v) for v in np.asarray(region.half_size, dtype=float))
        return TargetBox(center=(c[0], c[1], c[2]), half_size=(h[0], h[1], h[2]))


def placed(log_pos: np.ndarray, held: Collection[int], target: TargetBox) -> list[int]:
    """The logs (indices, ascending) whose centre lies inside ``target`` and that are not
    ``held``. A centre exactly on the boundary is inside."""
    (cx, cy, cz), (hx, hy, hz) = target.center, target.half_size
    return [
        i
        for i, (x, y, z) in enumerate(log_pos.tolist())
        if i not in held and abs(x - cx) <= hx and abs(y - cy) <= hy and abs(z - cz) <= hz
    ]


def log_speeds(
    pos: Sequence[Sequence[float]], prev: Sequence[Sequence[float]], period: float
) -> list[float]:
    """Each log centre's speed over the last period (m/s): the distance from ``prev`` to
    ``pos`` over ``period``, its squares summed left to right from x — numpy's
    ``norm(pos - prev, axis=1) / period`` bit for bit on this host, without its calls."""
    out = []
    for (x, y, z), (px, py, pz) in zip(pos, prev, strict=True):
        dx, dy, dz = x - px, y - py, z - pz
        out.append(math.sqrt(dx * dx + dy * dy + dz * dz) / period)
    return out


class DeliveryWatch:
    """The trial's delivered logs, fed one observation per control period.

    A placed log whose centre moved at most ``rest_speed`` (m/s, over the last period)
    has rested one more period; ``settle_time`` of rest in a row delivers it. A grasp
    (`picked_up`) un-delivers a log: it must come to rest in the target again.
    """

    def __init__(
        self,
        *,
        target: TargetBox,
        period: float,
        rest_speed: float,
        settle_time: float,
        first_pos: np.ndarray,
    ) -> None:
        self.target, self.period = target, period
        self.rest_speed, self.settle_time = rest_speed, settle_time
        # Plain floats, log by log: the watch runs every control period on a handful of
        # logs, where a dozen small numpy calls cost more than the arithmetic. The same
        # IEEE operations in the same order as the arrays they replaced (`log_speeds`).
        self._prev_pos: list[list[float]] = first_pos.tolist()
        self._rest = [0.0] * len(self._prev_pos)  # seconds each log has rested placed
        self._delivered = [False] * len(self._prev_pos)

    @property
    def count(self) -> int:
        return sum(self._delivered)

    def picked_up(self, log: int) -> None:
        self._delivered[log] = False
        self._rest[log] = 0.0

    def update(self, log_pos: np.ndarray, held: Collection[int]) -> list[int]:
        """The logs delivered by this observation (ascending)."""
        if log_pos.shape[0] == 0:
            return []
        pos = log_pos.tolist()
        inside = set(placed(log_pos, held, self.target))
        speeds = log_speeds(pos, self._prev_pos, self.period)
        period, rest_speed, due = self.period, self.rest_speed, self.settle_time - 1e-9
        rest, delivered = self._rest, self._delivered
        newly = []
        for i, speed in enumerate(speeds):
            if i in inside and speed <= rest_speed:
                rest[i] += period
                if not delivered[i] and rest[i] >= due:
                    delivered[i] = True
                    newly.append(i)
            else:
                rest[i] = 0.0
        self._prev_pos = pos
        return newly
