"""A participant's session on disk: the manifest, the trial folders, and resuming after a
crash. The plan it stores is `atvs_study.session_plan`.

On disk (`SessionStore`): ``session.json`` lists every planned trial and, in ``done``,
the outcome of each finished one; it is replaced atomically after every trial, so a
crash leaves either the old or the new manifest. Attempts: a trial's first attempt is 1.
An attempt that did not finish (killed, quit, crashed) is kept and marked ``aborted``;
on ``--resume`` its stream is converted to ``samples.parquet`` (up to the last whole
batch), its files move to ``trial-NNN/attempt-<k>/`` when the trial is run again, and
the new attempt k+1 is written in ``trial-NNN/`` itself — so ``trial-NNN/`` always holds
the latest attempt and nothing is overwritten. ``attempts`` in the manifest and
``attempt`` in ``trial.json`` carry the numbers.

A session folder that exists is never reused without ``--resume``; a resumed session
must be run with the same protocol (same SHA-256) it was started with.

What ``--resume`` reads back is input, never trusted. A manifest of the wrong shape or
types, or one whose trial ``dir`` is anything but ``trial-NNN`` of its own index inside
the session folder (`data_layout.inside`), refuses the resume with one line before
anything is touched. A single unfinished trial whose files are damaged (``trial.json``
unreadable, of the wrong types or naming another trial; ``events.jsonl`` with a bad
line; samples that do not decode or do not match the count and checksum recorded at
trial end) is settled as ``aborted`` with its files left exactly as found — they move
to ``attempt-<k>/`` when the trial runs again — and a line about it is kept in
``SessionStore.notes`` for the command to print. Resuming a complete session keeps it
``complete``.
"""

from __future__ import annotations

import datetime as _dt
import functools
import json
import os
import shutil
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

from analysis.problems import DamagedData, _short
from analysis.recorded_json import _check_trial_info, _field_problem, _manifest_problem
from analysis.samples import read_samples
from atvs_study.data_layout import (
    EVENTS_FILE,
    ID_PATTERN,
    PROTOCOL_COPY,
    SAMPLES_PARQUET,
    SAMPLES_STREAM,
    SCHEMA,
    SESSION_FILE,
    TRIAL_FILE,
    attempt_dir_name,
    inside,
    pid_alive,
    session_dir,
    tlx_file_name,
    trial_dir_name,
    writable_folder,
)
from atvs_study.errors import UserError
from atvs_study.protocol import Protocol
from atvs_study.recording import (
    EventLog,
    read_stream,
    repair_events,
    stream_to_parquet,
    write_json_atomic,
)
from atvs_study.session_plan import PlannedTrial, SessionPlan
from atvs_study.trial_record import recorded_system_options, write_recovered

FINAL_OUTCOMES: tuple[str, ...] = ("success", "timeout", "failed")  # results of the task
SKIPPED = "skipped"  # the experimenter skipped the trial: settled, not a result
SETTLED_OUTCOMES: tuple[str, ...] = (*FINAL_OUTCOMES, SKIPPED)  # never run again
OUTCOMES: tuple[str, ...] = (*SETTLED_OUTCOMES, "aborted")
KILLED = "the run ended without stopping (killed, or the machine went down)"
VERSIONED_PACKAGES: tuple[str, ...] = ("numpy", "mujoco", "pymunk", "pygame", "pandas", "pyarrow")


@functools.cache
def package_versions() -> dict[str, str | None]:
    import atvs_study

    out: dict[str, str | None] = {"atvs_study": atvs_study.__version__}
    for name in VERSIONED_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def now_iso() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _read_json(path: Path, what: str) -> dict[str, Any]:
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise UserError(
            str(path),
            f"{what} cannot be read ({_short(exc)})",
            "restore it from a backup or start another --session",
        ) from None
    if not isinstance(data, dict):
        raise UserError(str(path), f"{what} is not a JSON object", "start another --session")
    return data


_PLANNED_FIELDS = tuple(PlannedTrial.__dataclass_fields__)


