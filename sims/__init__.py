"""Virtual environments (the thesis's atvsVE): one module per system behind `sims.base.System`.

Systems are versioned by name; a change to dynamics is a new version so old data stays
interpretable. `make(name, **options)` builds one; the simulator is imported only when
asked for. The options a protocol's ``[system]`` table may set (``actuators``, per-joint
``joints`` overrides) are checked by `check_options` without building the machine, and
are recorded with every trial, so a re-simulation builds the same machine; so are the
machine's `current_options` (a fixed sensor, say), which a record without them did not
run.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import import_module
from typing import Any

from sims.actuation import RECORDED_DEFAULT, OptionError, check_actuators, with_overrides
from sims.base import System, SystemSpec


@dataclass(frozen=True)
class _Entry:
    """A registered system: its factory, the actuators a protocol gets when it names none,
    (optionally) a cheap spec factory ``spec(hydraulic=...)`` for checking options, and
    whether the factory takes the actuation options at all (a stand-in that does not has
    the direct motors only, and is built without them).

    ``current`` holds options a protocol's machine is built with today that a record may
    lack: option → (today's value, the accepted values). The factory's own default is
    what the records without the option ran, so a re-simulation of one builds that; a
    protocol writes today's value into every new record (`current_options`).

    ``fixed`` holds the factory keywords that make this version this version (the
    forwarder's contact model): `make` always passes them and refuses a caller's other
    value, so a name builds one machine only."""

    target: str | Callable[..., System]
    default_actuators: str = RECORDED_DEFAULT
    spec: str | Callable[..., SystemSpec] | None = None
    takes_options: bool = True
    current: Mapping[str, tuple[str, tuple[str, ...]]] = field(default_factory=dict)
    fixed: Mapping[str, object] = field(default_factory=dict)


# The forwarder's options a record may lack. Its held-log sensor counts the claw contacts
# of every substep since "period" (`sims.forwarder.system.HELD_SENSORS`), its hydraulic PI
# gains follow each joint's valve since "simc" (`sims.forwarder.spec.TUNINGS`), its
# hydraulic drive takes the joint damping off the right claw too since "zeroed" (the
# cylinder moves both claws, `sims.forwarder.system.COUPLED_CLAW_DAMPINGS`); records
# without them ran "instant", "crossover" and "kept".
_FORWARDER_CURRENT: Mapping[str, tuple[str, tuple[str, ...]]] = {
    "held_sensor": ("period", ("instant", "period")),
    "hydraulic_tuning": ("simc", ("crossover", "simc")),
    "coupled_claw_damping": ("zeroed", ("kept", "zeroed")),
}

# name -> entry; imported lazily so `import sims` stays cheap.
_REGISTRY: dict[str, _Entry] = {
    # The thesis's loader (§7.1) is a 2D test bench driven by linear and hinge motors
    # (eqs. 5.5/5.6), not a model of a named hydraulic machine: its protocols default to
    # those motors, and its hydraulic values (sims/README.md) have no published source.
    # Its claws opened back past the angle at which they reach under a log let a log on
    # their tips drop since "drop" (`sims.loader2d.system.OPEN_CLAWS`); records without
    # the option ran "hold".
    "loader2d-v1": _Entry(
        "sims.loader2d:Loader2D",
        "direct",
        "sims.loader2d.dimensions:make_spec",
        current={"open_claws": ("drop", ("hold", "drop"))},
    ),
    # The Valmet 830's crane is valve-controlled hydraulics; a study of how it feels
    # gets the dead time, spool lag and flow-limited speeds unless it asks otherwise.
    # Its wheels touch the ground with their cylinders and every body stays awake.
    "forwarder830-v1": _Entry(
        "sims.forwarder:Forwarder830",
        "hydraulic",
        "sims.forwarder.spec:default_spec",
        current=_FORWARDER_CURRENT,
        fixed={"lean": False},
    ),
    # The same crane, grapple and logs on the lean contact model (`sims.forwarder.model`):
    # a sphere tread per wheel on the ground, resting logs asleep, rolling friction on
    # the stakes. Raw mj_step about a third cheaper (benchmarks/README.md). A different
    # contact model, so a system of its own, and v1's records still build v1; opt-in:
    # the treads change how the crane answers a grapple pressed on the ground, and the
    # seed-1 pilot's guidance times left v1's 95 % interval (issue 21).
    "forwarder830-v2": _Entry(
        "sims.forwarder:Forwarder830",
        "hydraulic",
        "sims.forwarder.spec:default_spec",
        current=_FORWARDER_CURRENT,
        fixed={"lean": True},
    ),
}
# The systems this package ships (`register` may add others, e.g. test stand-ins).
SHIPPED: tuple[str, ...] = tuple(sorted(_REGISTRY))


def names() -> tuple[str, ...]:
    """The registered system names."""
    return tuple(sorted(_REGISTRY))


def register(
    name: str,
    target: str | Callable[..., System],
    *,
    default_actuators: str = RECORDED_DEFAULT,
    spec: str | Callable[..., SystemSpec] | None = None,
    takes_options: bool = False,
) -> None:
    """Register a factory (a callable or a ``"module:attr"`` string) under a versioned name.

    With ``takes_options`` the factory is given ``actuators`` (and any ``joints``) as
    keywords; without, the system has the direct motors only."""
    if name in _REGISTRY:
        raise ValueError(f"system {name!r} is already registered")
    _REGISTRY[name] = _Entry(target, check_actuators(default_actuators), spec, takes_options)


def _entry(name: str) -> _Entry:
    try:
        return _REGISTRY[name]
    except KeyError:
        raise KeyError(f"unknown system {name!r}; registered: {', '.join(names())}") from None


def _resolve(target: str | Callable[..., Any]) -> Callable[..., Any]:
    if isinstance(target, str):
        module, attr = target.split(":")
        return getattr(import_module(module), attr)
    return target


def default_actuators(name: str) -> str:
    """The actuators a protocol naming system ``name`` gets when it sets none."""
    return _entry(name).default_actuators


def current_options(name: str) -> dict[str, str]:
    """The options (beyond ``actuators``) a protocol naming system ``name`` is built with
    today; a record without one ran the factory's default (`_Entry.current`)."""
    return {key: value for key, (value, _) in _entry(name).current.items()}


# the actuation options every machine's `make` takes (`sims.actuation`)
ACTUATION_OPTIONS = ("actuators", "joints")


def option_names(name: str) -> frozenset[str]:
    """Every option system ``name`` is built with: the actuation ones and those its entry
    records (`current_options`) — what a record of its options may hold."""
    return frozenset((*ACTUATION_OPTIONS, *_entry(name).current))


def check_options(name: str, options: Mapping[str, Any]) -> None:
    """Raise `sims.actuation.OptionError` if ``options`` cannot build system ``name``
    (unknown actuators, a joint the machine lacks, a value out of range). A system
    registered without a spec factory has its joints checked only when it is made."""
    actuators = check_actuators(options.get("actuators", RECORDED_DEFAULT))
    joints = options.get("joints")
    entry = _entry(name)
    for key, (_, accepted) in entry.current.items():
        if key in options and options[key] not in accepted:
            raise OptionError(
                key,
                f"unknown {key} {options[key]!r}",
                f"use one of {', '.join(map(repr, accepted))}",
            )
    if not entry.takes_options and (actuators != RECORDED_DEFAULT or joints):
        raise OptionError(
            "actuators", f"{name} has the direct motors only", "remove the actuation options"
        )
    spec = entry.spec
    if joints and spec is not None:
        with_overrides(_resolve(spec)(hydraulic=actuators == "hydraulic", **entry.fixed), joints)
    elif joints and actuators != "hydraulic":
        raise OptionError(
            "joints",
            "per-joint overrides apply to hydraulic actuators only",
            'set actuators = "hydraulic" or remove the joints table',
        )


def make(name: str, **kwargs: object) -> System:
    """Build the system registered as ``name`` (e.g. ``"loader2d-v1"``); ``kwargs`` go to
    its factory (``actuators``, ``joints``, and machine-specific ones such as
    ``held_sensor``) with the entry's ``fixed`` keywords, which a caller cannot change
    (the forwarder's ``lean`` is its version: ``forwarder830-v2``).
    Without ``actuators`` a shipped machine has the direct motors (`RECORDED_DEFAULT`)."""
    entry = _entry(name)
    for key, value in entry.fixed.items():
        if key in kwargs and kwargs[key] != value:
            raise ValueError(
                f"{name} is built with {key}={value!r}; another {key} is another system"
            )
    if not entry.takes_options:
        check_options(name, kwargs)
        kwargs = {k: v for k, v in kwargs.items() if k not in ACTUATION_OPTIONS}
    return _resolve(entry.target)(**{**kwargs, **entry.fixed})


__all__ = [
    "SHIPPED",
    "OptionError",
    "check_options",
    "current_options",
    "default_actuators",
    "make",
    "names",
    "option_names",
    "register",
]
