"""Read a recorded study folder into tidy tables.

A *study folder* is ``OUT/<study>/`` of docs/data-layout.md; the reader also accepts
``OUT`` itself (several studies) or a single participant or session folder, because it
finds sessions by their ``session.json`` wherever they sit below the given path.

Nothing is dropped silently: every trial planned in a session manifest gets a row in the
trials table, and whatever is missing, partial or malformed is listed in
``StudyData.problems`` with the path it concerns.

Everything read back is checked like input, never trusted: a manifest, ``trial.json``, an
events line or a TLX file of the wrong shape or types, samples that do not decode, lack
``t``, disagree with the row count ``trial.json`` states or with the checksum the recorder
wrote (`analysis.integrity`), an unknown outcome, or a trial whose identity (study,
participant, session, index, attempt) is not its own. A damaged trial keeps its row with
``damage`` set (one problem line says why) and is left out of every comparison; a
damaged manifest leaves its session out. A second copy of a session (a backup folder
below the study folder) is reported and not counted twice.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.ipc
import pyarrow.parquet as pq

from analysis.integrity import CHECKSUM_KEY, samples_sha256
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


class DamagedData(Exception):
    """A file of one trial cannot be trusted; ``kind`` is the problem's tag."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind, self.message = kind, message


# Outcomes a trial can end with (docs/data-layout.md); "running" only after a crash.
OUTCOMES = ("success", "timeout", "aborted", "failed")
RUNNING = "running"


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
    "samples_recorded",  # the row count trial.json states (None when it states none)
    "damage",  # '' or the tag of the problem that leaves this trial out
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
        """The samples of trial ``tid``, or ``None`` when the trial has none on disk.

        Raises `DamagedData` when they do not decode or do not match what was recorded
        (row count, checksum, step sequence).
        """
        row = self.trials.loc[self.trials["trial_id"] == tid]
        if row.empty:
            raise KeyError(f"no trial {tid!r} in {self.root}")
        expected = row["samples_recorded"].iloc[0]
        count = None if expected is None or pd.isna(expected) else int(expected)
        return read_samples(Path(str(row["dir"].iloc[0])), expected_rows=count)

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
    manifests: list[tuple[Path, dict[str, Any]]] = []
    for sdir in session_dirs:
        manifest = _read_json(sdir / SESSION_FILE, problems)
        if manifest is None:
            continue
        bad = _manifest_problem(manifest)
        if bad:
            problems.append(
                Problem(
                    str(sdir / SESSION_FILE),
                    "bad_manifest",
                    f"{bad}; the session is left out",
                )
            )
            continue
        manifests.append((sdir, manifest))
    for sdir, manifest in _progress(_unique_sessions(manifests, problems), progress, "sessions"):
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
    trials["samples_recorded"] = trials["samples_recorded"].astype("object")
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


def read_samples(trial_dir: Path, *, expected_rows: int | None = None) -> pd.DataFrame | None:
    """The samples of one trial folder: the parquet file, else the crash-safe stream.

    Checked as they are read: they decode, have a numeric ``t`` that is finite and never
    goes back, a ``step`` column of 0, 1, 2, … (rows duplicated or shuffled break it),
    ``expected_rows`` rows when given, and the recorder's checksum when the file has one.
    Raises `DamagedData` otherwise; returns ``None`` when there are no samples on disk.
    """
    parquet = trial_dir / SAMPLES_PARQUET
    stream = trial_dir / SAMPLES_STREAM
    try:
        if parquet.is_file():
            table, where = pq.read_table(parquet), SAMPLES_PARQUET
        elif stream.is_file():
            table, where = _read_stream(stream), SAMPLES_STREAM
            expected_rows = None  # a stream is what was left by a crash: partial by nature
        else:
            return None
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise DamagedData("bad_samples", f"samples cannot be read: {_short(exc)}") from None
    _check_samples(table, where, expected_rows)
    try:
        return table.to_pandas()
    except (pa.ArrowException, ValueError) as exc:
        raise DamagedData("bad_samples", f"{where}: {_short(exc)}") from None


