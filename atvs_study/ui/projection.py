"""Where a point of the world lands in a 2D view of the participant window: the side
(x–z) and top (x–y) projections the window draws with pygame, fitted to a scene."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pygame

from sims.base import Box, Scene


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in q)
    n = w * w + x * x + y * y + z * z
    if not n > 0:
        return np.eye(3)
    s = 2.0 / n
    return np.array(
        [
            [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
            [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
            [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)],
        ]
    )


@dataclass(frozen=True, kw_only=True)
class Projection:
    """World → screen for one orthographic view: world axes ``axes`` (u, v) onto a rect,
    v up on screen, uniform scale (metres keep their proportions)."""

    rect: pygame.Rect
    axes: tuple[int, int]
    lo: tuple[float, float]
    px_per_m: float
    offset: tuple[float, float]
    title: str

    @staticmethod
    def fit(
        rect: pygame.Rect,
        axes: tuple[int, int],
        lo: np.ndarray,
        hi: np.ndarray,
        title: str,
        margin: float = 0.06,
        bottom: bool = False,
    ) -> Projection:
        """The view of world ``axes`` (0 x, 1 y, 2 z) over ``lo``..``hi`` fitted into
        ``rect``. (Seven parameters: where, which axes, the bounds and the title, plus two
        layout options with defaults.)"""
        u0, v0 = float(lo[axes[0]]), float(lo[axes[1]])
        du = max(float(hi[axes[0]]) - u0, 1e-6)
        dv = max(float(hi[axes[1]]) - v0, 1e-6)
        # Pad the bounds so poles and the gantry do not touch the frame.
        pad_u, pad_v = margin * du, margin * dv
        u0, v0, du, dv = u0 - pad_u, v0 - pad_v, du + 2 * pad_u, dv + 2 * pad_v
        s = min(rect.w / du, rect.h / dv)
        # Side views sit on the bottom edge so spare height becomes sky, not earth.
        off = ((rect.w - s * du) / 2, 0.0 if bottom else (rect.h - s * dv) / 2)
        return Projection(rect=rect, axes=axes, lo=(u0, v0), px_per_m=s, offset=off, title=title)

    def uv(self, u: float, v: float) -> tuple[float, float]:
        return (
            self.rect.x + self.offset[0] + (u - self.lo[0]) * self.px_per_m,
            self.rect.bottom - self.offset[1] - (v - self.lo[1]) * self.px_per_m,
        )

    def __call__(self, p: np.ndarray) -> tuple[float, float]:
        return self.uv(float(p[self.axes[0]]), float(p[self.axes[1]]))

    def box(self, b: Box) -> pygame.Rect:
        a0, a1 = self.axes
        x0, y1 = self.uv(b.center[a0] - b.half_size[a0], b.center[a1] - b.half_size[a1])
        x1, y0 = self.uv(b.center[a0] + b.half_size[a0], b.center[a1] + b.half_size[a1])
        return pygame.Rect(round(x0), round(y0), max(1, round(x1 - x0)), max(1, round(y1 - y0)))


def scene_bounds(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    boxes = (scene.workspace, *scene.regions, *scene.obstacles)
    c = np.array([b.center for b in boxes], dtype=float)
    h = np.array([b.half_size for b in boxes], dtype=float)
    return (c - h).min(axis=0), (c + h).max(axis=0)


def is_planar(scene: Scene) -> bool:
    """A scene whose workspace is flat in y (the loader lives in the x–z plane)."""
    hx, hy, hz = scene.workspace.half_size
    return hy <= 0.05 * max(hx, hz)
