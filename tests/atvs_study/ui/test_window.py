"""The window opens and draws headless (SDL's dummy video driver) for a loader-like and a
forwarder-like scene; assertions are on pixels. MuJoCo rendering runs in a subprocess
because ``MUJOCO_GL`` must be set before mujoco is imported."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pygame
import pytest

from atvs_study.ui.hud import Palette
from atvs_study.ui.window import SKY, PygameDisplay, is_planar
from tests.atvs_study.ui_fixtures import (  # noqa: F401
    forwarder_command,
    forwarder_obs,
    forwarder_scene,
    headless,
    hud,
    loader_command,
    loader_obs,
    loader_scene,
)

ROOT = Path(__file__).resolve().parents[3]
LOADER_JOINTS = ("trolley", "hoist", "rotator", "claws")
FORWARDER_JOINTS = ("slew", "boom", "arm", "telescope", "rotator")


def pixels(surf: pygame.Surface, rect: pygame.Rect | None = None) -> np.ndarray:
    """(h, w, 3) RGB array of ``surf`` (or of ``rect`` in it)."""
    a = pygame.surfarray.array3d(surf).swapaxes(0, 1)
    if rect is not None:
        a = a[rect.y : rect.bottom, rect.x : rect.right]
    return a


def has_color(a: np.ndarray, color: tuple[int, int, int], min_count: int = 1) -> bool:
    return int(np.all(a == np.array(color), axis=-1).sum()) >= min_count


def test_loader_view_and_hud(headless: None) -> None:  # noqa: F811
    with PygameDisplay((800, 600)) as d:
        d.open(loader_scene(), "loader2d-v1")
        assert is_planar(loader_scene()) and len(d.views) == 1
        cmd = loader_command()
        d.frame(loader_obs(), cmd, hud(LOADER_JOINTS))
        surf = d.surface
        _top, panel, area = d.layout.split(d.size)
        img = pixels(surf)
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20, "not blank"
        assert tuple(img[2, 400]) == Palette.top_bar
        p = pixels(surf, panel)
        # fig. 7.1: both references drawn as bars, the authority share, the guidance arrows.
        for col in (Palette.operator, Palette.automation, Palette.guidance):
            assert has_color(p, col, 30), col
        s = pixels(surf, area)
        assert has_color(s, SKY, 1000) and has_color(s, Palette.path, 50)
        # fig. 7.2: the carrot (larger, blue) and the closest point (small, red) are where
        # the view projects them.
        view = d.views[0]
        cx, cy = (round(v) for v in view(cmd.carrot))
        kx, ky = (round(v) for v in view(cmd.closest))
        assert tuple(img[cy, cx]) == Palette.carrot
        assert tuple(img[ky, kx]) == Palette.closest
        carrot_px = np.all(img == Palette.carrot, axis=-1).sum()
        closest_px = np.all(img == Palette.closest, axis=-1).sum()
        assert carrot_px > closest_px, "the carrot is drawn larger than the closest point"


def test_forwarder_fallback_projections(headless: None) -> None:  # noqa: F811
    with PygameDisplay((800, 600)) as d:
        d.open(forwarder_scene(), "forwarder830-v1")
        assert not d.uses_mujoco and [v.axes for v in d.views] == [(0, 2), (0, 1)]
        cmd = forwarder_command()
        d.frame(forwarder_obs(), cmd, hud(FORWARDER_JOINTS))
        img = pixels(d.surface)
        side, top = d.views
        for view in (side, top):
            x, y = (round(v) for v in view(cmd.carrot))
            assert view.rect.collidepoint(x, y)
            assert tuple(img[y, x]) == Palette.carrot, view.title
        assert has_color(pixels(d.surface, side.rect), SKY, 1000)


def test_notice_and_messages(headless: None) -> None:  # noqa: F811
    with PygameDisplay((800, 600)) as d:
        d.open(loader_scene(), "loader2d-v1")
        d.frame(loader_obs(), loader_command(), hud(LOADER_JOINTS, "joystick unplugged"))
        _, _, area = d.layout.split(d.size)
        assert has_color(pixels(d.surface, area), Palette.notice_bg, 2000)
        d.message("Pause", "Block 2 of 6 done. Rest a moment.")
        img = pixels(d.surface)
        assert has_color(img, Palette.background, 100_000)
        assert has_color(img, Palette.text, 100), "the text is drawn"


def test_poll_maps_keys_and_leaves_device_events(headless: None) -> None:  # noqa: F811
    with PygameDisplay((320, 240)) as d:
        d.open(loader_scene(), "loader2d-v1")
        d.poll()
        for key in (pygame.K_RETURN, pygame.K_UP, pygame.K_p, pygame.K_ESCAPE, pygame.K_x):
            pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key, mod=0, unicode=""))
        pygame.event.post(pygame.event.Event(pygame.JOYDEVICEREMOVED, instance_id=99))
        assert d.poll() == ["confirm", "up", "pause", "quit"]
        left = pygame.event.get(pygame.JOYDEVICEREMOVED)
        assert [e.instance_id for e in left] == [99], "device events stay for the operator"


MJ_SCRIPT = textwrap.dedent(
    """
    import sys, time
    import mujoco, numpy as np, pygame
    sys.path.insert(0, {root!r})
    from atvs_study.ui.window import PygameDisplay
    from tests.atvs_study.ui_fixtures import (forwarder_scene, forwarder_obs,
        forwarder_command, hud)
    xml = '''<mujoco><visual><global offwidth="640" offheight="480"/></visual>
      <worldbody><light pos="0 0 8" dir="0 0 -1"/>
      <geom type="plane" size="10 10 .1" rgba=".45 .55 .35 1"/>
      <body pos="-1 0 .6"><geom type="box" size="3.5 1.2 .25" rgba=".6 .6 .2 1"/></body>
      <body pos="3.5 2.5 3"><freejoint/><geom type="sphere" size=".3" rgba=".2 .2 .2 1"/>
      </body></worldbody></mujoco>'''
    m = mujoco.MjModel.from_xml_string(xml); data = mujoco.MjData(m)
    mujoco.mj_forward(m, data)
    d = PygameDisplay((800, 600), mujoco=(m, data), render_hz=30)
    d.open(forwarder_scene(), "forwarder830-v1")
    print("uses", d.uses_mujoco, d.view_note)
    for _ in range(200 if d.uses_mujoco else 1):
        d.frame(forwarder_obs(), forwarder_command(), hud(("a","b","c","d","e")))
        if d.uses_mujoco and d._mj.latest()[1] is not None:
            d.frame(forwarder_obs(), forwarder_command(), hud(("a","b","c","d","e")))
            break
        time.sleep(0.05)
    d.save(sys.argv[1])
    print("frames", d._mj.frames if d._mj else 0)
    d.close()
    """
)


def run_mujoco_window(tmp_path: Path, gl: str | None) -> tuple[str, Path]:
    script = tmp_path / "mj.py"
    script.write_text(MJ_SCRIPT.format(root=str(ROOT)))
    out = tmp_path / f"mj-{gl}.png"
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "MUJOCO_GL")}
    env.update(SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy")
    if gl:
        env["MUJOCO_GL"] = gl
    r = subprocess.run(
        [sys.executable, str(script), str(out)],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout, out


def test_mujoco_view_renders_into_the_window(tmp_path: Path) -> None:
    pytest.importorskip("mujoco")
    stdout, png = run_mujoco_window(tmp_path, "egl")
    if "uses False" in stdout:
        pytest.skip(
            f"no EGL here: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri ({stdout.strip()})"
        )
    assert "MuJoCo view" in stdout and "frames 0" not in stdout
    pygame.init()
    img = pygame.image.load(str(png))
    a = pixels(img, pygame.Rect(230, 34, 570, 566))
    # A rendered 3D scene has shading: many colours, and none of the fallback's sky.
    assert len(np.unique(a.reshape(-1, 3), axis=0)) > 200
    assert not has_color(a, SKY, 1000)


def test_mujoco_unavailable_falls_back(tmp_path: Path) -> None:
    pytest.importorskip("mujoco")
    # Without MUJOCO_GL and without an X display, MuJoCo cannot make a context.
    stdout, png = run_mujoco_window(tmp_path, None)
    assert "uses False fallback view (MuJoCo renderer unavailable" in stdout
    pygame.init()
    img = pygame.image.load(str(png))
    assert has_color(pixels(img), SKY, 1000), "the projection view is drawn instead"
