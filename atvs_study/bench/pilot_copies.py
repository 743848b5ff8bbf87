"""Temporary protocols: reduced copies of the pilots (shorter, fewer trials) for the dry
run and interactive sections, written with a small TOML writer."""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError(f"TOML cannot hold {v}")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"not a TOML value: {type(v).__name__}")


def toml_dumps(data: Mapping[str, Any]) -> str:
    """TOML for a protocol-shaped mapping: scalars, tables, arrays of tables, inline tables
    below those (enough for protocol files; ``tomllib.loads`` reads it back equal)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not _is_table(v)]
    for k, v in data.items():
        if isinstance(v, Mapping):
            lines += ["", f"[{k}]", *(f"{a} = {_toml_value(b)}" for a, b in v.items())]
        elif _is_table(v):
            for item in v:
                lines += ["", f"[[{k}]]", *(f"{a} = {_toml_value(b)}" for a, b in item.items())]
    return "\n".join(lines) + "\n"


def _is_table(v: Any) -> bool:
    if isinstance(v, Mapping):
        return True
    return isinstance(v, list) and bool(v) and all(isinstance(x, Mapping) for x in v)


def write_protocol(
    source: Path,
    dest: Path,
    *,
    time_limit: float,
    measured_trials: int,
    practice_trials: int = 0,
    modes: Sequence[str] | None = None,
    study_id: str | None = None,
) -> Path:
    """A copy of protocol ``source`` with fewer/shorter trials (and only ``modes``).

    Seven parameters on purpose: source and destination, then keyword-only each field
    of the protocol a section shortens; a config object would be built once per call."""
    data = tomllib.loads(Path(source).read_text(encoding="utf-8"))
    data["task"]["time_limit"] = float(time_limit)
    data["design"]["practice_trials"] = practice_trials
    data["design"]["measured_trials"] = measured_trials
    if modes is not None:
        data["conditions"] = [c for c in data["conditions"] if c["mode"] in modes]
        data["design"].pop("order", None)
        data.pop("analysis", None)  # its reference mode may be gone; a bench copy is not analysed
    if study_id:
        data["study"]["id"] = study_id
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text(toml_dumps(data), encoding="utf-8")
    return dest