def _check_samples(table: pa.Table, where: str, expected_rows: int | None) -> None:
    names = table.column_names
    if "t" not in names:
        raise DamagedData("bad_samples", f"{where} has no column t (simulated time)")
    n = table.num_rows
    if expected_rows is not None and n != expected_rows:
        raise DamagedData(
            "sample_count",
            f"{where} holds {n} rows, trial.json states {expected_rows}",
        )
    recorded = (table.schema.metadata or {}).get(CHECKSUM_KEY.encode())
    if recorded is not None and recorded.decode("ascii", "replace") != samples_sha256(table):
        raise DamagedData(
            "samples_checksum",
            f"{where} does not match the checksum recorded at trial end (damaged on disk)",
        )
    try:
        t = table.column("t").to_numpy().astype(float)
        step = table.column("step").to_numpy() if "step" in names else None
    except (pa.ArrowException, TypeError, ValueError) as exc:
        raise DamagedData(
            "bad_samples", f"{where}: t or step not numeric ({_short(exc)})"
        ) from None
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise DamagedData("bad_samples", f"{where}: t is not finite and increasing")
    if step is not None and not np.array_equal(step, np.arange(n)):
        raise DamagedData(
            "bad_samples", f"{where}: step is not 0, 1, 2, … (rows duplicated or out of order)"
        )


def _read_stream(path: Path) -> pa.Table:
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
    return pa.Table.from_batches(batches, schema=schema)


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


# Types of the fields read from session.json's trial entries and from trial.json
# (docs/data-layout.md); a field of another type makes the file damaged.
_INT, _NUMBER, _TEXT, _BOOL = "a whole number", "a number", "a string", "true or false"
_FIELD_KINDS: dict[str, str] = {
    "study": _TEXT,
    "participant": _TEXT,
    "session": _TEXT,
    "index": _INT,
    "dir": _TEXT,
    "system": _TEXT,
    "condition": _TEXT,
    "mode": _TEXT,
    "block": _INT,
    "order_position": _INT,
    "practice": _BOOL,
    "repetition": _INT,
    "scenario": _TEXT,
    "seed": _INT,
    "operator": _TEXT,
    "counterbalance": _TEXT,
    "outcome": _TEXT,
    "duration": _NUMBER,
    "time_limit": _NUMBER,
    "samples": _INT,
    "attempt": _INT,
}
# Trial identity (analysis.layout.TRIAL_KEY plus the attempt): a trial.json must be its own.
_IDENTITY = ("study", "participant", "session", "index")


def _is(kind: str, value: Any) -> bool:
    if kind == _BOOL:
        return isinstance(value, bool)
    if isinstance(value, bool):
        return False
    if kind == _INT:
        return isinstance(value, int) and abs(value) < 2**63
    if kind == _NUMBER:
        return isinstance(value, int | float) and math.isfinite(value)
    return isinstance(value, str) and len(value) <= 1000


def _field_problem(data: dict[str, Any], keys: Any) -> str | None:
    """The first field of ``data`` (among ``keys``) whose value has the wrong type."""
    for key in keys:
        if key not in data or key not in _FIELD_KINDS:
            continue
        value = data[key]
        if value is None and key in ("duration", "system", "counterbalance", "operator"):
            continue  # null where the layout allows it (no duration while running)
        if not _is(_FIELD_KINDS[key], value):
            return f"{key} must be {_FIELD_KINDS[key]}, got {_short(value)}"
    return None


