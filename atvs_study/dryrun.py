"""Dry runs: a whole study with simulated participants, on the participants' own code path.

``atvs dry-run PROTOCOL --participants N --jobs J --seed S`` draws N simulated people
from the seeded population (`atvs_study.operators.population`), then runs each one's
session through `atvs_study.session_runner.run_session` — the same planning, counterbalancing,
recording and resume as ``atvs run`` — with no window and an as-fast clock.

Sessions are independent: a participant's operators, trial seeds and questionnaire
answers come from that participant's own seed only, so the data are identical whatever
J is, and whichever worker happens to run a participant. Workers are separate processes
(the simulators are single-threaded); the parent only watches the session manifests on
disk to drive the progress bar, so a worker that dies loses nothing already written,
and ``--resume`` continues every unfinished session. What a simulated participant says
in the NASA-TLX is computed from the block's recorded trials, so it too is the same
whether or not a run was interrupted.

``--rerun`` also exports every finished trial as ``trial.rrd`` (as ``atvs run`` always
does); it is off by default because the export costs time on every trial.
"""

from __future__ import annotations

import argparse
import atexit
import json
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import pandas as pd
from pyarrow import ArrowException

from atvs_study.data_layout import SAMPLES_PARQUET, SESSION_FILE, writable_folder
from atvs_study.errors import UserError
from atvs_study.goal import TaskGoal
from atvs_study.modes import brief_for
from atvs_study.operators.base import AXES, Operator, OperatorInput
from atvs_study.operators.population import SimulatedParticipant, draw_population
from atvs_study.protocol import Protocol, load_protocol, parse_protocol
from atvs_study.questionnaire import TLX_SCALES
from atvs_study.session import FINAL_OUTCOMES
from atvs_study.session_plan import SessionPlan, plan_session
from sims import jit
from sims.base import Observation

if TYPE_CHECKING:  # the runner imports the simulators; workers load it when they run
    from atvs_study.cluster import ClusterSpec
    from atvs_study.run_context import TrialContext

SESSION = "s1"


@dataclass(frozen=True, kw_only=True)
class DryRunSummary:
    out: Path
    participants: tuple[str, ...]
    trials: int  # planned trials over all sessions
    done: int  # trials with a final outcome
    ran: int  # of those, trials that this call ran (not resumed as already done)
    seconds: float  # wall time of this call


class _Labelled(Operator):
    """Wraps an operator to name it ``simulated:<skill>`` in ``trial.json``."""

    def __init__(self, inner: Operator, label: str) -> None:
        self.inner = inner
        self.label = label

    def act(self, view: Observation, guidance: np.ndarray, t: float) -> OperatorInput:
        return self.inner.act(view, guidance, t)


def operator_factory(
    person: SimulatedParticipant, goal: TaskGoal
) -> Callable[[TrialContext], Operator]:
    """The runner's operator factory for one simulated participant's trials."""

    def make(ctx: TrialContext) -> Operator:
        brief = brief_for(ctx.system, ctx.condition.mode, ctx.condition.param_dict())
        inner = person.operator_for(
            ctx.system,
            goal=goal,
            brief=brief,
            trial_index=ctx.trial.index - 1,  # from 0: the first trial has no practice yet
        )
        return _Labelled(inner, person.label)

    return make


def stick_activity(trial_dir: Path) -> float | None:
    """Mean summed absolute stick deflection per control step of a recorded trial
    (0 = hands off), from its ``samples.parquet``; None when there is none."""
    path = trial_dir / SAMPLES_PARQUET
    if not path.is_file():
        return None
    columns = [f"ax_{a}" for a in AXES]
    try:
        axes = pd.read_parquet(path, columns=columns).to_numpy(dtype=float)
    except (ArrowException, OSError, ValueError, KeyError, TypeError) as exc:
        # a finished trial's file damaged on disk: the answer would silently change
        reason = " ".join(str(exc).split())[:80]
        raise UserError(
            str(path),
            f"cannot be read for the simulated TLX of its block ({reason})",
            "restore it from a backup, or run the dry run again into another --out folder",
        ) from None
    return float(np.abs(axes).sum(axis=1).mean()) if len(axes) else 0.0


