"""What can be wrong with recorded data, and how a value is shown in a problem line."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


class DataError(Exception):
    """The path given cannot be analysed at all (missing, or holds no trials)."""


class DamagedData(Exception):
    """A file of one trial cannot be trusted; ``kind`` is the problem's tag."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind, self.message = kind, message


@dataclass(frozen=True)
class Problem:
    """One thing wrong with the recorded data; ``kind`` is a short machine-readable tag."""

    path: str
    kind: str
    message: str


def _short(value: Any, limit: int = 80) -> str:
    """A value or an error shown in a problem line: one line, cut short."""
    text = " ".join((value if isinstance(value, str) else repr(value)).split())
    if isinstance(value, BaseException):
        text = " ".join(str(value).split()) or type(value).__name__
    return text if len(text) <= limit else f"{text[: limit - 1]}…"