def _plan_of_manifest(m: dict[str, Any], where: Path) -> SessionPlan:
    """The plan a manifest stores, every field checked (analysis reads it by the same
    rules, `analysis.recorded_json`); a UserError naming the field otherwise."""
    problem = _manifest_problem(m)
    trials = m.get("trials")
    if problem is None:
        for key in ("study", "participant", "session", "counterbalance"):
            if not isinstance(m.get(key), str):
                problem = f"{key} must be a string, got {_short(m.get(key))}"
                break
    if problem is None and not (isinstance(m.get("seed"), int) and 0 <= m["seed"] < 2**63):
        problem = f"seed must be a whole number >= 0, got {_short(m.get('seed'))}"
    if problem is None and not (isinstance(trials, list) and trials):
        problem = "trials must be a non-empty list"
    if problem is None and not (isinstance(m.get("runs", 1), int) and m.get("runs", 1) >= 0):
        problem = f"runs must be a whole number, got {_short(m.get('runs'))}"
    log = m.get("run_log", [])
    if problem is None and not (isinstance(log, list) and all(isinstance(r, dict) for r in log)):
        problem = f"run_log must be a list of objects, got {_short(log)}"
    for i, t in enumerate(trials if problem is None else ()):
        missing = [k for k in _PLANNED_FIELDS if k not in t]
        extra = [k for k in t if k not in _PLANNED_FIELDS]
        bad = _field_problem(t, _PLANNED_FIELDS)
        if missing or extra:
            problem = f"trials[{i}] lacks {missing} or has unknown {extra}"
        elif bad:
            problem = f"trials[{i}].{bad}"
        elif t["index"] != i + 1:
            problem = f"trials[{i}].index is {t['index']}, the plan numbers trials 1, 2, …"
        elif t["dir"] != trial_dir_name(t["index"]):
            problem = (
                f"trials[{i}].dir {_short(t['dir'])} is not {trial_dir_name(t['index'])!r}, "
                "the folder of its index inside the session folder; nothing was touched"
            )
        if problem:
            break
    if problem is None:
        problem = _settled_problem(m, len(trials))
    between = None
    entry = m.get("between")
    if problem is None and entry is not None:
        if isinstance(entry, dict) and all(isinstance(entry.get(k), str) for k in BETWEEN_KEYS):
            between = (entry["factor"], entry["level"])
        else:
            problem = f"between must be {{factor, level}} strings, got {_short(entry)}"
    if problem is not None:
        raise UserError(
            str(where),
            f"is damaged: {problem}",
            "restore it from a backup or start another --session",
        )
    return SessionPlan(
        study=m["study"],
        participant=m["participant"],
        session=m["session"],
        seed=m["seed"],
        counterbalance=m["counterbalance"],
        condition_order=tuple(m["condition_order"]),
        trials=tuple(PlannedTrial(**t) for t in trials),
        between=between,
    )


BETWEEN_KEYS = ("factor", "level")


def _between_entry(plan: SessionPlan) -> dict[str, Any]:
    """session.json's ``between``: the factor and the participant's level (none without)."""
    if plan.between is None:
        return {}
    return {"between": dict(zip(BETWEEN_KEYS, plan.between, strict=True))}


def _settled_problem(m: dict[str, Any], n_trials: int) -> str | None:
    """What is wrong with ``done`` and ``attempts`` (keys trial indices 1..n), or None."""
    m.setdefault("done", {})
    m.setdefault("attempts", {})
    indices = {str(k) for k in range(1, n_trials + 1)}
    for key in ("done", "attempts"):
        for k, v in m[key].items():
            if k not in indices:
                return f"{key} names trial {_short(k)}, the plan has trials 1..{n_trials}"
            if key == "done" and v not in OUTCOMES:
                return f"done[{k}] {_short(v)} is none of {', '.join(OUTCOMES)}"
            if key == "attempts" and not 0 <= v <= 10**6:
                return f"attempts[{k}] {_short(v)} is not a count of attempts"
    if not ID_PATTERN.fullmatch(m["participant"]) or not ID_PATTERN.fullmatch(m["session"]):
        return "participant or session is not a valid id"
    return None


