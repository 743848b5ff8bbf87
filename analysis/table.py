"""The tidy per-trial table: one row per trial, design columns then metrics.

Samples are read one trial at a time (they are the bulk of a study) and reduced at once
to the metrics plus a short trace for the plots, so memory stays flat with study size.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.catalogue import METRICS
from analysis.load import DamagedData, Problem, StudyData, trial_samples
from analysis.trial_metrics import trial_metrics
from analysis.workers import SERIAL, Workers
from analysis.xdf import SUMMARY_PREFIX as EXTERNAL_PREFIX

DESIGN_COLUMNS = (
    "trial_id",
    "study",
    "participant",
    "session",
    "system",
    "condition",
    "mode",
    "block",
    "order_position",
    "index",
    "repetition",
    "practice",
    "scenario",
    "operator",
    "group",  # the level of the between-participant factor (None without one)
    "outcome",
    "duration",
    "time_limit",
    "samples",
    "excluded",
)

# Plot traces keep at most this many rows per trial (tip path, authority over time).
TRACE_ROWS = 400
TRACE_COLUMNS = ("t", "tip_x", "tip_y", "tip_z", "authority")


@dataclass
class TrialTable:
    """The per-trial table and, per trial id, a short trace of the samples for plots."""

    table: pd.DataFrame
    traces: dict[str, pd.DataFrame]


def exclusion_reason(row: pd.Series) -> str:
    """Why a trial is left out of the comparisons ('' when it is kept).

    Damaged trials (a file that cannot be trusted, see ``analysis.load``) come first: their
    numbers would be wrong. Practice trials are not part of the design; aborted trials
    (experimenter stop, crash), trials the experimenter skipped and trials without a
    known outcome say nothing about the mode. Timeouts and failures are kept: they are
    results. (A trial the experimenter aborted to run again is its latest attempt, in
    ``trial-NNN/``; the aborted attempts in ``attempt-<k>/`` are never read as trials.)
    """
    damage = row.get("damage")
    if isinstance(damage, str) and damage:
        return f"damaged ({damage})"
    if bool(row.get("practice")):
        return "practice"
    outcome = row.get("outcome")
    if outcome is None or (isinstance(outcome, float) and np.isnan(outcome)):
        return "no outcome"
    if outcome == "aborted":
        return "aborted"
    if outcome == "skipped":
        return "skipped by the experimenter"
    if row.get("mode") is None:
        return "no mode"
    return ""


def build_trial_table(
    study: StudyData, *, progress: bool = False, workers: Workers = SERIAL
) -> TrialTable:
    """Compute the metrics of every trial of ``study`` (the trials in ``workers``)."""
    rows = []
    traces: dict[str, pd.DataFrame] = {}
    trials = study.trials
    events = _events_by_trial(study.events)
    empty = study.events.iloc[:0].reset_index(drop=True)
    items = [
        (row, events.get(row["trial_id"], empty) if row["has_events"] else None)
        for row in (t._asdict() for t in trials.itertuples(index=False))
    ]
    results = workers.map(_trial_row, items)
    if progress and len(trials) > 1:
        from tqdm import tqdm

        results = tqdm(results, total=len(trials), unit="trial", desc="metrics", leave=False)
    for row, problem, trace in results:
        if problem is not None:
            study.problems.append(problem)
        rows.append(row)
        if trace is not None:
            traces[row["trial_id"]] = trace
    table = pd.DataFrame(rows)
    # the summaries of imported XDF streams (`analysis.xdf`) ride along after the metrics
    external = [c for c in table.columns if str(c).startswith(EXTERNAL_PREFIX)]
    table = table[[*DESIGN_COLUMNS, *METRICS, *external]]
    table = table.astype({c: "float64" for c in METRICS})
    return TrialTable(table=table, traces=traces)


def _events_by_trial(events: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Each trial's events in time order (as `StudyData.events_of` gives them), split
    once rather than by a scan of every event per trial."""
    return {
        str(tid): group.reset_index(drop=True)
        for tid, group in events.groupby("trial_id", sort=False)
    }


def _trial_row(
    item: tuple[dict[str, Any], pd.DataFrame | None],
) -> tuple[dict[str, Any], Problem | None, pd.DataFrame | None]:
    """One trial's row of the table (its design columns, metrics and exclusion), the
    problem its samples showed when read (if any) and its plot trace (if it has
    samples). ``item`` is the trial's row of `StudyData.trials` and its events (None
    when it has no events file); a worker process runs this."""
    row, events = item
    row = dict(row)
    samples = None
    problem = None
    if not row["damage"] and row["samples"] != "missing":
        try:
            samples = trial_samples(row["dir"], row["samples_recorded"])
        except DamagedData as damage:  # found only when the data are read
            row["damage"] = damage.kind
            problem = Problem(row["dir"], damage.kind, f"trial {row['index']}: {damage}; left out")
    if row["damage"]:  # no number of a damaged trial is used, none is shown
        values = trial_metrics(None, None, None)
    else:
        values = trial_metrics(samples, events, row["outcome"])
    row.update(values)
    row["excluded"] = exclusion_reason(pd.Series(row))
    trace = _trace(samples) if samples is not None and not samples.empty else None
    return row, problem, trace


def _trace(samples: pd.DataFrame) -> pd.DataFrame:
    cols = [c for c in TRACE_COLUMNS if c in samples.columns]
    step = max(1, int(np.ceil(len(samples) / TRACE_ROWS)))
    return samples[cols].iloc[::step].reset_index(drop=True)


def write_table(table: pd.DataFrame, out_dir: Path, stem: str = "trials") -> tuple[Path, Path]:
    """Write the table as ``<stem>.parquet`` and ``<stem>.csv``; returns both paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    parquet, csv = out_dir / f"{stem}.parquet", out_dir / f"{stem}.csv"
    table.to_parquet(parquet, index=False)
    table.to_csv(csv, index=False)
    return parquet, csv
