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

This module walks the folder and assembles the tables; the readers it calls sit beside
it: `analysis.sessions` (one session folder into rows), `analysis.recorded_json` (the
manifest, ``trial.json``, events and TLX files, each checked), `analysis.samples` (the
samples files) and `analysis.problems` (`Problem`, `DamagedData`, `DataError`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from analysis.answers import ANSWER_COLUMNS, SCORE_COLUMNS, session_answers
from analysis.layout import SESSION_FILE
from analysis.problems import DamagedData, DataError, Problem
from analysis.recorded_json import OUTCOMES, RUNNING, _manifest_problem, _read_json
from analysis.samples import read_samples
from analysis.sessions import (
    _SESSION_COLUMNS,
    _TLX_COLUMNS,
    EVENT_COLUMNS,
    TRIAL_COLUMNS,
    _session_row,
    _session_tlx,
    _session_trials,
    _unique_sessions,
)
from analysis.xdf import import_xdf, session_xdf_files

# The names callers import from here, wherever they are defined.
__all__ = [
    "EVENT_COLUMNS",
    "OUTCOMES",
    "RUNNING",
    "TRIAL_COLUMNS",
    "DamagedData",
    "DataError",
    "Problem",
    "StudyData",
    "find_sessions",
    "load_study",
    "read_samples",
]


def _empty(columns: tuple[str, ...]) -> pd.DataFrame:
    return pd.DataFrame(columns=list(columns))


def trial_samples(trial_dir: str | Path, samples_recorded: float | None) -> pd.DataFrame | None:
    """The samples in ``trial_dir`` checked against the row count its trial record states
    (``samples_recorded``; None or NaN: not stated), as a row of `StudyData.trials` gives
    them. Raises `DamagedData` as `read_samples` does."""
    stated = samples_recorded is not None and not pd.isna(samples_recorded)
    return read_samples(
        Path(str(trial_dir)), expected_rows=int(samples_recorded) if stated else None
    )


@dataclass
class StudyData:
    """Everything read from one data folder.

    ``trials`` has one row per planned trial (``TRIAL_COLUMNS``); ``samples`` is read on
    demand per trial (the control-step tables are the bulk of the data); ``events`` has
    ``EVENT_COLUMNS``; ``tlx`` one row per questionnaire; ``sessions`` one row per session;
    ``answers`` and ``scores`` the other questionnaires (`analysis.answers`).
    """

    root: Path
    trials: pd.DataFrame
    events: pd.DataFrame
    tlx: pd.DataFrame
    sessions: pd.DataFrame
    problems: list[Problem] = field(default_factory=list)
    answers: pd.DataFrame = field(default_factory=lambda: _empty(ANSWER_COLUMNS))
    scores: pd.DataFrame = field(default_factory=lambda: _empty(SCORE_COLUMNS))

    def samples(self, tid: str) -> pd.DataFrame | None:
        """The samples of trial ``tid``, or ``None`` when the trial has none on disk.

        Raises `DamagedData` when they do not decode or do not match what was recorded
        (row count, checksum, step sequence).
        """
        row = self.trials.loc[self.trials["trial_id"] == tid]
        if row.empty:
            raise KeyError(f"no trial {tid!r} in {self.root}")
        return trial_samples(row["dir"].iloc[0], row["samples_recorded"].iloc[0])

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


def load_study(root: str | Path, *, progress: bool = False, xdf: Sequence[Path] = ()) -> StudyData:
    """Read every session below ``root``.

    XDF recordings (``xdf`` files, and every ``.xdf`` in a session's ``xdf/`` folder) are
    imported (`analysis.xdf`): their external streams are cut into the trials and saved
    beside them, and each trial's summary of them joins its row (``ext_`` columns).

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
    answer_rows: list[dict[str, Any]] = []
    score_rows: list[dict[str, Any]] = []
    session_rows: list[dict[str, Any]] = []
    manifests = _read_manifests(session_dirs, problems)
    read: list[Path] = []
    for sdir, manifest in _progress(_unique_sessions(manifests, problems), progress, "sessions"):
        read.append(sdir)
        session_rows.append(_session_row(sdir, manifest))
        for row, events in _session_trials(sdir, manifest, problems):
            trial_rows.append(row)
            event_rows.extend(events)
        tlx_rows.extend(_session_tlx(sdir, manifest, problems))
        identity = {k: session_rows[-1][k] for k in ("study", "participant", "session")}
        answers, scores = session_answers(sdir, identity, manifest, problems)
        answer_rows.extend(answers)
        score_rows.extend(scores)

    if not trial_rows:
        raise DataError(
            f"{root}: the session manifests below it plan no trials; record a session "
            "first (`atvs run` or `atvs dry-run`)"
        )
    trials = pd.DataFrame(trial_rows, columns=list(TRIAL_COLUMNS))
    trials["samples_recorded"] = trials["samples_recorded"].astype("object")
    trials = trials.sort_values(["study", "participant", "session", "index"], kind="stable")
    recordings = [*session_xdf_files(read), *map(Path, xdf)]
    if recordings:
        external = import_xdf(recordings, trials, problems)
        trials = trials.merge(external, on="trial_id", how="left")
    events = pd.DataFrame(event_rows, columns=list(EVENT_COLUMNS))
    events = events.astype({"t": "float64", "value": "float64"})
    return StudyData(
        root=root,
        trials=trials.reset_index(drop=True),
        events=events.sort_values(["trial_id", "t"], kind="stable").reset_index(drop=True),
        tlx=pd.DataFrame(tlx_rows, columns=list(_TLX_COLUMNS)),
        sessions=pd.DataFrame(session_rows, columns=list(_SESSION_COLUMNS)),
        problems=problems,
        answers=pd.DataFrame(answer_rows, columns=list(ANSWER_COLUMNS)),
        scores=pd.DataFrame(score_rows, columns=list(SCORE_COLUMNS)),
    )


def _read_manifests(
    session_dirs: list[Path], problems: list[Problem]
) -> list[tuple[Path, dict[str, Any]]]:
    """Each session folder with its manifest; one that cannot be read or is damaged is
    noted in ``problems`` and its session left out."""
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
    return manifests


def _progress(items: list[Any], enabled: bool, unit: str) -> Any:
    if not enabled or len(items) < 2:
        return items
    from tqdm import tqdm

    return tqdm(items, unit=unit, desc="reading", leave=False)