def _remove_dead_builds(parent: Path) -> None:
    """Hidden ``.<session>.<pid>.tmp`` folders that `SessionStore.create` left when it was
    killed: removed once their process is gone (never a live runner's, never a link,
    only directly inside this participant folder of the data folder)."""
    if not parent.is_dir():
        return
    for tmp in parent.glob(".*.*.tmp"):
        name, _, pid = tmp.name[1:-4].rpartition(".")
        if not (ID_PATTERN.fullmatch(name) and pid.isdigit() and int(pid) > 0):
            continue
        if tmp.is_symlink() or not tmp.is_dir() or int(pid) == os.getpid():
            continue
        if not pid_alive(int(pid)):
            shutil.rmtree(tmp, ignore_errors=True)


class SessionStore:
    """The session folder: manifest, protocol copy, trial folders, questionnaires."""

    def __init__(self, path: Path, manifest: dict[str, Any], plan: SessionPlan) -> None:
        self.path = path
        self.manifest = manifest
        self.plan = plan
        self.notes: list[str] = []  # damaged trials found on --resume, one line each

    # -- opening -------------------------------------------------------------------------

    @staticmethod
    def locate(protocol: Protocol, participant: str, session: str, out: str | Path) -> Path:
        return session_dir(out, protocol.study.id, participant, session)

    @classmethod
    def preflight(
        cls, protocol: Protocol, participant: str, session: str, out: str | Path, resume: bool
    ) -> Path:
        """Refuse early (before any window opens) what `create`/`resume` would refuse."""
        path = cls.locate(protocol, participant, session, out)
        writable_folder(out, where="--out")
        if resume:
            if not (path / SESSION_FILE).is_file():
                raise UserError(
                    "--resume",
                    f"there is no session to resume at {path}",
                    "start it without --resume (or check --participant/--session/--out)",
                )
        elif path.exists():
            raise UserError(
                "--session",
                f"{path} already exists; it is never overwritten",
                "continue it with --resume, or choose another --session",
            )
        return path

    @classmethod
    def create(cls, protocol: Protocol, plan: SessionPlan, out: str | Path) -> SessionStore:
        path = cls.preflight(protocol, plan.participant, plan.session, out, resume=False)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:  # e.g. a file where the study or participant folder goes
            raise UserError(
                f"--out {out}",
                f"{path.parent} cannot be made ({exc.strerror or type(exc).__name__})",
                "move the file in its way, or choose another data folder",
            ) from None
        # Built in a hidden folder beside its place and renamed into it, so that a session
        # folder never exists without its manifest: one left half-made by a kill was taken
        # neither by a new run ("already exists") nor by --resume ("no session"). The
        # rename fails onto a folder with anything in it, so of two runners racing for
        # one session only one wins.
        building = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        _remove_dead_builds(path.parent)
        shutil.rmtree(building, ignore_errors=True)  # a dead runner's, with this pid
        building.mkdir()
        copy = building / PROTOCOL_COPY
        with open(copy, "wb") as f:
            f.write(protocol.raw)
            f.flush()
            os.fsync(f.fileno())
        manifest: dict[str, Any] = {
            "schema": SCHEMA,
            "study": plan.study,
            "participant": plan.participant,
            "session": plan.session,
            "protocol_file": str(protocol.source),
            "protocol_copy": PROTOCOL_COPY,
            "protocol_sha256": protocol.sha256,
            "system": protocol.system,
            "system_options": protocol.system_options.make_kwargs(),
            "seed": plan.seed,
            "counterbalance": plan.counterbalance,
            "condition_order": list(plan.condition_order),
            **_between_entry(plan),
            "trials": [t.to_json() for t in plan.trials],
            "done": {},
            "attempts": {},
            "status": "running",
            "versions": package_versions(),
            "started": now_iso(),
            "updated": now_iso(),
            "runs": 1,
            "run_log": [_new_run(1)],
        }
        store = cls(building, manifest, plan)
        store.save()
        try:
            os.rename(building, path)
        except OSError:
            shutil.rmtree(building, ignore_errors=True)
            raise UserError(
                "--session",
                f"{path} already exists; it is never overwritten",
                "continue it with --resume, or choose another --session",
            ) from None
        store.path = path
        return store

    @classmethod
    def resume(
        cls, protocol: Protocol, participant: str, session: str, out: str | Path
    ) -> SessionStore:
        path = cls.preflight(protocol, participant, session, out, resume=True)
        manifest = _read_json(path / SESSION_FILE, "the session manifest")
        if manifest.get("schema") != SCHEMA:
            raise UserError(
                str(path / SESSION_FILE),
                f"schema {manifest.get('schema')!r}, this runner writes {SCHEMA}",
                "resume it with the version of atvs that started it",
            )
        if manifest.get("protocol_sha256") != protocol.sha256:
            raise UserError(
                str(protocol.source),
                f"differs from the protocol session {path} was started with "
                f"(sha256 {str(manifest.get('protocol_sha256'))[:12]}…)",
                f"resume with the copy the session keeps: {path / PROTOCOL_COPY}",
            )
        plan = _plan_of_manifest(manifest, path / SESSION_FILE)
        if (plan.participant, plan.session) != (participant, session):
            raise UserError(
                str(path / SESSION_FILE),
                f"belongs to {plan.participant}/{plan.session}",
                "check --participant and --session",
            )
        for i, trial in enumerate(plan.trials):  # every folder before anything is touched
            inside(path, trial.dir, where=f"{path / SESSION_FILE}: trials[{i}].dir")
        manifest["run_log"] = _run_log(manifest)
        manifest["runs"] = manifest.get("runs", 1) + 1
        manifest["run_log"].append(_new_run(manifest["runs"]))
        manifest["versions"] = manifest.get("versions") or package_versions()
        store = cls(path, manifest, plan)
        _remove_dead_builds(path.parent)
        store._remove_temporaries()
        store.recover()
        # a finished session stays finished: nothing is left to run
        manifest["status"] = "complete" if store.complete else "running"
        if store.complete:
            store._end_run("complete", "")
        store.save()
        return store

    def _remove_temporaries(self) -> None:
        """Half-written temporary files of an atomic write a crash interrupted (not data)."""
        for folder in (self.path, *(self.trial_dir(t) for t in self.plan.trials)):
            if folder.is_dir() and not folder.is_symlink():
                for tmp in folder.glob(".*.tmp"):
                    if tmp.is_file() and not tmp.is_symlink():
                        tmp.unlink()

    # -- state ---------------------------------------------------------------------------

    def save(self) -> None:
        self.manifest["updated"] = now_iso()
        write_json_atomic(self.path / SESSION_FILE, self.manifest)

    def outcome(self, trial: PlannedTrial) -> str | None:
        return self.manifest["done"].get(str(trial.index))

    def is_complete(self, trial: PlannedTrial) -> bool:
        """Settled: a result of the task, or skipped by the experimenter."""
        return self.outcome(trial) in SETTLED_OUTCOMES

    def pending(self) -> list[PlannedTrial]:
        return [t for t in self.plan.trials if not self.is_complete(t)]

    @property
    def complete(self) -> bool:
        return not self.pending()

    def attempts(self, trial: PlannedTrial) -> int:
        return int(self.manifest["attempts"].get(str(trial.index), 0))

    def trial_dir(self, trial: PlannedTrial) -> Path:
        return inside(
            self.path, trial.dir, where=f"{self.path / SESSION_FILE}: trial {trial.index}"
        )

    # -- trials --------------------------------------------------------------------------

    def begin_trial(self, trial: PlannedTrial) -> tuple[Path, int]:
        """The folder for a new attempt of ``trial`` (earlier attempts moved aside)."""
        tdir = self.trial_dir(trial)
        previous = self.attempts(trial)
        if tdir.exists():
            self._set_aside(tdir, previous)
        tdir.mkdir(exist_ok=True)
        attempt = previous + 1
        self.manifest["attempts"][str(trial.index)] = attempt
        self.manifest["done"].pop(str(trial.index), None)
        self.save()
        return tdir, attempt

    def _set_aside(self, tdir: Path, attempt: int) -> None:
        files = [p for p in tdir.iterdir() if not p.name.startswith("attempt-")]
        if not files:
            return
        info = tdir / TRIAL_FILE
        if info.is_file():
            try:
                said = json.loads(info.read_bytes().decode("utf-8")).get("attempt")
            except (OSError, ValueError, AttributeError, RecursionError):
                said = None  # damaged: the manifest's count names the folder
            if isinstance(said, int) and not isinstance(said, bool) and 1 <= said <= 10**6:
                attempt = said
        dest = tdir / attempt_dir_name(max(1, attempt))
        dest.mkdir(exist_ok=True)
        for p in files:
            target = dest / p.name
            if target.exists():  # never overwrite; keep both
                target = dest / f"{p.name}.{now_iso().replace(':', '')}"
            os.replace(p, target)

    def finish_trial(self, trial: PlannedTrial, outcome: str) -> None:
        if outcome not in OUTCOMES:
            raise ValueError(f"unknown outcome {outcome!r}")
        self.manifest["done"][str(trial.index)] = outcome
        if self.complete:
            self.manifest["status"] = "complete"
            self.manifest.pop("stopped_because", None)  # an earlier run's; run_log keeps it
            self._end_run("complete", "")
        self.save()

    def stop(self, reason: str) -> None:
        """This run stops early for ``reason``: ``status`` and ``stopped_because`` say so
        (the latest run's), and the run's entry in ``run_log`` keeps it for good."""
        self.manifest["status"] = "stopped"
        self.manifest["stopped_because"] = reason
        self._end_run("stopped", reason)
        self.save()

    def _end_run(self, status: str, reason: str) -> None:
        log = self.manifest.setdefault("run_log", [])
        if not log:
            log.append(_new_run(int(self.manifest.get("runs", 1))))
        log[-1].update(status=status, ended=now_iso(), stopped_because=reason)

    def add_note(
        self, text: str, *, trial: int | None, attempt: int | None, t: float | None
    ) -> None:
        """An experimenter's note into ``notes`` (wall-clock time, and the trial, attempt
        and trial time it was taken at, None between trials)."""
        note = {"at": now_iso(), "trial": trial, "attempt": attempt,
                "t": None if t is None else round(float(t), 3), "text": text}  # fmt: skip
        self.manifest.setdefault("notes", []).append(note)
        self.save()

    # -- questionnaires ------------------------------------------------------------------

    def tlx_path(self, block: int) -> Path:
        return self.path / tlx_file_name(block)

    def write_tlx(self, block: int, condition: str, scales: dict[str, int], raw: float) -> None:
        path = self.tlx_path(block)
        if path.exists():
            return  # answered before a crash: never overwritten
        write_json_atomic(
            path,
            {
                "schema": SCHEMA,
                "block": block,
                "condition": condition,
                "order_position": block,
                "scales": scales,
                "raw_tlx": round(raw, 3),
                "answered": now_iso(),
            },
        )

    # -- recovery ------------------------------------------------------------------------

    def recover(self) -> list[int]:
        """Settle trials a crash left open; returns the indices marked aborted.

        A trial whose ``trial.json`` already has a final outcome (the crash came between
        it and the manifest) is adopted as done, never re-run — once its samples decode
        and match the count and checksum recorded at its end and its events are whole.
        Otherwise the attempt is kept as aborted: the stream becomes ``samples.parquet``
        up to its last whole batch, a torn last event line is cut, an ``abort`` event is
        added. An attempt whose files
        are damaged is marked aborted with its files untouched (a line in ``notes``).
        """
        aborted = []
        for trial in self.plan.trials:
            if self.is_complete(trial):
                continue
            tdir = self.trial_dir(trial)
            if not tdir.is_dir() or not any(
                p for p in tdir.iterdir() if not p.name.startswith("attempt-")
            ):
                continue
            try:
                info = self._read_attempt_info(trial, tdir)
                outcome = info.get("outcome")
                if outcome in SETTLED_OUTCOMES and (tdir / SAMPLES_PARQUET).is_file():
                    _check_finished_samples(tdir, info)
                    _check_events(tdir / EVENTS_FILE)
                    self.manifest["done"][str(trial.index)] = outcome
                    continue
                if outcome == "aborted" and not (tdir / SAMPLES_STREAM).exists():
                    self.manifest["done"][str(trial.index)] = "aborted"
                    continue
                self._recover_attempt(trial, tdir, info)
            except DamagedData as damage:
                self.notes.append(
                    f"{tdir}: {damage.message}; trial {trial.index} is counted as aborted, its "
                    "files are kept as found and it runs again"
                )
            aborted.append(trial.index)
            self.manifest["done"][str(trial.index)] = "aborted"
        return aborted

    def _read_attempt_info(self, trial: PlannedTrial, tdir: Path) -> dict[str, Any]:
        """The attempt's ``trial.json`` checked like input ({} when there is none yet);
        `DamagedData` when it cannot be read, has wrong types or names another trial."""
        path = tdir / TRIAL_FILE
        if not path.is_file():
            return {}
        try:
            info = json.loads(path.read_bytes().decode("utf-8"))
        except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
            msg = f"{TRIAL_FILE} cannot be read: {_short(exc)}"
            raise DamagedData("bad_trial_json", msg) from None
        if not isinstance(info, dict):
            raise DamagedData("bad_trial_json", f"{TRIAL_FILE} is not a JSON object")
        _check_trial_info(info, self.manifest, trial.index, None)
        return info

    def _recover_attempt(self, trial: PlannedTrial, tdir: Path, info: dict[str, Any]) -> None:
        stream, parquet = tdir / SAMPLES_STREAM, tdir / SAMPLES_PARQUET
        events = tdir / EVENTS_FILE
        _check_events(events)  # before anything is changed: a damaged log is left as found
        if stream.exists() and parquet.exists():
            _parquet_rows(parquet)  # the parquet must be whole before the stream goes
            stream.unlink()  # converted just before the crash; the parquet is whole
        elif stream.exists():
            table = read_stream(stream)
            if table is not None and table.num_rows and "t" not in table.column_names:
                raise DamagedData("bad_samples", f"{SAMPLES_STREAM} has no column t")
            stream_to_parquet(tdir, {"recovered": "true"})
        rows, t_last = _parquet_rows(parquet) if parquet.exists() else (0, None)
        repair_events(events)
        reason = "session stopped before the trial ended (recovered on --resume)"
        with EventLog(events) as log:
            log.write(t_last or 0.0, "abort", reason)
        aborted = {
            "attempt": int(info.get("attempt", max(1, self.attempts(trial)))),
            "outcome": "aborted",
            "abort_reason": reason,
            "duration": t_last,
            "samples": rows,
            "recovered": now_iso(),
        }
        write_recovered(tdir, _trial_stub(self, trial), info, aborted)


