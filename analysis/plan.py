"""The declared analysis of a study: the protocol's ``[analysis]`` table.

```toml
[analysis]
primary = ["completion_time"]   # the confirmatory metric(s); default completion_time
reference = "manual"            # every contrast is against this mode (default manual)
contrasts = "vs_reference"      # or "all_pairs"
alpha = 0.05                    # family-wise error rate of the primary family
target_power = 0.8              # power the study is planned for (`atvs power`)
participants = 24               # participants planned (optional; `atvs power` checks it)
```

Holm's step-down correction runs over the *primary family*: every contrast of every
primary metric. Everything else the report shows is exploratory and says so.

This is the one home of the table's rules: ``atvs validate`` (through
``atvs_study.protocol``) and ``atvs analyze`` (reading the protocol copy of a session)
both call ``plan_from_table``. Standard library only.
"""

from __future__ import annotations

import difflib
import itertools
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from analysis.catalogue import ALL_METRICS, MODEL_SENTENCES

KEYS = ("primary", "reference", "contrasts", "alpha", "target_power", "participants")
CONTRASTS = ("vs_reference", "all_pairs")
DEFAULT_PRIMARY = ("completion_time",)
DEFAULT_REFERENCE = "manual"


class PlanError(ValueError):
    """A bad value in ``[analysis]``: the field (``analysis.<key>``), the problem, the fix."""

    def __init__(self, key: str, problem: str, fix: str, *, file: Path | None = None) -> None:
        self.key, self.problem, self.fix = key, problem, fix
        self.field = f"analysis.{key}" if key else "analysis"
        where = self.field if file is None else f"{file}: {self.field}" if key else str(file)
        super().__init__(f"{where}: {problem} — {fix}")


@dataclass(frozen=True, kw_only=True)
class AnalysisPlan:
    """The confirmatory analysis declared before the data are seen."""

    primary: tuple[str, ...] = DEFAULT_PRIMARY
    reference: str = DEFAULT_REFERENCE
    contrasts: str = "vs_reference"
    alpha: float = 0.05
    target_power: float = 0.8
    participants: int = 0  # planned participants; 0 = not stated
    declared: bool = False  # False: the protocol had no [analysis] table (defaults used)
    modes: tuple[str, ...] = ()  # the study's modes in the protocol's order (context)

    def pairs(self, modes: Sequence[str]) -> list[tuple[str, str]]:
        """The contrasts ``(a, b)`` to test, each read as b − a (a is the reference)."""
        if self.contrasts == "all_pairs":
            ordered = [self.reference, *(m for m in modes if m != self.reference)]
            return list(itertools.combinations(ordered, 2))
        return [(self.reference, m) for m in modes if m != self.reference]


def _close(value: str, choices: Sequence[str]) -> str:
    close = difflib.get_close_matches(value, list(choices), n=1)
    return f"did you mean {close[0]!r}? " if close else ""


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "…"


def plan_from_table(table: Mapping[str, Any] | None, *, modes: Sequence[str]) -> AnalysisPlan:
    """The plan of an ``[analysis]`` table (``None``: none given), checked against the
    study's ``modes``. Raises ``PlanError`` naming the key and the fix."""
    if table is None:
        reference = DEFAULT_REFERENCE if DEFAULT_REFERENCE in modes or not modes else modes[0]
        return AnalysisPlan(reference=reference, modes=tuple(modes))
    if not isinstance(table, Mapping):
        raise PlanError("", f"must be a table, got {_short(table)}", "write it as [analysis]")
    for key in table:
        if key not in KEYS:
            raise PlanError(str(key)[:40], "unknown key", f"{_close(str(key), KEYS)}use {KEYS}")
    primary = table.get("primary", list(DEFAULT_PRIMARY))
    if isinstance(primary, str):
        primary = [primary]
    if not isinstance(primary, list) or not primary or not all(isinstance(p, str) for p in primary):
        raise PlanError("primary", f"must be a list of metric names, got {_short(primary)}",
                        'e.g. primary = ["completion_time"]')  # fmt: skip
    for name in primary:
        if name not in ALL_METRICS:
            raise PlanError(
                "primary",
                f"unknown metric {_short(name)}",
                f"{_close(name, list(ALL_METRICS))}use one of {', '.join(ALL_METRICS)}",
            )
    if len(set(primary)) != len(primary):
        raise PlanError("primary", "names a metric twice", "list each metric once")
    default_ref = DEFAULT_REFERENCE if DEFAULT_REFERENCE in modes or not modes else modes[0]
    reference = table.get("reference", default_ref)
    if not isinstance(reference, str) or (modes and reference not in modes):
        raise PlanError(
            "reference",
            f"{_short(reference)} is not a mode of this study",
            f"{_close(str(reference), modes)}use one of {', '.join(modes)}",
        )
    contrasts = table.get("contrasts", "vs_reference")
    if contrasts not in CONTRASTS:
        raise PlanError(
            "contrasts", f"{_short(contrasts)} is not allowed", f"use one of {', '.join(CONTRASTS)}"
        )
    alpha = table.get("alpha", 0.05)
    if isinstance(alpha, bool) or not isinstance(alpha, int | float) or not 0 < alpha < 0.5:
        raise PlanError(
            "alpha", f"must be a number in (0, 0.5), got {_short(alpha)}", "alpha = 0.05"
        )
    target, planned = _power_fields(table)
    return AnalysisPlan(
        primary=tuple(primary),
        reference=reference,
        contrasts=str(contrasts),
        alpha=float(alpha),
        target_power=target,
        participants=planned,
        declared=True,
        modes=tuple(modes),
    )