class SimulatedTLX:
    """Raw NASA-TLX answers of a simulated participant after a condition block.

    A heuristic self-report model, not a validated one: every scale rises with the
    participant's own stick activity during the block (doing the work oneself is the
    largest workload driver between shared-control modes) and with inexperience, plus a
    seeded per-answer scatter; answers are in steps of 5 as on the paper form. It gives
    dry-run reports a TLX column with plausible structure so the analysis path is
    exercised; it says nothing about how real people will answer.

    The activity is read from the block's recorded trials (`stick_activity`), not
    counted in memory, so a block whose trials ran in different processes (a dry run
    killed and resumed) gets the same answers as one run straight through.
    """

    # (base, per unit activity, per unit inexperience) for each scale, 0..100
    MODEL: ClassVar[dict[str, tuple[float, float, float]]] = {
        "mental": (30.0, 25.0, 20.0),
        "physical": (10.0, 40.0, 10.0),
        "temporal": (25.0, 20.0, 15.0),
        "performance": (20.0, 15.0, 25.0),
        "effort": (20.0, 40.0, 20.0),
        "frustration": (15.0, 15.0, 25.0),
    }

    def __init__(self, person: SimulatedParticipant, session_dir: Path, plan: SessionPlan):
        self.person = person
        self.session_dir = Path(session_dir)
        self.plan = plan

    def ask(self, *, block: int, condition: str) -> dict[str, int]:
        found = [stick_activity(self.session_dir / t.dir) for t in self.plan.block(block)]
        used = [a for a in found if a is not None]
        # A stick pushed fully on about two axes is "working flat out".
        activity = min(1.0, float(np.mean(used)) / 2.0) if used else 0.0
        rng = np.random.default_rng(np.random.SeedSequence([self.person.seed, 7919, block]))
        out = {}
        for scale in TLX_SCALES:
            base, per_activity, per_novice = self.MODEL[scale]
            value = base + per_activity * activity + per_novice * (1.0 - self.person.skill)
            value += rng.normal(0.0, 8.0)
            out[scale] = int(np.clip(5 * round(value / 5), 0, 100))
        return out


@dataclass(frozen=True)
class ProtocolText:
    """A validated protocol as it travels to a worker: its bytes, the name it was given
    (recorded in every session manifest) and its sha256. A worker re-reads the bytes
    with `parse_protocol`, never a path, so a worker on another machine needs no copy
    of the file and cannot pick up an edited one."""

    source: str
    raw: bytes
    sha256: str

    @classmethod
    def of(cls, protocol: Protocol) -> ProtocolText:
        return cls(source=str(protocol.source), raw=protocol.raw, sha256=protocol.sha256)

    def load(self) -> Protocol:
        protocol = parse_protocol(self.raw, Path(self.source))
        if protocol.sha256 != self.sha256:  # damaged in transit: refuse rather than run it
            raise UserError(self.source, "arrived damaged at a worker", "run the command again")
        return protocol


@dataclass(frozen=True)
class SessionTask:
    """One simulated participant's session: the unit of work of every executor."""

    protocol: ProtocolText
    person: SimulatedParticipant
    out: str
    resume: bool  # the session folder exists: continue it
    rerun: bool = False


def _run_participant(task: SessionTask, out: str | None = None) -> tuple[str, int, int]:
    """One simulated participant's whole session, into ``out`` (default ``task.out``);
    runs in a worker process. Returns (participant, trials done, trials planned)."""
    from atvs_study.run_context import SessionCollaborators
    from atvs_study.session_runner import run_session
    from atvs_study.simulated_answers import SimulatedRespondent

    protocol = task.protocol.load()
    person = task.person
    out = task.out if out is None else out
    session_dir = _session_dir(protocol, Path(out), person.id)
    plan = plan_session(protocol, person.id, SESSION)
    result = run_session(
        protocol,
        person.id,
        SessionCollaborators(
            operator_factory=operator_factory(person, protocol.task.goal),
            questionnaire=SimulatedTLX(person, session_dir, plan),
            respondent=SimulatedRespondent(person, session_dir, plan),
            rerun=task.rerun,
        ),
        out=out,
        session=SESSION,
        resume=task.resume,
    )
    return person.id, result.done, result.planned


