"""Virtual environments (the thesis's atvsVE): one module per system behind `sims.base.System`.

Systems are versioned by name; a change to dynamics is a new version so old data stays
interpretable. `make(name)` builds one; the simulator is imported only when asked for.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module

from sims.base import System

# name -> "module:factory"; imported lazily so `import sims` stays cheap.
_REGISTRY: dict[str, str] = {
    "loader2d-v1": "sims.loader2d:Loader2D",
    "forwarder830-v1": "sims.forwarder:Forwarder830",
}
# The systems this package ships (`register` may add others, e.g. test stand-ins).
SHIPPED: tuple[str, ...] = tuple(sorted(_REGISTRY))


def names() -> tuple[str, ...]:
    """The registered system names."""
    return tuple(sorted(_REGISTRY))


def register(name: str, target: str | Callable[..., System]) -> None:
    """Register a factory (a callable or a ``"module:attr"`` string) under a versioned name."""
    if name in _REGISTRY:
        raise ValueError(f"system {name!r} is already registered")
    _REGISTRY[name] = target  # type: ignore[assignment]


def make(name: str, **kwargs: object) -> System:
    """Build the system registered as ``name`` (e.g. ``"loader2d-v1"``)."""
    try:
        target = _REGISTRY[name]
    except KeyError:
        raise KeyError(f"unknown system {name!r}; registered: {', '.join(names())}") from None
    if isinstance(target, str):
        module, attr = target.split(":")
        target = getattr(import_module(module), attr)
    return target(**kwargs)
