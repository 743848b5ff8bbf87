"""MuJoCo's renderer on its own thread, for the participant window (`PygameDisplay`).

MuJoCo renders ~20 fps on these CPUs (≈ 50 ms a frame), so it runs on a worker at
``render_hz`` from a *copy* of ``data.qpos`` handed over by the window's `frame`, with its
own ``MjData``; the window only blits the newest finished image. A slow render therefore
shows an older picture; it never delays a control period. The planned path and the
tracker points are added to MuJoCo's scene as markers (`_add_marks`).
"""

from __future__ import annotations

import itertools
import logging
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
import pygame

from atvs_study.command import Command
from atvs_study.ui.hud import Palette
from sims.base import Scene

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class MujocoCamera:
    """A free camera aimed at the workspace centre; ``distance`` in workspace sizes."""

    azimuth: float = 135.0
    elevation: float = -28.0
    distance: float = 2.4


class MujocoView:
    """Renders a model from copies of ``qpos`` on a worker thread (see the module doc).

    The OpenGL context belongs to the thread that made it, so the `mujoco.Renderer` is
    created, used and closed on the worker. `start` reports whether that worked.
    """

    def __init__(
        self,
        model: Any,
        scene: Scene,
        size: tuple[int, int],
        *,
        render_hz: float,
        camera: MujocoCamera,
    ) -> None:
        self.model = model
        self.scene = scene
        vis = model.vis.global_
        # The offscreen buffer is fixed by the model (<visual><global offwidth/offheight>).
        self.size = (min(size[0], int(vis.offwidth)), min(size[1], int(vis.offheight)))
        self.period = 1.0 / render_hz
        self.camera = camera
        self.target = size  # the window area the picture fills (scaled on the worker)
        self.error: str | None = None
        self.frames = 0
        self._job: tuple[np.ndarray, Command | None] | None = None
        self._image: np.ndarray | None = None
        self._picture: pygame.Surface | None = None
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._ready = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mujoco-render", daemon=True)

    def start(self, timeout: float = 20.0) -> bool:
        self._thread.start()
        if not self._ready.wait(timeout):
            self.error = "the OpenGL context did not come up in time"
            self._stop.set()
        return self.error is None

    def submit(self, qpos: np.ndarray, cmd: Command | None) -> None:
        """Hand over the newest state (never blocks; an unrendered older one is dropped)."""
        with self._lock:
            self._job = (qpos, cmd)
        self._wake.set()

    def latest(self) -> tuple[int, np.ndarray | None]:
        with self._lock:
            return self.frames, self._image

    def picture(self) -> tuple[int, pygame.Surface | None]:
        """The newest image as a surface of the ``size`` given (made on the worker)."""
        with self._lock:
            return self.frames, self._picture

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)

    def _run(self) -> None:
        import time

        import mujoco

        try:
            renderer = mujoco.Renderer(self.model, self.size[1], self.size[0])
        except Exception as exc:  # no GL: MUJOCO_GL unset and no display, missing libs, …
            self.error = f"{type(exc).__name__}: {exc}"
            self._ready.set()
            return
        self._ready.set()
        data = mujoco.MjData(self.model)
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        ws = self.scene.workspace
        cam.lookat[:] = ws.center
        cam.distance = self.camera.distance * max(ws.half_size)
        cam.azimuth, cam.elevation = self.camera.azimuth, self.camera.elevation
        mark_r = 0.02 * max(ws.half_size)
        try:
            while not self._stop.is_set():
                self._wake.wait(0.5)
                self._wake.clear()
                with self._lock:
                    job, self._job = self._job, None
                if job is None:
                    continue
                t0 = time.perf_counter()
                data.qpos[:] = job[0]
                mujoco.mj_forward(self.model, data)
                renderer.update_scene(data, camera=cam)
                if job[1] is not None:
                    _add_marks(mujoco, renderer.scene, job[1], mark_r)
                img = renderer.render()  # a new array each time: the surface keeps it
                h, w = img.shape[:2]
                pic = pygame.image.frombuffer(img, (w, h), "RGB")
                if (w, h) != tuple(self.target):
                    pic = pygame.transform.scale(pic, self.target)
                with self._lock:
                    self._image, self._picture = img, pic
                    self.frames += 1
                # Keep to render_hz: rendering faster would only take CPU from control.
                rest = self.period - (time.perf_counter() - t0)
                if rest > 0:
                    self._stop.wait(rest)
        finally:
            renderer.close()


def _add_marks(mujoco: Any, scn: Any, cmd: Command, r: float) -> None:
    """Path (red segments), closest (small red sphere), carrot (larger blue) in MuJoCo's
    scene, as in thesis fig. 7.2."""

    def geom() -> Any:
        if scn.ngeom >= scn.maxgeom:
            return None
        g = scn.geoms[scn.ngeom]
        scn.ngeom += 1
        return g

    def rgba(c: tuple[int, int, int]) -> np.ndarray:
        return np.array([c[0] / 255, c[1] / 255, c[2] / 255, 1.0], dtype=np.float32)

    eye = np.eye(3).ravel()
    if cmd.path is not None and len(cmd.path) >= 2:
        path = np.asarray(cmd.path, dtype=float)
        for a, b in itertools.pairwise(path):
            g = geom()
            if g is None:
                break
            mujoco.mjv_initGeom(
                g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), eye, rgba(Palette.path)
            )
            mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.35 * r, a, b)
    for point, size, color in (
        (cmd.closest, r, Palette.closest),
        (cmd.carrot, 1.8 * r, Palette.carrot),
    ):
        if point is None:
            continue
        g = geom()
        if g is not None:
            mujoco.mjv_initGeom(
                g,
                mujoco.mjtGeom.mjGEOM_SPHERE,
                np.array([size, 0, 0]),
                np.asarray(point, dtype=float),
                eye,
                rgba(color),
            )