def _manifest_problem(m: dict[str, Any]) -> str | None:
    """What makes a session manifest unusable, or None."""
    bad = _field_problem(m, ("study", "participant", "session", "system", "counterbalance"))
    if bad:
        return bad
    order = m.get("condition_order", [])
    if not isinstance(order, list) or not all(isinstance(c, str) for c in order):
        return "condition_order must be a list of condition ids"
    for key, kind in (("done", _TEXT), ("attempts", _INT)):
        table = m.get(key, {})
        if not isinstance(table, dict) or not all(_is(kind, v) for v in table.values()):
            return f"{key} must map trial indices to {kind}s"
    trials = m.get("trials", [])
    if not isinstance(trials, list):
        return "trials must be a list"
    seen: set[int] = set()
    dirs: set[str] = set()
    for i, plan in enumerate(trials):
        if not isinstance(plan, dict):
            return f"trials[{i}] is not an object"
        if not _is(_INT, plan.get("index")) or plan["index"] < 1:
            return f"trials[{i}].index must be a whole number >= 1, got {_short(plan.get('index'))}"
        bad = _field_problem(plan, plan.keys())
        if bad:
            return f"trials[{i}].{bad}"
        index = plan["index"]
        name = plan.get("dir", f"trial-{index:03d}")
        # a trial's folder is a plain name inside the session folder, never a path
        if name in ("", ".", "..") or "/" in name or "\\" in name or name.startswith("."):
            return f"trials[{i}].dir {_short(name)} is not a folder name inside the session"
        if index in seen or name in dirs:
            return f"trials[{i}] repeats trial {index} or folder {name!r}"
        seen.add(index)
        dirs.add(name)
    return None


def _identity(sdir: Path, m: dict[str, Any]) -> tuple[str, str, str]:
    return (
        str(m.get("study", sdir.parent.parent.name)),
        str(m.get("participant", sdir.parent.name)),
        str(m.get("session", sdir.name)),
    )


def _unique_sessions(
    manifests: list[tuple[Path, dict[str, Any]]], problems: list[Problem]
) -> list[tuple[Path, dict[str, Any]]]:
    """One manifest per (study, participant, session); other copies reported, not counted.

    The copy kept is the one at its own place (``<study>/<participant>/<session>/``),
    else the first in path order: a backup folder beside or below it is the duplicate.
    """
    by_key: dict[tuple[str, str, str], list[tuple[Path, dict[str, Any]]]] = {}
    for sdir, m in manifests:
        by_key.setdefault(_identity(sdir, m), []).append((sdir, m))
    kept: list[tuple[Path, dict[str, Any]]] = []
    for key, copies in by_key.items():
        at_home = [c for c in copies if tuple(c[0].parts[-3:]) == key]
        chosen = (at_home or copies)[0]
        kept.append(chosen)
        for sdir, _ in copies:
            if sdir != chosen[0]:
                problems.append(
                    Problem(
                        str(sdir),
                        "duplicate_session",
                        f"session {'/'.join(key)} is also recorded in {chosen[0]}; this copy "
                        "is not counted (a backup? move it out of the study folder)",
                    )
                )
    return sorted(kept, key=lambda c: c[0])


