"""The mode registry a protocol's conditions are checked against."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol as TypingProtocol

from atvs_study.modes import registry as mode_registry
from atvs_study.protocol.model import ParamValue


class ModeRegistry(TypingProtocol):
    def names(self) -> tuple[str, ...]: ...

    def resolve(self, mode: str, given: Mapping[str, ParamValue]) -> dict[str, ParamValue]:
        """Defaults overlaid with ``given``; KeyError(unknown name) / ValueError("name: …")."""
        ...

    def param_names(self, mode: str) -> tuple[str, ...]: ...


class _Registry:
    """The registered modes (`atvs_study.modes.registry`), the one list of them."""

    def names(self) -> tuple[str, ...]:
        return mode_registry.mode_names()

    def resolve(self, mode: str, given: Mapping[str, ParamValue]) -> dict[str, ParamValue]:
        return mode_registry.mode_spec(mode).resolve(given)

    def param_names(self, mode: str) -> tuple[str, ...]:
        return tuple(p.name for p in mode_registry.mode_spec(mode).params)


def default_registry() -> ModeRegistry:
    return _Registry()