def _new_run(number: int) -> dict[str, Any]:
    return {"run": number, "started": now_iso(), "ended": None, "status": "running",
            "stopped_because": ""}  # fmt: skip


def _run_log(manifest: dict[str, Any]) -> list[dict[str, Any]]:
    """The runs so far, before a new one is added on ``--resume``. A manifest from before
    ``run_log`` knew only the count and the last stop: its runs get what is known (the
    first run's start, the last stop's reason). A run still ``running`` ended without
    saying so: it was killed."""
    log = [dict(r) for r in manifest.get("run_log", [])]
    if not log:
        n, status = max(1, int(manifest.get("runs", 1))), manifest.get("status")
        reason = str(manifest.get("stopped_because", ""))
        log = [{"run": k, "started": manifest.get("started") if k == 1 else None, "ended": None,
                "status": "unknown", "stopped_because": ""} for k in range(1, n + 1)]  # fmt: skip
        last = log[-1]
        if status == "stopped":
            last.update(status="stopped", stopped_because=reason)
        elif status == "complete":
            last["status"] = "complete"
            if reason and n > 1:  # an earlier run's stop that the old format kept
                log[-2].update(status="stopped", stopped_because=reason)
        else:
            last["status"] = "running"
    for r in log:
        if r.get("status") == "running":
            r.update(status="killed", stopped_because=KILLED)
    return log


