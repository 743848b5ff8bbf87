"""Protocol files: TOML read once, at the edge, into frozen typed objects.

A protocol is data (``protocols/*.toml``, schema in ``protocols/README.md``). This module
is the only place that sees its dicts: `load_protocol` checks every table, refuses
unknown keys (suggesting the closest known one, to catch typos), checks each condition's
mode parameters against the mode registry, and returns a `Protocol`. Every problem is a
`UserError` naming the file, the field as a dotted path (``conditions[2].params.lookahead``,
array indices from 0) and the fix, which the CLI prints on one line with exit status 2.

What cannot be checked without building the machine (region names, scenario fields) is
checked by `atvs validate` and again when a session starts (`check_against_system`).
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import hashlib
import math
import reprlib
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from typing import Protocol as TypingProtocol

from analysis.plan import AnalysisPlan, PlanError, plan_from_table
from atvs_study.counterbalance import KINDS as COUNTERBALANCE_KINDS
from atvs_study.data_layout import ID_PATTERN, ID_RULE, SCHEMA
from atvs_study.errors import UserError
from atvs_study.goal import TaskGoal
from atvs_study.modes import registry as mode_registry
from atvs_study.operators.base import AXES, BUTTONS
from atvs_study.operators.joystick import DEVICE_CHOICES, JoystickMapping
from atvs_study.operators.joystick import AxisBinding as JoyAxis
from atvs_study.operators.joystick import ButtonBinding as JoyButton
from sims.base import System

ParamValue = float | int | bool | str

QUESTIONNAIRES: tuple[str, ...] = ("tlx",)
LAYOUTS: tuple[str, ...] = ("gamepad", "two_sticks")

# --- limits: what a protocol that validates may ask for (each refusal names its bound) -----
# Generous for any study we can imagine, small enough that a validated file always runs:
# a trial's work is time_limit × physics rate substeps, a session's the trial count.
MAX_SEED = 2**63 - 1  # seeds are drawn from and passed on as 64-bit numbers
MAX_NAME = 200  # characters of a title, label or free-text parameter
MAX_TEXT = 20_000  # characters of an instructions text
MAX_LIST = 1_000  # entries of any list (design.seeds, …)
MAX_CONDITIONS = 64
MAX_SCENARIOS = 64
MAX_TRIALS_PER_CONDITION = 200  # practice + measured
MAX_TRIALS_PER_SESSION = 1_000
CONTROL_RATE = (1.0, 1_000.0)  # Hz
PHYSICS_RATE = (1.0, 20_000.0)  # Hz
FRAME_RATE = (1.0, 240.0)  # Hz
MAX_TIME_LIMIT = 3_600.0  # s of simulated time per trial
MAX_LOGS = 100
MAX_DEVICE_INDEX = 63  # joystick slot, axis or button number
# A scenario parameter is a scalar or a short flat array of scalars (a (lo, hi) range).
MAX_SCENARIO_ARRAY = 16

# Values are echoed in one-line errors: a 100 KB string, a 4,000-digit number or a deeply
# nested array is shown cut short, never in full.
_SHORT = reprlib.Repr()
_SHORT.maxstring = _SHORT.maxother = _SHORT.maxlong = 60
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxdict = 2, 4, 4


def _shown(value: Any) -> str:
    return _SHORT.repr(value)


def _cut(text: str, limit: int = 160) -> str:
    """A message from elsewhere (a scenario's own check), cut to one short line."""
    text = " ".join(text.split())
    return text if len(text) <= limit else f"{text[: limit - 1]}…"


# --- the typed protocol -------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Study:
    id: str
    title: str
    seed: int  # base of every participant's session seed (orders, trial seeds)
    instructions: str


@dataclass(frozen=True, kw_only=True)
class Rates:
    """Control and physics rates in Hz; ``None`` means the system's default."""

    control: float | None
    physics: float | None
    frame: float  # frames the window is offered per second (it may draw fewer)


@dataclass(frozen=True, kw_only=True)
class TaskSpec:
    """The goal plus the success criterion and time-out of every trial.

    A log is delivered when its centre lies inside ``goal.target``, the grapple does not
    hold it and it has moved slower than ``rest_speed`` for ``settle_time``; a trial
    succeeds when ``goal.logs`` logs are delivered and times out at ``time_limit``.
    """

    goal: TaskGoal
    time_limit: float
    settle_time: float
    rest_speed: float


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """A named starting situation; ``params`` set fields of the system's scenario type."""

    name: str
    params: tuple[tuple[str, Any], ...] = ()

    def param_dict(self) -> dict[str, Any]:
        return dict(self.params)


@dataclass(frozen=True, kw_only=True)
class Design:
    counterbalance: str  # one of counterbalance.KINDS
    practice_trials: int  # per condition, before the measured ones
    measured_trials: int  # per condition
    order: tuple[str, ...]  # condition ids in base order (file order unless given)
    seeds: tuple[int, ...]  # fixed scenario seeds cycled over repetitions; () = drawn


@dataclass(frozen=True, kw_only=True)
class Condition:
    """One level of the independent variable: a mode with its resolved parameters."""

    id: str
    mode: str
    label: str
    instructions: str
    params: tuple[tuple[str, ParamValue], ...]  # every parameter, defaults filled in
    given: tuple[tuple[str, ParamValue], ...]  # what the file set explicitly

    def param_dict(self) -> dict[str, ParamValue]:
        return dict(self.params)


@dataclass(frozen=True, kw_only=True)
class InputMapping:
    """The protocol's ``[input]``: the device mapping the operators read, plus set-up."""

    layout: str  # "gamepad" or "two_sticks": the defaults the bindings start from
    mapping: JoystickMapping  # device axes/buttons → logical AXES/BUTTONS, dead-zone
    calibrate: bool  # run the stick check at session start (joysticks only)


@dataclass(frozen=True, kw_only=True)
class Questionnaires:
    after_block: tuple[str, ...]  # e.g. ("tlx",): given after each condition block


@dataclass(frozen=True, kw_only=True)
class Protocol:
    source: Path  # the file as given
    raw: bytes = field(repr=False)  # exactly the bytes that were validated and hashed
    sha256: str
    schema: int
    study: Study
    system: str
    rates: Rates
    task: TaskSpec
    design: Design
    scenarios: tuple[Scenario, ...]
    conditions: tuple[Condition, ...]
    input: InputMapping
    questionnaires: Questionnaires
    analysis: AnalysisPlan = field(default_factory=AnalysisPlan)

    def condition(self, condition_id: str) -> Condition:
        for c in self.conditions:
            if c.id == condition_id:
                return c
        raise KeyError(condition_id)


# --- the mode registry ----------------------------------------------------------------------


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


# --- reading ------------------------------------------------------------------------------

_MISSING: Any = object()


def _closest(key: str, known: tuple[str, ...]) -> str:
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    if close:
        return f"did you mean {close[0]!r}?"
    return f"known keys: {', '.join(known)}" if known else "remove it"


class _Table:
    """One TOML table being read: typed getters, and unknown keys refused on entry."""

    def __init__(self, file: str, data: Any, path: str, known: tuple[str, ...]) -> None:
        self.file, self.path, self.known = file, path, known
        if not isinstance(data, dict):
            raise self.error("", f"must be a table, got {_kind(data)}", "write it as [section]")
        self.data = data
        for key in data:
            if key not in known:
                raise self.error(key, "unknown key", _closest(key, known))

    def where(self, key: str) -> str:
        if not key:
            return self.path or "(top level)"
        if len(key) > 60:  # a key is echoed too: a pasted 100 KB key is cut
            key = f"{key[:40]}…({len(key)} characters)"
        return f"{self.path}.{key}" if self.path else key

    def error(self, key: str, problem: str, fix: str = "") -> UserError:
        return UserError(f"{self.file}: {self.where(key)}", problem, fix)

    def has(self, key: str) -> bool:
        return key in self.data

    def _get(self, key: str, default: Any) -> Any:
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            raise self.error(key, "is missing", f"add {key} = …")
        return default

    def string(
        self,
        key: str,
        default: Any = _MISSING,
        *,
        choices: tuple[str, ...] = (),
        max_length: int = MAX_NAME,
    ) -> str:
        value = self._get(key, default)
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, got {_kind(value)}", 'quote it: "…"')
        if choices and value not in choices:
            close = difflib.get_close_matches(value[:100], choices, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise self.error(
                key, f"{_shown(value)} is not allowed", f"{hint}use one of {', '.join(choices)}"
            )
        if len(value) > max_length:
            raise self.error(
                key,
                f"is {len(value)} characters long, more than {max_length}",
                f"shorten it to {max_length} characters or fewer",
            )
        return value

    def ident(self, key: str, default: Any = _MISSING) -> str:
        value = self.string(key, default)
        if not ID_PATTERN.fullmatch(value):
            raise self.error(key, f"{_shown(value)} is not a valid id", f"use {ID_RULE}")
        return value

    def integer(
        self,
        key: str,
        default: Any = _MISSING,
        *,
        minimum: int | None = None,
        maximum: int = MAX_SEED,
    ) -> int:
        value = self._get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"must be a whole number, got {_kind(value)}", f"e.g. {key} = 1")
        if minimum is not None and value < minimum:
            raise self.error(
                key, f"must be >= {minimum}, got {_shown(value)}", f"use {minimum} or more"
            )
        if value > maximum:
            raise self.error(
                key, f"must be <= {maximum}, got {_shown(value)}", f"use {maximum} or less"
            )
        return value

    def number(
        self,
        key: str,
        default: Any = _MISSING,
        *,
        positive: bool = False,
        minimum: float | None = None,
        maximum: float | None = None,
    ) -> float:
        """A finite number; ``None`` only when that is the default (the key is absent)."""
        value = self._get(key, default)
        if value is None:
            return value
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(key, f"must be a number, got {_kind(value)}", f"e.g. {key} = 1.0")
        number = _finite(value)
        if number is None:
            raise self.error(
                key, f"must be a finite number, got {_shown(value)}", f"e.g. {key} = 1.0"
            )
        if positive and not number > 0:
            raise self.error(key, f"must be > 0, got {_shown(value)}", "use a positive number")
        if minimum is not None and number < minimum:
            raise self.error(
                key, f"must be >= {minimum:g}, got {_shown(value)}", f"use {minimum:g} or more"
            )
        if maximum is not None and number > maximum:
            raise self.error(
                key, f"must be <= {maximum:g}, got {_shown(value)}", f"use {maximum:g} or less"
            )
        return number

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        value = self._get(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false, got {_kind(value)}", f"{key} = true")
        return value

    def strings(self, key: str, default: Any = _MISSING) -> tuple[str, ...]:
        value = self._list(key, default)
        if not all(isinstance(v, str) and len(v) <= MAX_NAME for v in value):
            raise self.error(
                key, f"must be a list of strings of up to {MAX_NAME} characters", '["a", "b"]'
            )
        return tuple(value)

    def integers(
        self, key: str, default: Any = _MISSING, *, minimum: int = 0, maximum: int = MAX_SEED
    ) -> tuple[int, ...]:
        value = self._list(key, default)
        ok = all(
            isinstance(v, int) and not isinstance(v, bool) and minimum <= v <= maximum
            for v in value
        )
        if not ok:
            raise self.error(
                key, f"must be a list of whole numbers {minimum}..{maximum}", "[1, 2, 3]"
            )
        return tuple(value)

    def _list(self, key: str, default: Any) -> list[Any] | tuple[Any, ...]:
        value = self._get(key, default)
        if not isinstance(value, list | tuple):
            raise self.error(key, f"must be a list, got {_kind(value)}", f"{key} = [ … ]")
        if len(value) > MAX_LIST:
            raise self.error(
                key, f"has {len(value)} entries, more than {MAX_LIST}", "list fewer entries"
            )
        return value

    def table(self, key: str, known: tuple[str, ...], *, required: bool = False) -> _Table:
        if key not in self.data and required:
            raise self.error(key, "is missing", f"add a [{self.where(key)}] table")
        return _Table(self.file, self.data.get(key, {}), self.where(key), known)

    def raw_table(self, key: str) -> dict[str, Any]:
        """A table whose keys are checked elsewhere (mode or scenario parameters).

        Its values are checked here as values: a finite number, a whole number within
        ±MAX_SEED, true/false, a string of up to MAX_NAME characters, or a flat array of
        up to MAX_SCENARIO_ARRAY of those (a range such as ``log_length = [3.0, 3.5]``).
        What each name means is for the mode or the scenario to check.
        """
        value = self.data.get(key, {})
        if not isinstance(value, dict):
            raise self.error(key, f"must be a table, got {_kind(value)}", f"{key} = {{ … }}")
        sub = _Table(self.file, value, self.where(key), tuple(value))
        for name, item in value.items():
            if isinstance(item, list):
                if len(item) > MAX_SCENARIO_ARRAY:
                    raise sub.error(
                        name,
                        f"has {len(item)} entries, more than {MAX_SCENARIO_ARRAY}",
                        "give a short list, e.g. a [low, high] range",
                    )
                for i, entry in enumerate(item):
                    sub.scalar(f"{name}[{i}]", entry)
            else:
                sub.scalar(name, item)
        return value

    def scalar(self, key: str, value: Any) -> None:
        """Refuse a parameter value that is not a plain, bounded scalar (see `raw_table`)."""
        if isinstance(value, bool):
            return
        if isinstance(value, str):
            if len(value) > MAX_NAME:
                raise self.error(
                    key,
                    f"is {len(value)} characters long, more than {MAX_NAME}",
                    f"shorten it to {MAX_NAME} characters or fewer",
                )
            return
        if isinstance(value, int):
            if abs(value) > MAX_SEED:
                raise self.error(
                    key, f"{_shown(value)} is out of range", f"use a number within ±{MAX_SEED}"
                )
            return
        if isinstance(value, float):
            if not math.isfinite(value):
                raise self.error(
                    key, f"must be a finite number, got {value}", "give a finite value"
                )
            return
        raise self.error(
            key,
            f"must be a number, true/false or a string, got {_kind(value)}",
            "give a plain value (arrays only one level deep)",
        )

    def array_of_tables(
        self, key: str, known: tuple[str, ...], *, max_items: int = MAX_LIST
    ) -> list[_Table]:
        value = self.data.get(key, [])
        if not isinstance(value, list):
            raise self.error(key, f"must be an array of tables, got {_kind(value)}", f"[[{key}]]")
        if len(value) > max_items:
            raise self.error(
                key, f"has {len(value)} entries, more than {max_items}", f"use {max_items} or fewer"
            )
        return [_Table(self.file, v, f"{self.where(key)}[{i}]", known) for i, v in enumerate(value)]


def _finite(value: int | float) -> float | None:
    """``value`` as a finite float, or None (NaN, ±inf, or an integer too large for a float)."""
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return f"{str(value).lower()} (a boolean)"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "a list"
    return f"{_shown(value)} (a {type(value).__name__})"


# --- sections -----------------------------------------------------------------------------

_TOP = (
    "schema",
    "study",
    "system",
    "rates",
    "task",
    "design",
    "scenarios",
    "conditions",
    "input",
    "questionnaires",
    "analysis",
)


def _study(top: _Table) -> Study:
    t = top.table("study", ("id", "title", "seed", "instructions"), required=True)
    sid = t.ident("id")
    return Study(
        id=sid,
        title=t.string("title", sid),
        seed=t.integer("seed", 0, minimum=0),
        instructions=t.string("instructions", "", max_length=MAX_TEXT),
    )


def _rates(top: _Table) -> Rates:
    t = top.table("rates", ("control", "physics", "frame"))
    control = t.number("control", None, minimum=CONTROL_RATE[0], maximum=CONTROL_RATE[1])
    physics = t.number("physics", None, minimum=PHYSICS_RATE[0], maximum=PHYSICS_RATE[1])
    if control is not None and physics is not None:
        _check_rates(t, "physics", control, physics)
    frame = t.number("frame", 30.0, minimum=FRAME_RATE[0], maximum=FRAME_RATE[1])
    return Rates(control=control, physics=physics, frame=frame)


def _check_rates(t: _Table, key: str, control: float, physics: float) -> None:
    """Physics must be a whole multiple of control (the substeps of one control period)."""
    ratio = physics / control  # both within their bounds: finite, ≥ 1
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise t.error(
            key,
            f"{physics:g} Hz physics is not a whole multiple of {control:g} Hz control",
            f"use e.g. physics = {control * max(1, round(ratio)):g}",
        )


def _task(top: _Table) -> TaskSpec:
    t = top.table(
        "task",
        ("source", "target", "logs", "time_limit", "settle_time", "rest_speed"),
        required=True,
    )
    source, target = t.string("source"), t.string("target")
    if source == target:
        raise t.error(
            "target",
            f"is the same region as task.source ({source!r})",
            "deliver the logs to another region",
        )
    logs = t.integer("logs", 1, minimum=1, maximum=MAX_LOGS)
    time_limit = t.number("time_limit", 120.0, positive=True, maximum=MAX_TIME_LIMIT)
    # settle_time may exceed time_limit: such trials time out, which is an outcome
    settle_time = t.number("settle_time", 0.5, minimum=0.0, maximum=60.0)
    return TaskSpec(
        goal=TaskGoal(source=source, target=target, logs=logs),
        time_limit=time_limit,
        settle_time=settle_time,
        rest_speed=t.number("rest_speed", 0.05, positive=True, maximum=10.0),
    )


def _scenarios(top: _Table) -> tuple[Scenario, ...]:
    if not top.has("scenarios"):
        return (Scenario(name="default"),)
    tables = top.array_of_tables("scenarios", ("name", "params"), max_items=MAX_SCENARIOS)
    if not tables:
        raise top.error("scenarios", "is empty", "add at least one [[scenarios]] or remove it")
    out: list[Scenario] = []
    for t in tables:
        name = t.ident("name")
        if any(s.name == name for s in out):
            raise t.error("name", f"scenario {name!r} is defined twice", "give it another name")
        out.append(Scenario(name=name, params=tuple(sorted(t.raw_table("params").items()))))
    return tuple(out)


def _conditions(top: _Table, registry: ModeRegistry) -> tuple[Condition, ...]:
    tables = top.array_of_tables(
        "conditions", ("id", "mode", "label", "instructions", "params"), max_items=MAX_CONDITIONS
    )
    if not tables:
        raise top.error("conditions", "no conditions", "add at least one [[conditions]] table")
    names = registry.names()
    out: list[Condition] = []
    for t in tables:
        cid = t.ident("id")
        if any(c.id == cid for c in out):
            raise t.error(
                "id", f"condition {cid!r} is defined twice", "give each condition its own id"
            )
        mode = t.string("mode", choices=names)
        given = t.raw_table("params")
        try:
            resolved = registry.resolve(mode, given)
        except KeyError as exc:
            key = str(exc.args[0]) if exc.args else "?"
            raise t.error(
                f"params.{key}",
                f"unknown parameter of mode {mode!r}",
                _closest(key, registry.param_names(mode)),
            ) from None
        except ValueError as exc:
            key, _, problem = str(exc).partition(": ")
            raise t.error(f"params.{key}", problem or str(exc), "see `atvs modes`") from None
        out.append(
            Condition(
                id=cid,
                mode=mode,
                label=t.string("label", cid),
                instructions=t.string("instructions", "", max_length=MAX_TEXT),
                params=tuple(sorted(resolved.items())),
                given=tuple(sorted(given.items())),
            )
        )
    return tuple(out)


def _design(top: _Table, conditions: tuple[Condition, ...]) -> Design:
    t = top.table(
        "design", ("counterbalance", "practice_trials", "measured_trials", "order", "seeds")
    )
    kind = t.string("counterbalance", "latin", choices=COUNTERBALANCE_KINDS)
    ids = tuple(c.id for c in conditions)
    order = ids
    if t.has("order"):
        if kind != "fixed":
            raise t.error(
                "order",
                f'only applies to counterbalance = "fixed" (this protocol uses {kind!r})',
                'remove design.order or set design.counterbalance = "fixed"',
            )
        order = t.strings("order")
        if sorted(order) != sorted(ids):
            raise t.error(
                "order",
                f"must list every condition id exactly once; got {list(order)}",
                f"use a permutation of {list(ids)}",
            )
    practice = t.integer("practice_trials", 1, minimum=0, maximum=MAX_TRIALS_PER_CONDITION)
    measured = t.integer("measured_trials", 4, minimum=1, maximum=MAX_TRIALS_PER_CONDITION)
    if practice + measured > MAX_TRIALS_PER_CONDITION:
        raise t.error(
            "practice_trials",
            f"{practice} practice + {measured} measured trials per condition is more than "
            f"{MAX_TRIALS_PER_CONDITION}",
            "plan fewer trials per condition",
        )
    per_session = len(ids) * (practice + measured)
    if per_session > MAX_TRIALS_PER_SESSION:
        raise t.error(
            "measured_trials",
            f"{len(ids)} conditions × {practice + measured} trials = {per_session} trials per "
            f"session, more than {MAX_TRIALS_PER_SESSION}",
            "plan fewer trials or split the study into sessions",
        )
    return Design(
        counterbalance=kind,
        practice_trials=practice,
        measured_trials=measured,
        order=order,
        seeds=t.integers("seeds", ()),
    )


def _binding(t: _Table, name: str, cls: type, index_key: str) -> Any:
    """One channel's binding: a table ``{ device = 0, <index_key> = 3 }`` or "none"."""
    value = t.data[name]
    if value == "none":
        return None
    known = ("device", index_key, "invert") if index_key == "axis" else ("device", index_key)
    b = t.table(name, known)
    kwargs: dict[str, Any] = {
        "device": b.integer("device", 0, minimum=0, maximum=MAX_DEVICE_INDEX),
        index_key: b.integer(index_key, minimum=0, maximum=MAX_DEVICE_INDEX),
    }
    if index_key == "axis":
        kwargs["invert"] = b.boolean("invert", False)
    return cls(**kwargs)


def _input(top: _Table) -> InputMapping:
    t = top.table(
        "input",
        (
            "device",
            "layout",
            "deadzone",
            "centre_tolerance",
            "range_required",
            "calibrate",
            "axes",
            "buttons",
        ),
    )
    layout = t.string("layout", "gamepad", choices=LAYOUTS)
    base = JoystickMapping() if layout == "gamepad" else JoystickMapping.two_sticks()
    overrides: dict[str, Any] = {
        "device": t.string("device", base.device, choices=DEVICE_CHOICES),
        "deadzone": t.number("deadzone", base.deadzone, minimum=0.0, maximum=0.49),
        "centre_tolerance": t.number(
            "centre_tolerance", base.centre_tolerance, positive=True, maximum=0.99
        ),
        "range_required": t.number(
            "range_required", base.range_required, positive=True, maximum=1.0
        ),
    }
    for key, names, cls, index_key in (
        ("axes", AXES, JoyAxis, "axis"),
        ("buttons", BUTTONS, JoyButton, "button"),
    ):
        if t.has(key):
            sub = t.table(key, names)
            for name in names:
                if sub.has(name):
                    overrides[name] = _binding(sub, name, cls, index_key)
    try:
        mapping = dataclasses.replace(base, **overrides)
    except ValueError as exc:
        raise t.error("", str(exc), "see protocols/README.md, [input]") from None
    seen: dict[tuple[str, int, int], str] = {}
    for group, names in (("axes", AXES), ("buttons", BUTTONS)):
        for name in names:
            b = getattr(mapping, name)
            if b is None:
                continue
            slot = (group, b.device, b.axis if group == "axes" else b.button)
            if slot in seen:
                raise t.error(
                    f"{group}.{name}",
                    f"device {slot[1]} {group[:-1]} {slot[2]} is already mapped to {seen[slot]}",
                    'map it to one logical channel only, or set the other to "none"',
                )
            seen[slot] = name
    return InputMapping(layout=layout, mapping=mapping, calibrate=t.boolean("calibrate", True))


def _questionnaires(top: _Table) -> Questionnaires:
    t = top.table("questionnaires", ("after_block",))
    after = t.strings("after_block", ())
    for i, name in enumerate(after):
        if name not in QUESTIONNAIRES:
            raise t.error(
                f"after_block[{i}]",
                f"unknown questionnaire {name!r}",
                f"known: {', '.join(QUESTIONNAIRES)}",
            )
    return Questionnaires(after_block=after)


def _analysis(top: _Table, conditions: tuple[Condition, ...]) -> AnalysisPlan:
    """The declared analysis; its rules live with the statistics (``analysis.plan``)."""
    modes = list(dict.fromkeys(c.mode for c in conditions))
    try:
        return plan_from_table(top.data.get("analysis"), modes=modes)
    except PlanError as exc:
        raise UserError(f"{top.file}: {exc.field}", exc.problem, exc.fix) from None


def parse_protocol(raw: bytes, source: Path, *, registry: ModeRegistry | None = None) -> Protocol:
    """A `Protocol` from the bytes of a TOML file; ``source`` names it in errors."""
    file = str(source)
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise UserError(file, f"is not UTF-8 text ({exc.reason})", "save it as UTF-8") from None
    except tomllib.TOMLDecodeError as exc:
        raise UserError(
            f"{file}: (syntax)", f"not valid TOML: {exc}", "fix the line shown"
        ) from None
    except RecursionError:
        raise UserError(
            f"{file}: (syntax)",
            "arrays or inline tables are nested too deeply to read",
            "no protocol value nests more than one array deep; remove the nesting",
        ) from None
    except ValueError as exc:  # a whole number longer than Python converts (4,300 digits)
        raise UserError(
            f"{file}: (syntax)",
            f"a value cannot be read ({str(exc).split(';')[0]})",
            f"no protocol value is that large; whole numbers are at most {MAX_SEED}",
        ) from None
    top = _Table(file, data, "", _TOP)
    schema = top.integer("schema", SCHEMA)
    if schema != SCHEMA:
        raise top.error(
            "schema",
            f"this runner reads schema {SCHEMA}, the file says {schema}",
            f"set schema = {SCHEMA} and check the file against protocols/README.md",
        )
    system = top.table("system", ("name",), required=True).string("name")
    conditions = _conditions(top, registry or default_registry())
    return Protocol(
        source=source,
        raw=raw,
        sha256=hashlib.sha256(raw).hexdigest(),
        schema=schema,
        study=_study(top),
        system=system,
        rates=_rates(top),
        task=_task(top),
        design=_design(top, conditions),
        scenarios=_scenarios(top),
        conditions=conditions,
        input=_input(top),
        questionnaires=_questionnaires(top),
        analysis=_analysis(top, conditions),
    )


def load_protocol(path: str | Path, *, registry: ModeRegistry | None = None) -> Protocol:
    """Read and check a protocol file; every problem is a `UserError` (file, field, fix)."""
    source = Path(path)
    try:
        raw = source.read_bytes()
    except FileNotFoundError:
        raise UserError(str(source), "no such file", "check the path to the protocol") from None
    except IsADirectoryError:
        raise UserError(str(source), "is a folder", "give the protocol's .toml file") from None
    except OSError as exc:
        raise UserError(str(source), f"cannot be read ({exc.strerror})") from None
    protocol = parse_protocol(raw, source, registry=registry)
    try:
        import sims

        known = sims.names()
    except ImportError:  # pragma: no cover - sims is part of this repository
        known = ()
    if known and protocol.system not in known:
        close = difflib.get_close_matches(protocol.system, known, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise UserError(
            f"{source}: system.name",
            f"unknown system {protocol.system!r}",
            f"{hint}registered: {', '.join(known)}",
        )
    return protocol


# --- checks that need the machine ---------------------------------------------------------


def scenario_object(
    protocol: Protocol, scenario: Scenario, default: object | None
) -> object | None:
    """The system's scenario for ``scenario``: its default with the protocol's fields set.

    A system's scenario is a frozen dataclass (e.g. ``LoaderScenario``); the system shows
    its current one as ``system.scenario`` (read right after it is built, so this is its
    default). No parameters means the system's default.
    """
    params = scenario.param_dict()
    if not params:
        # The default object itself, not None: a system keeps its last scenario on None.
        return default
    index = protocol.scenarios.index(scenario)
    where = f"{protocol.source}: scenarios[{index}].params"
    if default is None or not dataclasses.is_dataclass(default):
        raise UserError(
            where, f"{protocol.system} takes no scenario parameters", "remove the params table"
        )
    fields = tuple(f.name for f in dataclasses.fields(default))
    for key in params:
        if key not in fields:
            raise UserError(f"{where}.{key}", "unknown scenario parameter", _closest(key, fields))
        problem = _field_mismatch(getattr(default, key), params[key])
        if problem:
            raise UserError(f"{where}.{key}", problem, "see the system's scenario fields")
    try:
        return dataclasses.replace(default, **{k: _as_field(v) for k, v in params.items()})
    except (TypeError, ValueError) as exc:
        raise UserError(where, _cut(str(exc)), "see the system's scenario fields") from None


def _as_field(value: Any) -> Any:
    # TOML arrays become lists; scenario dataclasses take (lo, hi) tuples.
    return tuple(value) if isinstance(value, list) else value


def _field_mismatch(default: Any, value: Any) -> str | None:
    """Why ``value`` cannot stand for a scenario field whose default is ``default``.

    The default says the type: a number, a whole number, true/false, a string, or a
    tuple of those (given as an array; the scenario checks its length and order). A field
    holding objects (the forwarder's log shapes) is not a protocol value.
    """
    if isinstance(default, tuple):
        if not isinstance(value, list):
            return f"must be an array like {list(default)!r}, got {_kind(value)}"
        kinds = {type(d) for d in default}
        if not kinds <= {bool, int, float, str}:
            return "cannot be set in a protocol (it holds objects, not values)"
        for item in value:
            if default and _field_mismatch(default[0], item):
                return f"entries must be like {default[0]!r}, got {_shown(item)}"
        return None
    if isinstance(default, bool):
        return None if isinstance(value, bool) else f"must be true or false, got {_kind(value)}"
    if isinstance(default, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
        return None if ok else f"must be a whole number, got {_kind(value)}"
    if isinstance(default, float):
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        return None if ok else f"must be a number, got {_kind(value)}"
    if isinstance(default, str):
        return None if isinstance(value, str) else f"must be a string, got {_kind(value)}"
    return "cannot be set in a protocol (it holds objects, not values)"


def check_against_system(protocol: Protocol, system: System) -> dict[str, object | None]:
    """The protocol against a built system; returns scenario objects by name.

    Checked: region names, the rates against the system's defaults, every scenario's
    fields, that each scenario places its logs (a reset with seed 0) and holds at least
    ``task.logs`` of them, and ``joint_axes`` overrides against the machine's joints and
    the stick axes. The system is reset to its default scenario afterwards.
    """
    scene = system.scene()
    regions = tuple(r.name for r in scene.regions)
    for key in ("source", "target"):
        name = getattr(protocol.task.goal, key)
        if name not in regions:
            raise UserError(
                f"{protocol.source}: task.{key}",
                f"{protocol.system} has no region {_shown(name)}",
                f"use one of {', '.join(regions)}",
            )
    spec = system.spec
    rates = _Table(str(protocol.source), {}, "rates", ())
    _check_rates(
        rates,
        "physics" if protocol.rates.physics is not None else "control",
        protocol.rates.control or spec.control_rate,
        protocol.rates.physics or spec.physics_rate,
    )
    _check_joint_axes(protocol, spec)
    default = system.scenario
    scenarios = {s.name: scenario_object(protocol, s, default) for s in protocol.scenarios}
    for index, (name, scenario) in enumerate(scenarios.items()):
        where = f"{protocol.source}: scenarios[{index}]"
        try:
            first = system.reset(scenario=scenario, seed=0)
        except (TypeError, ValueError, ArithmeticError) as exc:
            raise UserError(
                f"{where}.params",
                f"scenario {name!r} cannot be set up: {_cut(str(exc))}",
                "see the system's scenario fields",
            ) from None
        placed = len(first.log_pos)
        if placed < protocol.task.goal.logs:
            raise UserError(
                f"{protocol.source}: task.logs",
                f"{protocol.task.goal.logs} logs to deliver, but scenario {name!r} places {placed}",
                "deliver fewer logs or place more in the scenario",
            )
    system.reset(scenario=default, seed=0)
    return scenarios


def _check_joint_axes(protocol: Protocol, spec: Any) -> None:
    """A condition's ``joint_axes`` override names joints of this machine and stick axes."""
    from atvs_study.modes.stick_layout import parse_joint_axes

    for index, condition in enumerate(protocol.conditions):
        text = condition.param_dict().get("joint_axes")
        if not isinstance(text, str) or not text:
            continue
        try:
            parse_joint_axes(text, spec)
        except ValueError as exc:
            raise UserError(
                f"{protocol.source}: conditions[{index}].params.joint_axes",
                _cut(str(exc).removeprefix("joint_axes: ")),
                'write joint=axis pairs, e.g. "boom=-left_y,rotator=left_twist"',
            ) from None


def cli_validate(args: argparse.Namespace) -> int:
    """``atvs validate FILE``: check a protocol file, and against its system when it builds."""
    protocol = load_protocol(args.protocol)
    note = ""
    try:
        import sims

        system = sims.make(protocol.system)
    except Exception as exc:  # a simulator that does not build is not the protocol's fault
        note = f" (regions and scenarios not checked: {protocol.system} did not build: {exc})"
    else:
        check_against_system(protocol, system)
    n = len(protocol.conditions)
    per = protocol.design.practice_trials + protocol.design.measured_trials
    print(
        f"{protocol.source}: ok — study {protocol.study.id}, {protocol.system}, {n} conditions, "
        f"{n * per} trials per session, counterbalance {protocol.design.counterbalance}{note}"
    )
    return 0