def _power_fields(table: Mapping[str, Any]) -> tuple[float, int]:
    """``target_power`` and the planned ``participants`` (0: not stated)."""
    target = table.get("target_power", 0.8)
    if isinstance(target, bool) or not isinstance(target, int | float) or not 0.5 <= target < 1:
        raise PlanError(
            "target_power",
            f"must be a number in [0.5, 1), got {_short(target)}",
            "target_power = 0.8",
        )
    planned = table.get("participants", 0)
    if isinstance(planned, bool) or not isinstance(planned, int) or not 0 <= planned <= 10_000:
        raise PlanError(
            "participants",
            f"must be a whole number 0..10000, got {_short(planned)}",
            "participants = 24",
        )
    return float(target), planned


def plan_of_protocol(path: Path) -> tuple[AnalysisPlan, str]:
    """The plan and the study id of the protocol file at ``path``. A file that cannot be
    read, or a bad ``[analysis]`` table, is a ``PlanError`` whose message names the file."""
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise PlanError("", f"cannot be read as a protocol ({exc})", "pass --protocol FILE",
                        file=path) from None  # fmt: skip
    try:
        plan = plan_from_table(raw.get("analysis"), modes=modes_of_protocol(raw))
    except PlanError as exc:
        raise PlanError(exc.key, exc.problem, exc.fix, file=path) from None
    study = raw.get("study")
    return plan, str(study.get("id", "")) if isinstance(study, dict) else ""


def modes_of_protocol(data: Mapping[str, Any]) -> list[str]:
    """The modes of a parsed protocol TOML's ``[[conditions]]``, in file order."""
    conditions = data.get("conditions", [])
    modes = [c.get("mode") for c in conditions if isinstance(c, Mapping)] if isinstance(
        conditions, list
    ) else []  # fmt: skip
    return list(dict.fromkeys(m for m in modes if isinstance(m, str)))


def describe(plan: AnalysisPlan, modes: Sequence[str], *, study: str = "") -> str:
    """The analysis plan as text, for a pre-registration."""
    pairs = plan.pairs(modes)
    n_tests = len(pairs) * len(plan.primary)
    lines = [
        f"Analysis plan{f' of {study}' if study else ''}"
        + ("" if plan.declared else " (no [analysis] table in the protocol: defaults)"),
        f"Modes: {', '.join(modes)}; reference: {plan.reference}.",
        f"Primary metric(s): {', '.join(plan.primary)}.",
        f"Contrasts ({plan.contrasts}): " + "; ".join(f"{b} − {a}" for a, b in pairs) + ".",
        f"Family-wise error rate {plan.alpha:g}, Holm step-down over the {n_tests} primary "
        "tests (primary metrics × contrasts). Every other metric and contrast is "
        "exploratory: reported with unadjusted p-values and labelled so.",
        "Model of each primary metric:",
    ]
    for name in plan.primary:
        m = ALL_METRICS[name]
        lines.append(f"  {name} [{m.unit}] — {m.definition}. {MODEL_SENTENCES[m.kind]}")
    lines.append(
        "Exclusions: practice trials, aborted trials and trials without an outcome; time-outs "
        "and failures are results and are kept."
    )
    lines.append(
        "Robustness: the Wilcoxon signed-rank test on participant means per contrast "
        "(and a Cox model for completion time) is shown beside each primary test; the "
        "primary test alone decides."
    )
    return "\n".join(lines)
