"""Mutated protocols for the property tests: the two pilots with hostile edits.

A mutation picks a place in a pilot's parsed tree (a table key or an array entry) and
replaces, deletes, duplicates or nests it, or adds an unknown key. Values come from the
edges of what TOML allows (NaN, ±inf, 1e-308, 5,000-digit integers, 100 KB strings,
arrays nested hundreds deep) and from Hypothesis's own integers, floats and text.
Trees are written back as TOML by `to_toml`; a `Raw` leaf is written as its text, so
values Python cannot hold (a 5,000-digit integer) still reach the parser.

`valid_variant` makes smaller, plausible edits (rates, limits, parameters within their
declared ranges) for the property "what validates, runs".
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hypothesis import strategies as st

REPO = Path(__file__).resolve().parents[2]
PILOTS = ("pilot-loader", "pilot-forwarder")
PILOT_TREES: dict[str, dict[str, Any]] = {
    name: tomllib.loads((REPO / "protocols" / f"{name}.toml").read_text(encoding="utf-8"))
    for name in PILOTS
}


@dataclass(frozen=True)
class Raw:
    """A leaf written into the TOML text exactly as given."""

    text: str


Path_ = tuple[str | int, ...]


def _toml_value(value: Any) -> str:
    if isinstance(value, Raw):
        return value.text
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        items = (f"{json.dumps(k)} = {_toml_value(v)}" for k, v in value.items())
        return "{" + ", ".join(items) + "}"
    raise TypeError(type(value))


def to_toml(tree: dict[str, Any]) -> str:
    """The tree as TOML: one ``key = value`` line per top-level key, tables inline."""
    return "".join(f"{json.dumps(k)} = {_toml_value(v)}\n" for k, v in tree.items())


def paths(tree: Any, prefix: Path_ = ()) -> Iterator[Path_]:
    """Every place in the tree: table keys and array entries, depth first."""
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield (*prefix, k)
            yield from paths(v, (*prefix, k))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield (*prefix, i)
            yield from paths(v, (*prefix, i))


def _parent(tree: Any, path: Path_) -> Any:
    for step in path[:-1]:
        tree = tree[step]
    return tree


# Values at the edges of TOML and of the protocol's ranges.
EDGE_VALUES: tuple[Any, ...] = (
    Raw("nan"),
    Raw("-nan"),
    Raw("inf"),
    Raw("-inf"),
    Raw("1e-308"),
    Raw("5e-324"),
    Raw("1e308"),
    Raw("1e30"),
    Raw("-0.0"),
    Raw("9" * 5000),
    Raw("-" + "9" * 4000),
    Raw("[" * 3000 + "]" * 3000),
    Raw("{a = " * 300 + "1" + "}" * 300),
    Raw("[" * 40 + "1" + "]" * 40),
    0,
    -1,
    1,
    2**31,
    2**63,
    2**64,
    -(2**63),
    10**300,
    True,
    False,
    "",
    "none",
    "x" * 100_000,
    "\u00e9\u2603" * 50,
    [],
    [1, 2],
    [[1, [2]], {"a": 1}],
    {},
    {"a": {"b": 1}},
    0.5,
    1e-9,
    1e9,
)

_any_values = st.one_of(
    st.integers(),
    st.floats(),
    st.text(max_size=40),
    st.booleans(),
    st.lists(st.one_of(st.integers(-5, 5), st.floats(), st.text(max_size=5)), max_size=6),
)


@st.composite
def values(draw: st.DrawFn) -> Any:
    """An edge value seven times in ten (they find the bugs), else any value."""
    if draw(st.integers(0, 9)) < 7:
        return draw(st.sampled_from(EDGE_VALUES))
    return draw(_any_values)


OPS = ("replace", "replace", "replace", "delete", "unknown_key", "duplicate", "nest")


@st.composite
def malformed_protocols(draw: st.DrawFn) -> tuple[str, str]:
    """(pilot name, TOML text) with one to three hostile edits."""
    name = draw(st.sampled_from(PILOTS))
    tree = copy.deepcopy(PILOT_TREES[name])
    for _ in range(draw(st.integers(1, 3))):
        places = list(paths(tree))
        if not places:
            break
        # mostly a leaf value (a number, a string): that is where the edges matter
        leaves = [p for p in places if not isinstance(_parent(tree, p)[p[-1]], dict | list)]
        pool = leaves if leaves and draw(st.integers(0, 9)) < 7 else places
        path = draw(st.sampled_from(pool))
        parent, key = _parent(tree, path), path[-1]
        op = draw(st.sampled_from(OPS))
        if op == "replace":
            parent[key] = copy.deepcopy(draw(values()))  # edge values are shared objects
        elif op == "delete":
            del parent[key]
        elif op == "unknown_key":
            target = parent[key] if isinstance(parent[key], dict) else parent
            if isinstance(target, dict):
                target[draw(st.sampled_from(("x", "tiem_limit", "k" * 5000, "seed ")))] = 1
        elif op == "duplicate" and isinstance(parent, list):
            parent.extend([copy.deepcopy(parent[key])] * draw(st.sampled_from((1, 5, 2000))))
        elif op == "nest":
            parent[key] = [[parent[key]]]
    return name, to_toml(tree)


# --- plausible edits that must validate and run ---------------------------------------------

# (dotted path, strategy): each within the protocol's and the modes' stated ranges.
_PLAUSIBLE: tuple[tuple[Path_, st.SearchStrategy[Any]], ...] = (
    (("rates", "frame"), st.sampled_from((10, 20, 30))),
    (("task", "settle_time"), st.floats(0.0, 1.0)),  # shorter than any time limit
    (("task", "rest_speed"), st.floats(0.02, 0.5)),
    (("study", "seed"), st.integers(0, 2**63 - 1)),
    (("study", "title"), st.text(max_size=200)),
)


@st.composite
def valid_variants(draw: st.DrawFn, pilot: str) -> str:
    """A pilot with one to three plausible edits, one condition, one measured trial."""
    tree = copy.deepcopy(PILOT_TREES[pilot])
    # one participant, one short trial: the run is the property's cost
    cond = draw(st.integers(0, len(tree["conditions"]) - 1))
    tree["conditions"] = [tree["conditions"][cond]]
    tree.pop("analysis", None)  # its reference mode may be the condition just dropped
    tree["design"].update(practice_trials=0, measured_trials=1)
    tree["questionnaires"] = {"after_block": []}
    tree["task"]["time_limit"] = draw(st.floats(5.0, 15.0))
    for path, strategy in draw(
        st.lists(st.sampled_from(_PLAUSIBLE), min_size=1, max_size=3, unique_by=lambda p: p[0])
    ):
        _parent(tree, path)[path[-1]] = draw(strategy)
    if pilot == "pilot-loader" and draw(st.booleans()):  # control and a whole multiple
        control = draw(st.sampled_from((50, 100)))
        tree["rates"].update(control=control, physics=control * draw(st.sampled_from((2, 5))))
    if pilot == "pilot-loader" and draw(st.booleans()):
        params = tree["scenarios"][0]["params"]
        params["jitter"] = draw(st.floats(0.0, 0.3))
        params["n_logs"] = draw(st.integers(1, 3))
    return to_toml(tree)
