"""The simulated operator's task model: what it perceives (`Percept`), what it wants
(`Decision`), the `TaskModel` interface its plans implement, the simplest plan
(`GoToPoint`), and the tip-space geometry every plan shares. The plan of the
pick-and-place cycle is `atvs_study.operators.pick_and_place`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from atvs_study.operators.motor import OperatorParams
from atvs_study.operators.sticks import TipStickLayout
from sims.base import Observation


@dataclass(frozen=True, slots=True)
class Percept:
    """What the operator has perceived: a delayed view and speeds estimated from it."""

    view: Observation
    tip_vel: np.ndarray
    grapple_vel: np.ndarray
    claw_rate: float
    dt: float


@dataclass(frozen=True, slots=True)
class Decision:
    """What the operator wants now: tip velocity (m/s), rotator rate, buttons to hold."""

    v_tip: np.ndarray
    rotate: float = 0.0
    buttons: frozenset[str] = frozenset()
    phase: str = ""
    moving: bool = False  # the phase expects the crane to move (used for stall detection)
    # 1/s: how fast the operator expects this command to shrink by itself as its own
    # motion closes the gap (its internal model of the closed loop, which shapes the
    # submovement between two looks; 0: hold it, `SimulatedOperator`)
    closing: float = 0.0
    # the horizontal part of ``v_tip`` is held at zero only to sequence the plan's own
    # moves (up to carrying height before going across), not because the crane should
    # stand still there: a co-driver then leaves the horizontal motion to the automation
    # instead of pushing against it (`SimulatedOperator._co_drive`)
    free_xy: bool = False

    @staticmethod
    def idle(phase: str = "") -> Decision:
        return Decision(v_tip=np.zeros(3), phase=phase)


class TaskModel(Protocol):
    """The operator's idea of what to do next, given what it has perceived."""

    def decide(self, p: Percept) -> Decision: ...


def drive_toward(
    error: np.ndarray, params: OperatorParams, layout: TipStickLayout, *, min_speed: float = 0.0
) -> np.ndarray:
    """Tip velocity for a position ``error``: proportional, capped at the preferred speed.

    The smaller of the horizontal and vertical parts is scaled by ``coordination`` so a
    less coordinated operator moves one direction at a time (curved, longer paths).
    ``min_speed`` keeps a downward move going near its end (pressing a load down onto a
    support): the vertical part, when it points down, is at least that fast; small
    horizontal corrections stay proportional (inflating them makes the grapple hunt).
    """
    g = params.gain
    vx, vy, vz = g * float(error[0]), g * float(error[1]), g * float(error[2])
    h, z = math.hypot(vx, vy), abs(vz)
    if h > 0 and z > 0:
        if h >= z:
            vz *= params.coordination
        else:
            vx *= params.coordination
            vy *= params.coordination
    cap = params.speed * layout.tip_speed
    n = math.sqrt(vx * vx + vy * vy + vz * vz)
    if n > cap:
        k = cap / n
        vx, vy, vz = vx * k, vy * k, vz * k
    if min_speed > 0 and vz < 0 and -vz < min_speed:
        vz = -min_speed
    return np.array([vx, vy, vz])


def closing_rate(v_tip: np.ndarray, params: OperatorParams, layout: TipStickLayout) -> float:
    """The rate (1/s) at which a `drive_toward` command shrinks as the tip follows it: the
    gain while the command is proportional to the error (the gap then closes as
    e^(−gain·t)), 0 while it is capped at the preferred speed (it stays at the cap)."""
    return params.gain if norm3(v_tip) < params.speed * layout.tip_speed * (1 - 1e-9) else 0.0


class GoToPoint:
    """Drive the tip to ``target(t)`` (a moving or stepping point): for tests, warm-ups and
    the operator card's probes.

    As in the pick-and-place plan, the operator leads its own delay: it drives toward the
    error it expects once the command takes effect, the perceived error extrapolated by
    its perceived rate over ``prediction``·(τ + T_N).
    """

    def __init__(
        self,
        target: Callable[[float], np.ndarray],
        params: OperatorParams,
        layout: TipStickLayout,
    ) -> None:
        self.target = target
        self.params = params
        self.layout = layout

    def decide(self, p: Percept) -> Decision:
        t = p.view.t
        target = np.asarray(self.target(t), dtype=float)
        error = target - p.view.tip
        if p.dt > 0:
            target_vel = (target - np.asarray(self.target(t - p.dt), dtype=float)) / p.dt
            ahead = self.params.prediction * (self.params.delay + self.params.lag)
            error = error + ahead * (target_vel - p.tip_vel)
        v = drive_toward(error, self.params, self.layout)
        closing = closing_rate(v, self.params, self.layout)
        return Decision(v_tip=v, phase="track", closing=closing)


def quat_x(q: np.ndarray) -> tuple[float, float, float]:
    """The body x axis of unit quaternion ``q`` = (w, x, y, z), in the world frame."""
    w, x, y, z = q.tolist()
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y))


def line_angle(
    g: tuple[float, float, float], lg: tuple[float, float, float], a: tuple[float, float, float]
) -> float:
    """Signed angle about unit ``a`` from line ``g`` to line ``lg`` (both projected onto the
    plane normal to ``a``), modulo a half turn: in (−π/2, π/2]."""
    ax, ay, az = a
    d = g[0] * ax + g[1] * ay + g[2] * az
    gx, gy, gz = g[0] - ax * d, g[1] - ay * d, g[2] - az * d
    d = lg[0] * ax + lg[1] * ay + lg[2] * az
    lx, ly, lz = lg[0] - ax * d, lg[1] - ay * d, lg[2] - az * d
    if gx * gx + gy * gy + gz * gz < 1e-18 or lx * lx + ly * ly + lz * lz < 1e-18:
        return 0.0
    cross = (gy * lz - gz * ly) * ax + (gz * lx - gx * lz) * ay + (gx * ly - gy * lx) * az
    angle = math.atan2(cross, gx * lx + gy * ly + gz * lz)
    if angle > math.pi / 2:
        angle -= math.pi
    elif angle <= -math.pi / 2:
        angle += math.pi
    return angle


def alignment_error(grapple_quat: np.ndarray, log_quat: np.ndarray, axis: np.ndarray) -> float:
    """Signed angle (rad) about ``axis`` from the grapple's x axis to the log's long axis.

    Logs and grapple jaws are symmetric under a half turn, so the result is in
    (−π/2, π/2]. Both long axes are taken as their bodies' x axes (both simulators: a
    log is a capsule/box along its x; the forwarder's claws hinge about the grapple's x
    and so hold a log along it; the loader's head holds it along its x).
    """
    a = np.asarray(axis, dtype=float)
    n = float(np.linalg.norm(a))
    unit = (float(a[0]) / n, float(a[1]) / n, float(a[2]) / n)
    g = quat_x(np.asarray(grapple_quat, dtype=float))
    lg = quat_x(np.asarray(log_quat, dtype=float))
    return line_angle(g, lg, unit)


def norm3(v: np.ndarray) -> float:
    x, y, z = v.tolist()
    return math.sqrt(x * x + y * y + z * z)