def _count_done(folders: list[Path]) -> int:
    done = 0
    for folder in folders:
        try:
            manifest = json.loads((folder / SESSION_FILE).read_bytes().decode("utf-8"))
        except (OSError, ValueError, RecursionError):
            continue  # not started yet, being replaced right now, or damaged (resume says so)
        settled = manifest.get("done") if isinstance(manifest, dict) else None
        if isinstance(settled, dict):
            done += sum(1 for v in settled.values() if v in FINAL_OUTCOMES)
    return done


def _session_dir(protocol: Protocol, out: Path, pid: str) -> Path:
    return out / protocol.study.id / pid / SESSION


@dataclass(frozen=True)
class Batch:
    """The sessions one command runs (a dry run, or every variant of a sweep), checked."""

    tasks: tuple[SessionTask, ...]
    folders: tuple[Path, ...]  # each task's session folder, in the same order
    trials: int  # planned trials over all sessions

    def __add__(self, other: Batch) -> Batch:
        return Batch(
            tasks=self.tasks + other.tasks,
            folders=self.folders + other.folders,
            trials=self.trials + other.trials,
        )


def plan_batch(
    protocol: Protocol,
    people: list[SimulatedParticipant],
    out: Path,
    *,
    resume: bool,
    rerun: bool = False,
) -> Batch:
    """Every simulated session of ``protocol`` into ``out``, refused as a whole (one line,
    nothing started) when a placement fails or sessions exist without ``resume``."""
    folders = tuple(_session_dir(protocol, out, p.id) for p in people)
    plans = [plan_session(protocol, p.id, SESSION) for p in people]
    _check_every_placement(protocol, plans)
    existing = [f for f in folders if (f / SESSION_FILE).exists()]
    if existing and not resume:
        raise UserError(
            str(existing[0]),
            f"{len(existing)} simulated session(s) of this study already exist here",
            "add --resume to continue them, or pass another --out folder",
        )
    text = ProtocolText.of(protocol)
    tasks = tuple(
        SessionTask(text, p, str(out), (f / SESSION_FILE).exists(), rerun)
        for p, f in zip(people, folders, strict=True)
    )
    trials = sum(len(plan.trials) for plan in plans)  # groups of [design.between] differ
    return Batch(tasks=tasks, folders=folders, trials=trials)


def dry_run(
    protocol_path: str | Path,
    *,
    participants: int,
    jobs: int = 1,
    seed: int = 0,
    out: str | Path = "participants",
    resume: bool = False,
    progress: bool = True,
    rerun: bool = False,
    cluster: ClusterSpec | None = None,
) -> DryRunSummary:
    """Run ``participants`` simulated sessions of a protocol in ``jobs`` processes, or on
    a Dask ``cluster`` (`atvs_study.cluster`).

    This is the ``atvs dry-run`` command as a function (its options, keyword-only, one
    to one); `run_batch` owns the executors and the progress bar.

    ``rerun``: also write every trial's ``trial.rrd`` (off by default: the export adds
    to every trial's cost and a dry run is about the numbers; ``atvs replay SESSION
    --save DIR`` builds recordings afterwards for the trials one wants to look at).
    """
    (summary,) = dry_run_studies(
        [protocol_path],
        participants=participants,
        jobs=jobs,
        seed=seed,
        out=out,
        resume=resume,
        progress=progress,
        rerun=rerun,
        cluster=cluster,
    )
    return summary


def dry_run_studies(
    protocol_paths: Sequence[str | Path],
    *,
    participants: int,
    jobs: int = 1,
    seed: int = 0,
    out: str | Path = "participants",
    resume: bool = False,
    progress: bool = True,
    rerun: bool = False,
    cluster: ClusterSpec | None = None,
) -> tuple[DryRunSummary, ...]:
    """`dry_run` of several protocols as one batch: their sessions, in the order the
    protocols are given, share one executor and one progress bar, so the workers that
    finish one study's sessions go on with the next study's instead of waiting for the
    last session of a study to end (and the pool starts once). Each study's data are
    those its own dry run writes (sessions are independent); one summary per protocol,
    whose ``seconds`` is the whole call's."""
    _check_counts(participants=participants, jobs=jobs, seed=seed)
    if not protocol_paths:
        raise UserError("protocol", "none given", "pass a protocol file (.toml)")
    protocols = [load_protocol(path) for path in protocol_paths]
    _check_distinct_studies(protocols)
    out = writable_folder(out, where="--out")
    people = draw_population(participants, seed)
    parts = [plan_batch(p, people, out, resume=resume, rerun=rerun) for p in protocols]
    batch = parts[0]
    for part in parts[1:]:
        batch = batch + part
    started = time.perf_counter()
    before = [_count_done(list(part.folders)) for part in parts]
    run_batch(batch, jobs=jobs, cluster=cluster, progress=progress)
    seconds = time.perf_counter() - started
    summaries = []
    for protocol, part, done_before in zip(protocols, parts, before, strict=True):
        done = _count_done(list(part.folders))
        summaries.append(
            DryRunSummary(
                out=out / protocol.study.id,
                participants=tuple(p.id for p in people),
                trials=part.trials,
                done=done,
                ran=done - done_before,
                seconds=seconds,
            )
        )
    return tuple(summaries)


