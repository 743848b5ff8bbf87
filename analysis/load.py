"""Read a recorded study folder into tidy tables.

A *study folder* is ``OUT/<study>/`` of docs/data-layout.md; the reader also accepts
``OUT`` itself (several studies) or a single participant or session folder, because it
finds sessions by their ``session.json`` wherever they sit below the given path.

Nothing is dropped silently: every trial planned in a session manifest gets a row in the
trials table, and whatever is missing, partial or malformed is listed in
``StudyData.problems`` with the path it concerns.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.ipc
import pyarrow.parquet as pq

from analysis.layout import (
    EVENTS_FILE,
    SAMPLES_PARQUET,
    SAMPLES_STREAM,
    SCHEMA_VERSION,
    SESSION_FILE,
    TLX_GLOB,
    TLX_SCALES,
    TRIAL_FILE,
    trial_id,
)


class DataError(Exception):
    """The path given cannot be analysed at all (missing, or holds no trials)."""


@dataclass(frozen=True)
class Problem:
    """One thing wrong with the recorded data; ``kind`` is a short machine-readable tag."""

    path: str
    kind: str
    message: str


# Columns of the trials table, in order; trial.json fields override session.json ones.
TRIAL_COLUMNS = (
    "trial_id",
    "study",
    "participant",
    "session",
    "index",
    "dir",
    "system",
    "condition",
    "mode",
    "block",
    "order_position",
    "practice",
    "repetition",
    "scenario",
    "seed",
    "operator",
    "counterbalance",
    "outcome",
    "duration",
    "time_limit",
    "has_trial_json",
    "samples",
    "has_events",
)

EVENT_COLUMNS = ("trial_id", "t", "kind", "detail", "value")


@dataclass
class StudyData:
    """Everything read from one data folder.

    ``trials`` has one row per planned trial (``TRIAL_COLUMNS``); ``samples`` is read on
    demand per trial (the control-step tables are the bulk of the data); ``events`` has
    ``EVENT_COLUMNS``; ``tlx`` one row per questionnaire; ``sessions`` one row per session.
    """

    root: Path
    trials: pd.DataFrame
    events: pd.DataFrame
    tlx: pd.DataFrame
    sessions: pd.DataFrame
    problems: list[Problem] = field(default_factory=list)

    def samples(self, tid: str) -> pd.DataFrame | None:
        """The samples of trial ``tid``, or ``None`` when the trial has none on disk."""
        row = self.trials.loc[self.trials["trial_id"] == tid]
        if row.empty:
            raise KeyError(f"no trial {tid!r} in {self.root}")
        return read_samples(Path(str(row["dir"].iloc[0])))

    def events_of(self, tid: str) -> pd.DataFrame:
        """The events of trial ``tid`` in time order (may be empty)."""
        return self.events.loc[self.events["trial_id"] == tid].reset_index(drop=True)


def find_sessions(root: Path) -> list[Path]:
    """Session folders below ``root`` (or ``root`` itself), sorted for a stable order;
    not hidden ones (a session still being created, `SessionStore.create`)."""
    if (root / SESSION_FILE).is_file():
        return [root]
    found = (p.parent for p in root.rglob(SESSION_FILE))
    return sorted(
        d for d in found if not any(part.startswith(".") for part in d.relative_to(root).parts)
    )


def load_study(root: str | Path, *, progress: bool = False) -> StudyData:
    """Read every session below ``root``.

    Raises ``DataError`` when ``root`` does not exist, is not a folder, or holds no
    session manifest with at least one planned trial.
    """
    root = Path(root)
    if not root.exists():
        raise DataError(f"{root}: no such folder; pass the study folder, e.g. participants/<study>")
    if not root.is_dir():
        raise DataError(f"{root}: not a folder; pass the study folder, e.g. participants/<study>")
    session_dirs = find_sessions(root)
    if not session_dirs:
        raise DataError(
            f"{root}: no {SESSION_FILE} found below it; pass a folder written by "
            "`atvs run` or `atvs dry-run` (participants/<study>/<participant>/<session>/)"
        )

    problems: list[Problem] = []
    trial_rows: list[dict[str, Any]] = []
    event_rows: list[dict[str, Any]] = []
    tlx_rows: list[dict[str, Any]] = []
    session_rows: list[dict[str, Any]] = []
    for sdir in _progress(session_dirs, progress, "sessions"):
        manifest = _read_json(sdir / SESSION_FILE, problems)
        if manifest is None:
            continue
        session_rows.append(_session_row(sdir, manifest))
        for row, events in _session_trials(sdir, manifest, problems):
            trial_rows.append(row)
            event_rows.extend(events)
        tlx_rows.extend(_session_tlx(sdir, manifest, problems))

    if not trial_rows:
        raise DataError(
            f"{root}: the session manifests below it plan no trials; record a session "
            "first (`atvs run` or `atvs dry-run`)"
        )
    trials = pd.DataFrame(trial_rows, columns=list(TRIAL_COLUMNS))
    trials = trials.sort_values(["study", "participant", "session", "index"], kind="stable")
    events = pd.DataFrame(event_rows, columns=list(EVENT_COLUMNS))
    events = events.astype({"t": "float64", "value": "float64"})
    return StudyData(
        root=root,
        trials=trials.reset_index(drop=True),
        events=events.sort_values(["trial_id", "t"], kind="stable").reset_index(drop=True),
        tlx=pd.DataFrame(tlx_rows, columns=list(_TLX_COLUMNS)),
        sessions=pd.DataFrame(session_rows, columns=list(_SESSION_COLUMNS)),
        problems=problems,
    )


def read_samples(trial_dir: Path) -> pd.DataFrame | None:
    """The samples of one trial folder: the parquet file, else the crash-safe stream."""
    parquet = trial_dir / SAMPLES_PARQUET
    if parquet.is_file():
        return pq.read_table(parquet).to_pandas()
    stream = trial_dir / SAMPLES_STREAM
    if stream.is_file():
        return _read_stream(stream)
    return None


def _read_stream(path: Path) -> pd.DataFrame:
    """Read an Arrow IPC stream, keeping the batches before a torn tail (a crash)."""
    batches: list[pa.RecordBatch] = []
    with pa.OSFile(str(path), "rb") as source:
        reader = pyarrow.ipc.open_stream(source)
        schema = reader.schema
        try:
            for batch in reader:
                batches.append(batch)
        except (pa.ArrowInvalid, OSError):
            pass  # the writer died mid-batch; the earlier batches are whole
    return pa.Table.from_batches(batches, schema=schema).to_pandas()


# --- sessions --------------------------------------------------------------------------

_SESSION_COLUMNS = (
    "study",
    "participant",
    "session",
    "system",
    "counterbalance",
    "condition_order",
    "n_planned",
    "n_done",
    "dir",
)

_TLX_COLUMNS = (
    "study",
    "participant",
    "session",
    "block",
    "condition",
    "mode",
    "order_position",
    *TLX_SCALES,
    "raw_tlx",
    "raw_tlx_recorded",
)


def _session_row(sdir: Path, m: dict[str, Any]) -> dict[str, Any]:
    return {
        "study": str(m.get("study", sdir.parent.parent.name)),
        "participant": str(m.get("participant", sdir.parent.name)),
        "session": str(m.get("session", sdir.name)),
        "system": m.get("system"),
        "counterbalance": m.get("counterbalance"),
        "condition_order": " > ".join(str(c) for c in m.get("condition_order", [])),
        "n_planned": len(m.get("trials", [])),
        "n_done": len(m.get("done", {})),
        "dir": str(sdir),
    }


def _session_trials(
    sdir: Path, manifest: dict[str, Any], problems: list[Problem]
) -> Iterator[tuple[dict[str, Any], list[dict[str, Any]]]]:
    """One trials-table row and its events for every trial the manifest plans."""
    srow = _session_row(sdir, manifest)
    done = {str(k): str(v) for k, v in manifest.get("done", {}).items()}
    planned_dirs: set[str] = set()
    for plan in manifest.get("trials", []):
        index = int(plan["index"])
        tdir = sdir / str(plan.get("dir", f"trial-{index:03d}"))
        planned_dirs.add(tdir.name)
        tid = trial_id(srow["study"], srow["participant"], srow["session"], index)
        row: dict[str, Any] = {c: None for c in TRIAL_COLUMNS}
        row.update({k: plan.get(k) for k in TRIAL_COLUMNS if k in plan})
        row.update(
            trial_id=tid,
            study=srow["study"],
            participant=srow["participant"],
            session=srow["session"],
            index=index,
            dir=str(tdir),
            system=srow["system"],
            counterbalance=srow["counterbalance"],
            outcome=done.get(str(index)),
            has_trial_json=False,
            samples="missing",
            has_events=False,
        )
        if not tdir.is_dir():
            kind, what = (
                ("missing_trial", "marked done in session.json but its folder is missing")
                if str(index) in done
                else ("not_run", "planned but not run")
            )
            problems.append(Problem(str(tdir), kind, f"trial {index}: {what}"))
            yield row, []
            continue
        info = _read_json(tdir / TRIAL_FILE, problems, required=True)
        if info is not None:
            row["has_trial_json"] = True
            for k in TRIAL_COLUMNS:
                if k in info and k not in ("dir", "trial_id"):
                    row[k] = info[k]
            row["index"] = index
        row["samples"] = _samples_status(tdir, problems)
        events = _read_events(tdir / EVENTS_FILE, tid, problems)
        row["has_events"] = events is not None
        if row["outcome"] in (None, "aborted"):
            problems.append(
                Problem(
                    str(tdir),
                    "aborted" if row["outcome"] else "no_outcome",
                    f"trial {index}: outcome {row['outcome'] or 'unknown'}",
                )
            )
        yield row, events or []
    for extra in sorted(p for p in sdir.glob("trial-*") if p.is_dir()):
        if extra.name not in planned_dirs:
            problems.append(
                Problem(str(extra), "unplanned_trial", "trial folder not in session.json; ignored")
            )


def _samples_status(tdir: Path, problems: list[Problem]) -> str:
    if (tdir / SAMPLES_PARQUET).is_file():
        return "parquet"
    if (tdir / SAMPLES_STREAM).is_file():
        problems.append(
            Problem(
                str(tdir),
                "partial_samples",
                f"no {SAMPLES_PARQUET}; reading the crash-safe {SAMPLES_STREAM} instead",
            )
        )
        return "stream"
    problems.append(Problem(str(tdir), "no_samples", "no samples recorded; sample metrics are NaN"))
    return "missing"


def _session_tlx(
    sdir: Path, manifest: dict[str, Any], problems: list[Problem]
) -> list[dict[str, Any]]:
    srow = _session_row(sdir, manifest)
    # TLX files name a condition; the mode comes from the trials of that condition.
    mode_of = {str(t.get("condition")): t.get("mode") for t in manifest.get("trials", [])}
    rows = []
    for path in sorted(sdir.glob(TLX_GLOB)):
        data = _read_json(path, problems)
        if data is None:
            continue
        scales = data.get("scales", {})
        missing = [s for s in TLX_SCALES if s not in scales]
        if missing:
            problems.append(Problem(str(path), "tlx_incomplete", f"scales missing: {missing}"))
        values = {s: float(scales[s]) if s in scales else float("nan") for s in TLX_SCALES}
        raw = sum(values.values()) / len(values) if not missing else float("nan")
        recorded = data.get("raw_tlx")
        if recorded is not None and not missing and abs(float(recorded) - raw) > 0.05:
            problems.append(
                Problem(
                    str(path),
                    "tlx_mismatch",
                    f"raw_tlx {recorded} differs from the mean of the scales {raw:.2f}; "
                    "using the mean",
                )
            )
        condition = str(data.get("condition"))
        rows.append(
            {
                **{k: srow[k] for k in ("study", "participant", "session")},
                "block": data.get("block"),
                "condition": condition,
                "mode": mode_of.get(condition, condition),
                "order_position": data.get("order_position"),
                **values,
                "raw_tlx": raw,
                "raw_tlx_recorded": recorded,
            }
        )
    return rows


# --- files -----------------------------------------------------------------------------


def _read_json(path: Path, problems: list[Problem], *, required: bool = True) -> Any:
    """A JSON file's content, or ``None`` with a problem noted."""
    if not path.is_file():
        if required:
            problems.append(Problem(str(path), "missing_file", f"{path.name} is missing"))
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        problems.append(Problem(str(path), "bad_json", f"cannot be read: {exc}"))
        return None
    if not isinstance(data, dict):
        problems.append(Problem(str(path), "bad_json", "top level is not a JSON object"))
        return None
    if data.get("schema") != SCHEMA_VERSION:
        problems.append(
            Problem(
                str(path),
                "schema",
                f"schema {data.get('schema')!r}, this reader knows {SCHEMA_VERSION}; read anyway",
            )
        )
    return data


def _read_events(path: Path, tid: str, problems: list[Problem]) -> list[dict[str, Any]] | None:
    if not path.is_file():
        problems.append(Problem(str(path), "missing_file", f"{path.name} is missing"))
        return None
    rows = []
    for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            ev = json.loads(line)
            rows.append(
                {
                    "trial_id": tid,
                    "t": float(ev["t"]),
                    "kind": str(ev["kind"]),
                    "detail": None if ev.get("detail") is None else str(ev["detail"]),
                    "value": float("nan") if ev.get("value") is None else float(ev["value"]),
                }
            )
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            # A torn last line is what a crash leaves; keep the rest of the file.
            problems.append(Problem(str(path), "bad_event", f"line {lineno} skipped: {exc}"))
    return rows


def _progress(items: list[Path], enabled: bool, unit: str) -> Any:
    if not enabled or len(items) < 2:
        return items
    from tqdm import tqdm

    return tqdm(items, unit=unit, desc="reading", leave=False)