def _parquet_rows(parquet: Path) -> tuple[int, float | None]:
    """Rows of a samples parquet and its last ``t`` (None when empty); `DamagedData` if the
    file does not decode."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        t = pq.read_table(parquet, columns=["t"])["t"]
    except (pa.ArrowException, OSError, ValueError, KeyError) as exc:
        msg = f"{SAMPLES_PARQUET} cannot be read: {_short(exc)}"
        raise DamagedData("bad_samples", msg) from None
    if not len(t):
        return 0, None
    try:
        return len(t), round(float(t[-1].as_py()), 9)
    except (TypeError, ValueError) as exc:
        msg = f"{SAMPLES_PARQUET}: t is not numeric ({_short(exc)})"
        raise DamagedData("bad_samples", msg) from None


def _check_finished_samples(tdir: Path, info: Mapping[str, Any]) -> None:
    """A finished attempt's samples decode and match the count and checksum its
    ``trial.json`` and parquet state (`analysis.samples.read_samples`)."""
    rows = info.get("samples")
    read_samples(tdir, expected_rows=rows if isinstance(rows, int) else None)


def _check_events(path: Path) -> None:
    """Every whole line of ``events.jsonl`` is a JSON object (a torn last line is a crash's
    and is cut later); `DamagedData` otherwise."""
    if not path.is_file():
        return
    lines = path.read_bytes().split(b"\n")[:-1]
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            event = json.loads(line.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError) as exc:
            raise DamagedData("bad_events", f"{EVENTS_FILE} line {number}: {_short(exc)}") from None
        if not isinstance(event, dict):
            raise DamagedData("bad_events", f"{EVENTS_FILE} line {number} is not a JSON object")


def _trial_stub(store: SessionStore, trial: PlannedTrial) -> dict[str, Any]:
    m = store.manifest
    return {
        "schema": SCHEMA,
        "study": m["study"],
        "participant": m["participant"],
        "session": m["session"],
        **trial.to_json(),
        "system": m["system"],
        "system_options": recorded_system_options(m),
        "protocol_sha256": m["protocol_sha256"],
        "versions": package_versions(),  # of this run: a resumed session may differ
    }


def session_system_options(path: Path) -> dict[str, Any] | None:
    """The system options of the session.json at ``path`` (a session folder), or None if
    it cannot be read (`SessionStore.resume` then says why)."""
    try:
        manifest = json.loads((path / SESSION_FILE).read_bytes().decode("utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    if not isinstance(manifest, Mapping):
        return None
    options = recorded_system_options(manifest)
    import sims

    system = str(manifest.get("system", ""))
    try:  # read back, so checked like input: a damaged entry must not reach sims.make
        # the actuation options and those the machine's registry entry records (the
        # forwarder's held_sensor, the loader's open_claws)
        known = sims.option_names(system)
        unknown = [k for k in options if k not in known]
        if unknown:
            raise sims.OptionError(
                unknown[0], "is not a system option", "restore session.json from a backup"
            )
        sims.check_options(system, options)
    except sims.OptionError as exc:
        raise UserError(
            str(path / SESSION_FILE),
            f"system_options.{_short(exc.field)}: {exc.problem}",
            "restore it from a backup or start another --session",
        ) from None
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise UserError(
            str(path / SESSION_FILE),
            f"system_options cannot build the machine ({_short(exc)})",
            "restore it from a backup or start another --session",
        ) from None
    return options