def _check_distinct_studies(protocols: list[Protocol]) -> None:
    """Two protocols of one study would write the same session folders: refused."""
    seen: dict[str, Protocol] = {}
    for protocol in protocols:
        other = seen.setdefault(protocol.study.id, protocol)
        if other is not protocol:
            raise UserError(
                str(protocol.source),
                f"is study {protocol.study.id!r}, as {other.source} is; their sessions would "
                "share folders",
                "dry-run them one after the other into different --out folders",
            )


def run_batch(
    batch: Batch,
    *,
    jobs: int = 1,
    cluster: ClusterSpec | None = None,
    progress: bool = True,
    on_start: Callable[[], None] | None = None,
) -> int:
    """Run every session of ``batch``: in this process (J = 1), a local process pool
    (J > 1) or on a Dask cluster; returns the trials done over all its sessions.
    ``on_start`` runs once the executor is there, before the first session."""
    start = on_start or (lambda: None)
    if cluster is None:
        start()
        return _with_progress(batch, progress, lambda bar: _run_in_pool(batch, jobs, bar))
    from atvs_study.cluster import connect, run_on_cluster

    with connect(cluster) as client:  # an unreachable scheduler stops it before any output
        start()
        return _with_progress(
            batch, progress, lambda bar: run_on_cluster(batch, client, cluster, bar)
        )


def _with_progress(batch: Batch, progress: bool, run: Callable[[Any], None]) -> int:
    folders = list(batch.folders)
    bar = _progress(batch.trials, _count_done(folders), enabled=progress)
    try:
        run(bar)
    finally:
        done = _count_done(folders)
        bar.update(done - bar.n)
        bar.close()  # also on an error: its one line starts a line of its own
    return done


def _run_in_pool(batch: Batch, jobs: int, bar) -> None:
    """J processes on this machine; progress from the manifests on disk, whoever writes them."""
    folders = list(batch.folders)
    finished = threading.Event()

    def watch() -> None:
        while not finished.wait(0.5):
            bar.update(_count_done(folders) - bar.n)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        if jobs == 1:
            for task in batch.tasks:
                _run_participant(task)
        else:
            # fresh interpreters: no inherited SDL/GL state, same start-up as J = 1
            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(
                max_workers=jobs,
                mp_context=context,
                initializer=_start_worker,
                initargs=(os.getpid(), jit.SharedCompile(context), _systems(batch)),
            ) as pool:
                futures = [pool.submit(_run_participant, task) for task in batch.tasks]
                for f in futures:
                    f.result()  # re-raise a worker's error here
    finally:
        finished.set()
        watcher.join()


def _systems(batch: Batch) -> tuple[tuple[str, dict[str, Any]], ...]:
    """The system and its build options of each of the batch's protocols."""
    protocols = {t.protocol.sha256: t.protocol for t in batch.tasks}.values()
    built = [text.load() for text in protocols]
    return tuple((p.system, p.system_options.make_kwargs()) for p in built)


def _start_worker(
    parent: int, share: jit.SharedCompile, systems: tuple[tuple[str, dict[str, Any]], ...]
) -> None:
    """A pool worker's start: it dies with its parent (`_die_with_parent`) and loads the
    kernels its sessions call, sharing their compiling with the other workers when they
    are not in numba's cache (a fresh checkout: ≈ 15 s of CPU for each worker alone,
    about half that each when shared)."""
    _die_with_parent(parent)
    _load_kernels(share, systems)


