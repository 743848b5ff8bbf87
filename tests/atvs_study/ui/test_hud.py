"""HUD parts drawn on a plain surface: reference bars scale, guidance arrows point the
way the force does, the clock and the notice show."""

from __future__ import annotations

import numpy as np
import pygame
import pytest

from atvs_study.command import Command
from atvs_study.ui.hud import Fonts, HudLayout, HudPainter, Palette, wrap
from tests.atvs_study.ui_fixtures import headless, hud  # noqa: F401


@pytest.fixture
def painter(headless: None) -> HudPainter:  # noqa: F811
    return HudPainter(Fonts())


def count(surf: pygame.Surface, rect: pygame.Rect, color: tuple[int, int, int]) -> int:
    a = pygame.surfarray.array3d(surf.subsurface(rect))
    return int(np.all(a == np.array(color), axis=-1).sum())


def cmd(op: list[float], auto: list[float], g: list[list[float]], a: float = 0.5) -> Command:
    return Command(
        qd_ref=np.add(op, auto),
        operator_ref=np.array(op),
        automation_ref=np.array(auto),
        authority=a,
        guidance=np.array(g),
        state="go down in the target store",
    )


def test_bars_follow_the_speed_limits(painter: HudPainter) -> None:
    surf = pygame.Surface((230, 566))
    rect = surf.get_rect()
    h = hud(("hoist", "trolley"))
    limited = h.__class__(**{**h.__dict__, "joint_speed_limits": (1.0, 1.0)})
    painter.panel(surf, rect, cmd([0.5, 0.0], [0.0, 0.0], [[0, 0], [0, 0]]), limited)
    half = count(surf, rect, Palette.operator)
    painter.panel(surf, rect, cmd([1.0, 0.0], [0.0, 0.0], [[0, 0], [0, 0]]), limited)
    full = count(surf, rect, Palette.operator)
    assert full > half > 0
    # Full minus half deflection: half of the 105 px half-bar, 5 px high.
    assert full - half == pytest.approx(0.5 * 105 * 5, abs=10)
    painter.panel(surf, rect, cmd([0.0, 0.0], [0.0, -0.7], [[0, 0], [0, 0]]), limited)
    assert count(surf, rect, Palette.automation) > 0


def test_guidance_arrow_points_with_the_force(painter: HudPainter) -> None:
    surf = pygame.Surface((230, 120))
    rect = surf.get_rect()
    surf.fill((0, 0, 0))
    painter.guidance(surf, rect, np.array([[1.0, 0.0], [0.0, 1.0]]))
    a = np.all(pygame.surfarray.array3d(surf) == np.array(Palette.guidance), axis=-1)
    xs, ys = np.nonzero(a)  # surfarray is (x, y)
    left = xs < rect.w // 2
    # Left stick pushed right: the arrow lies right of its circle's centre, level with it.
    assert xs[left].min() >= rect.w // 4 - 2 and xs[left].max() > rect.w // 4 + 20
    # Right stick pushed forward: the arrow goes up the screen from its centre.
    cy = 18 + min(38, (rect.w - 50) // 4, (rect.h - 40) // 2)
    assert ys[~left].min() < cy - 20 and ys[~left].max() <= cy + 2


def test_top_bar_clock_and_notice(painter: HudPainter) -> None:
    surf = pygame.Surface((800, 600))
    top, _, area = HudLayout().split((800, 600))
    painter.top_bar(surf, top, hud(("a",)))
    assert count(surf, top, Palette.top_bar) > 0
    assert count(surf, top, Palette.clock_ok) > 0, "progress bar of the time limit"
    painter.notice(surf, area, "joystick unplugged — trial paused")
    assert count(surf, area, Palette.notice_bg) > 5000
    assert wrap(painter.fonts.normal, "a b c\n\nd", 1000) == ["a b c", "", "d"]