def _session_row(sdir: Path, m: dict[str, Any]) -> dict[str, Any]:
    study, participant, session = _identity(sdir, m)
    return {
        "study": study,
        "participant": participant,
        "session": session,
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
    attempts = {str(k): v for k, v in manifest.get("attempts", {}).items()}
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
            samples_recorded=None,
            damage="",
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
        events: list[dict[str, Any]] | None = None
        try:
            info = _read_json(tdir / TRIAL_FILE, problems, required=True, damaged=True)
            if info is not None:
                _check_trial_info(info, srow, index, attempts.get(str(index)))
                row["has_trial_json"] = True
                for k in TRIAL_COLUMNS:
                    if k in info and k not in ("dir", "trial_id", "samples"):
                        row[k] = info[k]
                row["index"] = index
                row["samples_recorded"] = info.get("samples")
            row["samples"] = _samples_status(tdir, row["samples_recorded"], problems)
            events = _read_events(tdir / EVENTS_FILE, tid, problems)
            row["has_events"] = events is not None
            if row["outcome"] not in (None, RUNNING, *OUTCOMES):  # from session.json's done
                raise DamagedData(
                    "unknown_outcome",
                    f"outcome {_short(row['outcome'])} is none of {', '.join(OUTCOMES)}",
                )
        except DamagedData as damage:
            row["damage"] = damage.kind
            problems.append(
                Problem(str(tdir), damage.kind, f"trial {index}: {damage.message}; left out")
            )
            yield row, []
            continue
        if row["outcome"] == RUNNING:
            row["outcome"] = None  # a crash before --resume settled it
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


def _check_trial_info(
    info: dict[str, Any], srow: dict[str, Any], index: int, attempt: int | None
) -> None:
    """A trial.json of the right types, naming this very trial; raises `DamagedData`."""
    bad = _field_problem(info, info.keys())
    if bad:
        raise DamagedData("bad_trial_json", f"{TRIAL_FILE}: {bad}")
    expected = {**{k: srow[k] for k in _IDENTITY[:3]}, "index": index}
    for key in _IDENTITY:
        if key in info and info[key] != expected[key]:
            raise DamagedData(
                "trial_identity",
                f"{TRIAL_FILE} says {key} {_short(info[key])}, session.json {expected[key]!r}",
            )
    # a trial killed while running may be an attempt ahead of the manifest until --resume
    settled = info.get("outcome") != RUNNING
    if settled and attempt is not None and "attempt" in info and info["attempt"] != attempt:
        raise DamagedData(
            "trial_identity",
            f"{TRIAL_FILE} is attempt {info['attempt']}, session.json's latest is {attempt}",
        )
    outcome = info.get("outcome")
    if outcome is not None and outcome not in (*OUTCOMES, RUNNING):
        raise DamagedData(
            "unknown_outcome",
            f"outcome {_short(outcome)} is none of {', '.join(OUTCOMES)}",
        )


def _samples_status(tdir: Path, expected: int | None, problems: list[Problem]) -> str:
    """Which samples file the trial has, after the checks that need no data read."""
    parquet, stream = tdir / SAMPLES_PARQUET, tdir / SAMPLES_STREAM
    if parquet.is_file():
        try:
            with pq.ParquetFile(parquet) as f:
                names, rows = f.schema_arrow.names, f.metadata.num_rows
        except (pa.ArrowException, OSError, ValueError) as exc:
            raise DamagedData("bad_samples", f"{SAMPLES_PARQUET}: {_short(exc)}") from None
        if "t" not in names:
            raise DamagedData("bad_samples", f"{SAMPLES_PARQUET} has no column t")
        if expected is not None and rows != expected:
            raise DamagedData(
                "sample_count", f"{SAMPLES_PARQUET} holds {rows} rows, trial.json states {expected}"
            )
        return "parquet"
    if stream.is_file():
        try:
            with pa.OSFile(str(stream), "rb") as source:
                names = pyarrow.ipc.open_stream(source).schema.names
        except (pa.ArrowException, OSError, ValueError) as exc:
            raise DamagedData("bad_samples", f"{SAMPLES_STREAM}: {_short(exc)}") from None
        if "t" not in names:
            raise DamagedData("bad_samples", f"{SAMPLES_STREAM} has no column t")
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
        bad = _tlx_problem(data)
        if bad:
            problems.append(Problem(str(path), "bad_tlx", f"{bad}; this questionnaire is left out"))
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


def _tlx_problem(data: dict[str, Any]) -> str | None:
    """What makes a TLX file's answers unusable (wrong types, out of 0..100), or None."""
    scales = data.get("scales", {})
    if not isinstance(scales, dict):
        return f"scales must be an object, got {_short(scales)}"
    for name in TLX_SCALES:
        if name in scales and not (_is(_NUMBER, scales[name]) and 0 <= scales[name] <= 100):
            return f"scale {name} must be a number 0..100, got {_short(scales[name])}"
    for key, kind in (("block", _INT), ("order_position", _INT), ("condition", _TEXT)):
        if data.get(key) is not None and not _is(kind, data[key]):
            return f"{key} must be {kind}, got {_short(data[key])}"
    if data.get("raw_tlx") is not None and not _is(_NUMBER, data["raw_tlx"]):
        return f"raw_tlx must be a number, got {_short(data['raw_tlx'])}"
    return None


# --- files -----------------------------------------------------------------------------


def _short(value: Any, limit: int = 80) -> str:
    """A value or an error shown in a problem line: one line, cut short."""
    text = " ".join((value if isinstance(value, str) else repr(value)).split())
    if isinstance(value, BaseException):
        text = " ".join(str(value).split()) or type(value).__name__
    return text if len(text) <= limit else f"{text[: limit - 1]}…"


def _read_json(
    path: Path, problems: list[Problem], *, required: bool = True, damaged: bool = False
) -> Any:
    """A JSON object file's content, or ``None`` with a problem noted.

    With ``damaged`` an unreadable file raises `DamagedData` instead (its trial is out).
    """
    if not path.is_file():
        if required:
            problems.append(Problem(str(path), "missing_file", f"{path.name} is missing"))
        return None
    problem = None
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        problem = f"{path.name} cannot be read: {_short(exc)}"
    else:
        if not isinstance(data, dict):
            problem = f"{path.name}: top level is not a JSON object"
    if problem:
        if damaged:
            raise DamagedData("bad_trial_json", problem)
        problems.append(Problem(str(path), "bad_json", problem))
        return None
    if data.get("schema") != SCHEMA_VERSION:
        problems.append(
            Problem(
                str(path),
                "schema",
                f"schema {_short(data.get('schema'))}, this reader knows {SCHEMA_VERSION}; "
                "read anyway",
            )
        )
    return data


def _read_events(path: Path, tid: str, problems: list[Problem]) -> list[dict[str, Any]] | None:
    """The events of one trial; a torn last line (a crash) is cut with a problem noted,
    any other bad line makes the file damaged (raises `DamagedData`)."""
    if not path.is_file():
        problems.append(Problem(str(path), "missing_file", f"{path.name} is missing"))
        return None
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DamagedData("bad_events", f"{path.name} cannot be read: {_short(exc)}") from None
    lines = data.split(b"\n")
    torn = lines.pop()  # b"" when the file ends with a newline, as every whole file does
    rows = []
    for lineno, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            rows.append(_event_row(line, tid))
        except (UnicodeDecodeError, ValueError, TypeError, KeyError, RecursionError) as exc:
            raise DamagedData("bad_events", f"{path.name} line {lineno}: {_short(exc)}") from None
    if torn.strip():
        problems.append(
            Problem(str(path), "bad_event", f"line {len(lines) + 1} torn (no newline); skipped")
        )
    return rows


def _event_row(line: bytes, tid: str) -> dict[str, Any]:
    ev = json.loads(line.decode("utf-8"))
    if not isinstance(ev, dict):
        raise TypeError("not a JSON object")
    t, kind, detail, value = ev["t"], ev["kind"], ev.get("detail"), ev.get("value")
    if not _is(_NUMBER, t) or not isinstance(kind, str):
        raise ValueError(f"t must be a finite number and kind a string, got {_short(ev)}")
    if detail is not None and not isinstance(detail, str):
        raise ValueError(f"detail must be a string, got {_short(detail)}")
    if value is not None and not _is(_NUMBER, value):
        raise ValueError(f"value must be a finite number, got {_short(value)}")
    return {
        "trial_id": tid,
        "t": float(t),
        "kind": kind,
        "detail": detail,
        "value": float("nan") if value is None else float(value),
    }


def _progress(items: list[Any], enabled: bool, unit: str) -> Any:
    if not enabled or len(items) < 2:
        return items
    from tqdm import tqdm

    return tqdm(items, unit=unit, desc="reading", leave=False)