def _load_kernels(
    share: jit.SharedCompile, systems: tuple[tuple[str, dict[str, Any]], ...]
) -> None:
    """Every kernel a session loads: the session runner's modules and each system's own
    (noted as its module is imported, so each system is built once here)."""
    import atvs_study.session_runner  # noqa: F401  (the modules `_run_participant` runs)
    from atvs_study.run_context import make_system

    try:
        for name, options in systems:
            make_system(name, **options)
        jit.load_shared(share)
    except Exception:
        # nothing is lost: the session's own `jit.load` meets the same error and
        # reports it, with its traceback, through its future (a failing initializer
        # would only break the pool, with no word of why)
        return


def _die_with_parent(parent: int) -> None:
    """A pool worker stops the moment the dry run that started it is gone (killed, or its
    terminal closed): left alone it would go on with its session unseen, and a resumed
    run would then write into the same session folder beside it. Stopping is a kill, which
    the recorder already survives (the trial resumes as a new attempt)."""

    done = threading.Event()

    def watch() -> None:
        while not done.wait(0.2):
            if os.getppid() != parent:
                os.kill(os.getpid(), signal.SIGKILL)

    watcher = threading.Thread(target=watch, name="die-with-parent", daemon=True)
    watcher.start()

    def stop() -> None:  # a worker ending normally: no thread left when modules are torn
        done.set()  # down (one still polling made ruckig's bindings report leaks at exit)
        watcher.join()

    atexit.register(stop)


MAX_PARTICIPANTS = 9999  # ids S0001…S9999; more is a typo, not a study
MAX_JOBS = 256


def _check_counts(*, participants: int, jobs: int, seed: int) -> None:
    """The numeric options, refused at the edge with one line each."""
    if not 1 <= participants <= MAX_PARTICIPANTS:
        raise UserError(
            "--participants",
            f"must be 1..{MAX_PARTICIPANTS}, got {participants}",
            "pass the number of simulated participants, e.g. --participants 12",
        )
    if not 1 <= jobs <= MAX_JOBS:
        raise UserError(
            "--jobs", f"must be 1..{MAX_JOBS}, got {jobs}", "pass J ≥ 1 (at most one per core)"
        )
    if not 0 <= seed < 2**63:
        raise UserError("--seed", f"must be a whole number ≥ 0, got {seed}", "e.g. --seed 1")


def _check_every_placement(protocol: Protocol, plans: list[SessionPlan]) -> None:
    """Every simulated session's (scenario, seed) places its logs, before any starts, so
    a bad scenario stops the dry run at once rather than after some sessions ran."""
    from atvs_study.protocol import check_against_system
    from atvs_study.protocol.system_checks import check_placement
    from atvs_study.run_context import make_system

    system = make_system(protocol.system, **protocol.system_options.make_kwargs())
    scenarios = check_against_system(protocol, system)
    trials = {(t.scenario, t.seed) for plan in plans for t in plan.trials}
    check_placement(protocol, system, scenarios, trials)


def _progress(total: int, initial: int, *, enabled: bool):
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        unit="trial",
        desc="dry run",
        disable=not enabled,
        file=sys.stderr,
        dynamic_ncols=True,
    )


def cli_dry_run(args: argparse.Namespace) -> int:
    from atvs_study.cluster import cluster_from_args
    from atvs_study.dryrun_summary import print_summary

    summaries = dry_run_studies(
        args.protocol,
        participants=args.participants,
        jobs=args.jobs,
        seed=args.seed,
        out=args.out,
        resume=args.resume,
        rerun=getattr(args, "rerun", False),
        cluster=cluster_from_args(args),
    )
    seconds = summaries[0].seconds  # the whole batch's, the same in each
    ran = sum(s.ran for s in summaries)
    rate = ran / seconds * 60 if seconds > 0 else float("nan")
    for summary in summaries:
        print(
            f"dry run: {len(summary.participants)} simulated participants, "
            f"{summary.done}/{summary.trials} trials done; {summary.ran} run now → {summary.out}"
        )
        print_summary(summary.out, jobs=args.jobs)  # jobs checked by `dry_run_studies`
    print(f"dry run: {ran} trials run in {seconds:.1f} s ({rate:.0f} trials/min)")
    complete = all(s.done == s.trials for s in summaries)
    return 0 if complete else 1
