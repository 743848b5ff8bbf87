"""The screens between trials and the events that answer them (window plus devices)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from atvs_study.clock import Clock
from atvs_study.display import Display


@dataclass(frozen=True, kw_only=True)
class Screens:
    """Events for screens and the in-trial poll, and whether to wait for a person."""

    display: Display
    clock: Clock
    interactive: bool
    menu_events: Callable[[], list[str]] | None = None

    def events(self) -> list[str]:
        evs = self.display.poll()
        if self.menu_events is not None:
            evs = evs + self.menu_events()
        return evs

    def confirm(self, title: str, body: str) -> bool:
        """Show a screen; wait for confirm when a person is there. False: quit."""
        self.display.message(title, body)
        if not self.interactive:
            return True
        while True:
            evs = self.events()
            if "quit" in evs:
                return False
            if "confirm" in evs:
                return True
            self.clock.idle(0.02)
