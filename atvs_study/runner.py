"""The study runner: one trial, and a participant's whole session.

Session (`run_session`)::

    protocol ──plan_session──► SessionPlan (order, trials, seeds)
    SessionStore.create / .resume (recovers an interrupted attempt as aborted)
    system = sims.make(protocol.system); regions and scenarios checked; display.open
    study instructions ─► per block: condition instructions ─► per pending trial:
        trial screen ─► run_trial ─► session.json replaced
    ─► TLX after the block (tlx-<block>.json) ─► break screen ─► … ─► done

Trial (`run_trial`), per control period::

    frame due (simulated frame_rate)?  poll the window (quit / pause), check the operator
                                       is connected (else pause); offer a frame
    frame offered?                     draw it if the slack before step t holds a typical
                                       frame (else try again at the next step)
    clock.wait_until(t)                real time: sleep off the slack; behind: run at once
    loop.step()                        sense → input → tasks → control → actuate → physics
                                       → recorder.record (samples.arrows, ≥ 1 flush/s)
    monitor.update                     events.jsonl; success when the logs are delivered
    time limit reached?                outcome "timeout"

and when it ends: ``trial_end`` event → samples.parquet → final trial.json → (``rerun``)
trial.rrd built from those files by `atvs_study.replay.build_recording` → session.json.

A frame is drawn only in the slack before a step is due, and only when a typical frame
(the median of the last few) fits in it; a view starved for a quarter of a second gets a
frame in any slack, but never while behind. When a frame overruns anyway (a slow machine,
other processes) the steps that follow run back to back without drawing until the
simulation is on time again; simulated control periods never change (``late_steps`` and
``max_lag`` in ``trial.json`` say how far the wall clock fell behind).

The operator, display, clock, arbiter and system are injected: `cli_run` wires the
participant window and the devices, dry runs and tests wire simulated operators, a
`NullDisplay` and an `AsFastClock`. With a `NullDisplay` nothing waits for a confirm.
``ATVS_RUN_HOOKS=module:function`` (tests, demos) makes ``atvs run`` take its operator,
display, clock, arbiter and questionnaire from ``function(protocol) -> RunHooks`` instead.
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import import_module
from pathlib import Path
from typing import Any

import numpy as np

from atvs_study.clock import AsFastClock, Clock, RealTimeClock
from atvs_study.command import Command
from atvs_study.data_layout import EVENTS_FILE, RERUN_FILE, SCHEMA, TRIAL_FILE
from atvs_study.display import Display, Hud, NullDisplay, mujoco_pair
from atvs_study.errors import UserError
from atvs_study.goal import TaskGoal
from atvs_study.loop import Arbiter, Loop, LoopConfig, StepRecord
from atvs_study.monitor import TrialMonitor
from atvs_study.operators.base import Operator
from atvs_study.protocol import Condition, Protocol, check_against_system, load_protocol
from atvs_study.questionnaire import Questionnaire, WindowTLX, check_scales, raw_tlx
from atvs_study.recording import EventLog, Recorder, json_number, write_json_atomic
from atvs_study.session import (
    PlannedTrial,
    SessionPlan,
    SessionStore,
    now_iso,
    plan_session,
    trial_header,
)
from sims.base import Observation, Scene, System

ArbiterFactory = Callable[[System, Condition, TaskGoal, int], Arbiter]
SystemFactory = Callable[[str], System]

HOOKS_ENV = "ATVS_RUN_HOOKS"  # "module:function" returning RunHooks (tests, demos)


@dataclass(frozen=True, kw_only=True)
class TrialContext:
    """What an operator factory may look at to make the operator of one trial."""

    protocol: Protocol
    plan: SessionPlan
    trial: PlannedTrial
    condition: Condition
    attempt: int
    system: System


OperatorFactory = Callable[[TrialContext], Operator]


@dataclass(frozen=True, kw_only=True)
class TrialResult:
    index: int
    attempt: int
    outcome: str  # success | timeout | failed | aborted
    duration: float  # simulated seconds
    steps: int
    samples: int
    dir: Path
    quit: bool = False  # the window was closed / the session quit during the trial


@dataclass(frozen=True, kw_only=True)
class SessionResult:
    path: Path
    complete: bool
    trials: tuple[TrialResult, ...]  # the attempts run by this call
    done: int  # planned trials with a final outcome, over all runs of the session
    planned: int
    stopped: str = ""  # why the session stopped early, if it did


@dataclass(frozen=True, kw_only=True)
class RunHooks:
    """Replacements for the window and devices in ``atvs run`` (``ATVS_RUN_HOOKS``)."""

    operator_factory: OperatorFactory
    display: Display | None = None
    clock: Clock | None = None
    arbiter_factory: ArbiterFactory | None = None
    system_factory: SystemFactory | None = None
    questionnaire: Questionnaire | None = None


def default_arbiter_factory(
    system: System, condition: Condition, goal: TaskGoal, seed: int
) -> Arbiter:
    """The registered shared-control mode of ``condition`` (`atvs_study.modes`)."""
    from atvs_study.modes import make_arbiter

    return make_arbiter(system, condition.mode, condition.param_dict(), goal=goal, seed=seed)


def loop_config(protocol: Protocol, system: System) -> LoopConfig:
    spec = system.spec
    control = protocol.rates.control or spec.control_rate
    physics = protocol.rates.physics or spec.physics_rate
    try:
        return LoopConfig(control_rate=control, physics_rate=physics)
    except ValueError as exc:
        raise UserError(
            f"{protocol.source}: rates",
            f"{exc} (the system's defaults are {spec.control_rate:g}/{spec.physics_rate:g} Hz)",
            "set rates.control and rates.physics so physics is a whole multiple of control",
        ) from None


def operator_label(operator: object) -> str:
    """``joystick``, ``keyboard``, ``simulated:<skill>`` … for ``trial.json``."""
    label = getattr(operator, "label", None)
    if isinstance(label, str) and label:
        return label
    description = getattr(operator, "description", None)
    if isinstance(description, str) and description:
        return description.split(" ")[0]
    return type(operator).__name__


# --- one trial --------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class _Screens:
    """Events for screens and the in-trial poll, and whether to wait for a person."""

    display: Display
    clock: Clock
    interactive: bool
    menu_events: Callable[[], list[str]] | None

    def events(self) -> list[str]:
        evs = self.display.poll()
        if self.menu_events is not None:
            evs = evs + self.menu_events()
        return evs

    def confirm(self, title: str, body: str) -> bool:
        """Show a screen; wait for confirm when a person is there. False: quit."""
        self.display.message(title, body)
        if not self.interactive:
            return True
        while True:
            evs = self.events()
            if "quit" in evs:
                return False
            if "confirm" in evs:
                return True
            self.clock.idle(0.02)


def run_trial(
    *,
    protocol: Protocol,
    store: SessionStore,
    trial: PlannedTrial,
    system: System,
    scenario: object | None,
    config: LoopConfig,
    operator_factory: OperatorFactory,
    arbiter_factory: ArbiterFactory,
    screens: _Screens,
    rerun: bool = False,
) -> TrialResult:
    """Run one attempt of ``trial`` and record it completely (module docstring).

    ``rerun``: also export the finished trial as ``trial.rrd`` (`export_rerun`); an
    attempt that ends by an exception is not exported.
    """
    condition = protocol.condition(trial.condition)
    tdir, attempt = store.begin_trial(trial)
    ctx = TrialContext(
        protocol=protocol,
        plan=store.plan,
        trial=trial,
        condition=condition,
        attempt=attempt,
        system=system,
    )
    # reset first: the operator takes the scene and its stick layout from the system, and
    # a machine left rocked or moved by the trial before must not leak into this one
    first = system.reset(scenario=scenario, seed=trial.seed)
    operator = operator_factory(ctx)
    arbiter = arbiter_factory(system, condition, protocol.task.goal, trial.seed)
    header = {
        **trial_header(store, trial),
        "attempt": attempt,
        "mode_params": condition.param_dict(),
        "mode_params_given": dict(condition.given),
        "operator": operator_label(operator),
        "control_rate": config.control_rate,
        "physics_rate": config.physics_rate,
        "time_limit": protocol.task.time_limit,
        "goal": {
            "source": protocol.task.goal.source,
            "target": protocol.task.goal.target,
            "logs": protocol.task.goal.logs,
        },
        "started": now_iso(),
    }
    write_json_atomic(tdir / TRIAL_FILE, {**header, "outcome": "running"})
    events = EventLog(tdir / EVENTS_FILE)
    recorder = Recorder(
        tdir,
        joints=system.spec.joint_names,
        n_logs=int(first.log_pos.shape[0]),
        rows_per_flush=max(1, round(config.control_rate)),
        metadata={
            "study": store.plan.study,
            "participant": store.plan.participant,
            "session": store.plan.session,
            "trial": str(trial.index),
            "attempt": str(attempt),
            "system": system.spec.name,
            "condition": condition.id,
        },
    )
    loop = Loop(system, operator, arbiter, config=config, recorder=recorder)
    scene = system.scene()
    monitor = TrialMonitor(
        spec=system.spec,
        scene=scene,
        task=protocol.task,
        period=config.period,
        events=events,
        first=first,
    )
    stats = _Stats()
    outcome, reason, quit_session = "aborted", "", False
    try:
        events.write(first.t, "trial_start", condition.id)
        outcome, quit_session = _steps(
            protocol, trial, condition, system, first, loop, monitor, events, screens, stats
        )
        if quit_session:
            reason = "quit during the trial"
            events.write(first.t + loop.index * config.period, "abort", reason)
    except BaseException as exc:
        outcome, reason = "aborted", f"{type(exc).__name__}: {exc}"
        events.write(first.t + loop.index * config.period, "abort", reason)
        _finish(tdir, header, recorder, events, loop, monitor, stats, outcome, reason, first.t)
        store.finish_trial(trial, outcome)
        raise
    finally:
        stop = getattr(operator, "stop_feedback", None)
        if callable(stop):
            stop()
    rows = _finish(tdir, header, recorder, events, loop, monitor, stats, outcome, reason, first.t)
    if rerun:
        export_rerun(tdir, scene)
    store.finish_trial(trial, outcome)
    return TrialResult(
        index=trial.index,
        attempt=attempt,
        outcome=outcome,
        duration=round(loop.index * config.period, 9),
        steps=loop.index,
        samples=rows,
        dir=tdir,
        quit=quit_session,
    )


class _Stats:
    """Wall-clock facts of one trial (how well real time was kept), for trial.json."""

    def __init__(self) -> None:
        self.late_steps = 0
        self.max_lag = 0.0
        self.frames = 0
        self.skipped_frames = 0
        self.pauses = 0


def _steps(
    protocol: Protocol,
    trial: PlannedTrial,
    condition: Condition,
    system: System,
    first: Observation,
    loop: Loop,
    monitor: TrialMonitor,
    events: EventLog,
    screens: _Screens,
    stats: _Stats,
) -> tuple[str, bool]:
    """The control periods of one trial; returns (outcome, quit)."""
    display, clock = screens.display, screens.clock
    period = loop.config.period
    t0 = first.t
    n_max = max(1, round(protocol.task.time_limit * loop.config.control_rate))
    frame_dt = 1.0 / protocol.rates.frame
    spec = system.spec
    kind = "practice" if trial.practice else "trial"
    count = protocol.design.practice_trials if trial.practice else protocol.design.measured_trials
    label = f"block {trial.block}/{len(protocol.conditions)} · {kind} {trial.repetition}/{count}"
    limits = tuple(float(j.speed_limit) for j in spec.joints)
    last_obs, last_cmd = first, Command.direct(np.zeros(len(spec.joints)))
    next_frame = t0
    operator = loop.operator

    def hud(t: float, notice: str = "") -> Hud:
        return Hud(
            condition=condition.label,
            mode=condition.mode,
            trial_label=label,
            clock=t - t0,
            time_limit=protocol.task.time_limit,
            joint_names=spec.joint_names,
            notice=notice,
            joint_speed_limits=limits,
        )

    def hold(t: float, reason: str, until: Callable[[list[str]], bool]) -> bool:
        """Pause the trial (simulation frozen) until ``until(events)``; False: quit."""
        stats.pauses += 1
        events.write(t, "pause", reason)
        display.frame(last_obs, last_cmd, hud(t, reason))
        while True:
            evs = screens.events()  # window keys and, with a joystick, its buttons
            if "quit" in evs:
                return False
            if until(evs):
                break
            clock.idle(0.05)
        events.write(t, "unpause", reason)
        clock.rebase(t)  # paused wall time is not caught up afterwards
        return True

    # Pacing (module doc): frames go in the slack before a step is due. A frame that is
    # offered is drawn at the first step with enough slack for a typical frame (the median
    # of the last few); only a view starved for STARVED_S is drawn with less, and never
    # while behind. The first frame is drawn before the clock starts (it fills the text
    # and background caches); a real-time trial runs with the garbage collector's old
    # objects frozen, so a full collection does not stall a control period.
    pacing = _Pacing(clock)
    realtime = not isinstance(clock, AsFastClock)
    if realtime:
        gc.collect()
        gc.freeze()
    try:
        pacing.draw(display, t0, last_obs, last_cmd, hud(t0))
        stats.frames += 1
        clock.start(t0)
        next_frame, offered = t0 + frame_dt, False
        while True:
            t = t0 + loop.index * period
            if t >= next_frame - 1e-9:
                next_frame = max(next_frame + frame_dt, t + 0.5 * frame_dt)
                evs = display.poll()
                if "quit" in evs:
                    return "aborted", True
                if "pause" in evs and not hold(
                    t,
                    "paused — press pause or confirm to continue",
                    lambda e: "pause" in e or "confirm" in e,
                ):
                    return "aborted", True
                if not getattr(operator, "connected", True) and not hold(
                    t,
                    "joystick unplugged — trial paused",
                    lambda e: bool(getattr(operator, "connected", True)),
                ):
                    return "aborted", True
                if offered:  # the last offered frame found no slack before this one
                    stats.skipped_frames += 1
                offered = True
            if offered and pacing.fits(t):
                pacing.draw(display, t, last_obs, last_cmd, hud(t))
                stats.frames += 1
                offered = False
            clock.wait_until(t)
            lag = clock.lag(t)
            if lag > period:
                stats.late_steps += 1
                stats.max_lag = max(stats.max_lag, lag)
            rec: StepRecord = loop.step()
            last_obs, last_cmd = rec.obs, rec.cmd
            monitor.update(rec)
            if monitor.success:
                return "success", False
            if loop.index >= n_max:
                return "timeout", False
    finally:
        if realtime:
            gc.unfreeze()


class _Pacing:
    """When a frame fits before the next control step (see `_steps`)."""

    STARVED_S = 0.25  # simulated seconds without a frame before one is drawn regardless
    KEEP = 5  # frame durations remembered

    def __init__(self, clock: Clock) -> None:
        self.clock = clock
        self.durations: list[float] = []
        self.last_t = -math.inf

    def fits(self, t: float) -> bool:
        """Step ``t`` is not due yet and the slack holds a typical frame (or the view has
        waited ``STARVED_S``)."""
        slack = -self.clock.lag(t)
        if slack < 0:
            return False
        need = sorted(self.durations)[len(self.durations) // 2] if self.durations else 0.0
        return slack >= need or t - self.last_t >= self.STARVED_S

    def draw(self, display: Display, t: float, obs: Observation, cmd: Command, hud: Hud) -> None:
        before = self.clock.lag(t)
        display.frame(obs, cmd, hud)
        self.durations = [*self.durations[1 - self.KEEP :], self.clock.lag(t) - before]
        self.last_t = t


def _finish(
    tdir: Path,
    header: Mapping[str, Any],
    recorder: Recorder,
    events: EventLog,
    loop: Loop,
    monitor: TrialMonitor,
    stats: _Stats,
    outcome: str,
    reason: str,
    t0: float,
) -> int:
    """trial_end event → samples.parquet → final trial.json (in that order, see session)."""
    duration = round(loop.index * loop.config.period, 9)
    monitor.finish()
    events.write(t0 + duration, "trial_end", outcome)
    events.close()
    rows = recorder.close()
    counts = monitor.counts()
    phases = loop.phase_seconds()
    info = {
        **header,
        "schema": SCHEMA,
        "outcome": outcome,
        "duration": duration,
        "steps": loop.index,
        "samples": rows,
        "ended": now_iso(),
        "metrics": {
            "completion_time": json_number(counts.completion_time),
            "logs_delivered": counts.logs_delivered,
            "grasps": counts.grasps,
            "releases": counts.releases,
            "collisions": counts.collisions,
            "collision_impulse": counts.collision_impulse,
            "limit_hits": counts.limit_hits,
        },
        "timing": {
            "late_steps": stats.late_steps,
            "max_lag": stats.max_lag,
            "frames": stats.frames,
            "skipped_frames": stats.skipped_frames,
            "pauses": stats.pauses,
            "phase_seconds": phases,
        },
    }
    if reason:
        info["abort_reason"] = reason
    write_json_atomic(tdir / TRIAL_FILE, info)
    return rows


def export_rerun(tdir: Path, scene: Scene | None = None) -> Path | None:
    """Write ``tdir/trial.rrd`` from the trial's finished files; None if it could not.

    Runs after the final ``trial.json`` and before the manifest: the recorded data are
    already safe, so a failed export only costs the recording (one line on stderr; rebuild
    it with ``atvs replay TRIAL --save TRIAL/trial.rrd``). The file is written under a
    temporary name and renamed, so a crash never leaves a torn ``trial.rrd`` (``--resume``
    removes the temporary). rerun is imported here, inside `atvs_study.replay`, only.
    """
    target = tdir / RERUN_FILE
    tmp = tdir / f".{RERUN_FILE}.{os.getpid()}.tmp"
    try:
        from atvs_study.replay import build_recording

        build_recording(tdir, save=tmp, scene=scene)
        os.replace(tmp, target)
    except Exception as exc:  # the trial's data are complete; the recording is extra
        tmp.unlink(missing_ok=True)
        print(
            f"atvs: {target} not written ({type(exc).__name__}: {exc}); "
            f"rebuild it with: atvs replay {tdir} --save {target}",
            file=sys.stderr,
        )
        return None
    return target


# --- a session --------------------------------------------------------------------------------


def run_session(
    protocol: Protocol,
    participant: str,
    *,
    out: str | Path = "participants",
    session: str = "s1",
    resume: bool = False,
    operator_factory: OperatorFactory,
    display: Display | None = None,
    clock: Clock | None = None,
    arbiter_factory: ArbiterFactory | None = None,
    system_factory: SystemFactory | None = None,
    questionnaire: Questionnaire | None = None,
    menu_events: Callable[[], list[str]] | None = None,
    interactive: bool | None = None,
    on_open: Callable[[], bool] | None = None,
    rerun: bool = True,
) -> SessionResult:
    """Run (or ``resume``) one participant's session; see the module docstring.

    ``display`` defaults to a `NullDisplay`, ``clock`` to an `AsFastClock`. With
    ``interactive`` (default: a real display) screens wait for confirm and the TLX is
    asked in the window unless ``questionnaire`` is given; without, the TLX is asked only
    from ``questionnaire`` (skipped when None). ``on_open`` runs once after the window
    opens (the stick check); returning False stops the session before any trial.
    ``rerun`` (default True, as for participants) writes each finished trial's
    ``trial.rrd``; dry runs turn it off unless asked (``atvs dry-run --rerun``).
    """
    display = display or NullDisplay()
    clock = clock or AsFastClock()
    if interactive is None:
        interactive = not isinstance(display, NullDisplay)
    plan = plan_session(protocol, participant, session)
    SessionStore.preflight(protocol, participant, session, out, resume)
    system = (system_factory or _make_system)(protocol.system)
    scenarios = check_against_system(protocol, system)
    config = loop_config(protocol, system)
    if resume:
        store = SessionStore.resume(protocol, participant, session, out)
    else:
        store = SessionStore.create(protocol, plan, out)
    screens = _Screens(
        display=display, clock=clock, interactive=interactive, menu_events=menu_events
    )
    if questionnaire is None and interactive:
        questionnaire = WindowTLX(display, screens.events, clock.idle)
    results: list[TrialResult] = []

    def stopped(reason: str) -> SessionResult:
        store.stop(reason)
        return _result(store, results, reason)

    display.open(system.scene(), system.spec.name)
    try:
        if on_open is not None and not on_open():
            return stopped("stopped at the stick check")
        title = protocol.study.title
        intro = protocol.study.instructions or "Press confirm to begin."
        if resume and store.pending():
            intro = "Welcome back — the session continues where it stopped.\n\n" + intro
        if store.pending() and not screens.confirm(title, intro):
            return stopped("quit at the instructions")
        n_blocks = store.plan.n_blocks
        for b in range(1, n_blocks + 1):
            block = store.plan.block(b)
            condition = protocol.condition(block[0].condition)
            pending = [t for t in block if not store.is_complete(t)]
            if pending and not screens.confirm(
                f"Block {b} of {n_blocks}: {condition.label}",
                (condition.instructions or "") + "\n\nPress confirm when you are ready.",
            ):
                return stopped("quit at the block instructions")
            for trial in pending:
                kind = "Practice trial" if trial.practice else "Trial"
                count = sum(1 for t in block if t.practice == trial.practice)
                if not screens.confirm(
                    f"{kind} {trial.repetition} of {count}", "Press confirm to start."
                ):
                    return stopped("quit between trials")
                result = run_trial(
                    protocol=protocol,
                    store=store,
                    trial=trial,
                    system=system,
                    scenario=scenarios[trial.scenario],
                    config=config,
                    operator_factory=operator_factory,
                    arbiter_factory=arbiter_factory or default_arbiter_factory,
                    screens=screens,
                    rerun=rerun,
                )
                results.append(result)
                if result.quit:
                    return stopped(f"quit during trial {trial.index}")
            block_done = all(store.is_complete(t) for t in block)
            if (
                block_done
                and "tlx" in protocol.questionnaires.after_block
                and questionnaire is not None
                and not store.tlx_path(b).exists()
            ):
                answer = questionnaire.ask(block=b, condition=condition.id)
                if answer is None:
                    return stopped(f"quit at the questionnaire after block {b}")
                scales = check_scales(answer)
                store.write_tlx(b, condition.id, scales, raw_tlx(scales))
            if (
                pending
                and b < n_blocks
                and not screens.confirm(
                    "Break", f"Block {b} is done. Rest a moment, then press confirm."
                )
            ):
                return stopped(f"quit after block {b}")
        display.message("Thank you", "The session is complete.")
    except BaseException as exc:  # Ctrl-C or a bug: the manifest says the session stopped
        store.stop(f"{type(exc).__name__}: {exc}")
        raise
    finally:
        display.close()
    return _result(store, results, "")


def _result(store: SessionStore, results: list[TrialResult], stopped: str) -> SessionResult:
    planned = len(store.plan.trials)
    return SessionResult(
        path=store.path,
        complete=store.complete,
        trials=tuple(results),
        done=planned - len(store.pending()),
        planned=planned,
        stopped=stopped,
    )


def _make_system(name: str) -> System:
    import sims

    return sims.make(name)


# --- atvs run ---------------------------------------------------------------------------------


def _hooks_from_env(protocol: Protocol) -> RunHooks | None:
    target = os.environ.get(HOOKS_ENV)
    if not target:
        return None
    module, _, attr = target.partition(":")
    try:
        hooks = getattr(import_module(module), attr)(protocol)
    except (ImportError, AttributeError) as exc:
        raise UserError(
            HOOKS_ENV,
            f"{target!r} cannot be loaded ({exc})",
            "set it to module:function returning RunHooks, or unset it",
        ) from None
    if not isinstance(hooks, RunHooks):
        raise UserError(HOOKS_ENV, f"{target!r} did not return RunHooks", "fix the hook")
    return hooks


def cli_run(args: argparse.Namespace) -> int:
    """``atvs run PROTOCOL --participant ID [--session S] [--out DIR] [--resume]``."""
    protocol = load_protocol(args.protocol)
    # Everything a person can get wrong is refused before a window or device opens.
    plan_session(protocol, args.participant, args.session)
    SessionStore.preflight(protocol, args.participant, args.session, args.out, args.resume)
    hooks = _hooks_from_env(protocol)
    if hooks is not None:
        result = run_session(
            protocol,
            args.participant,
            out=args.out,
            session=args.session,
            resume=args.resume,
            operator_factory=hooks.operator_factory,
            display=hooks.display,
            clock=hooks.clock,
            arbiter_factory=hooks.arbiter_factory,
            system_factory=hooks.system_factory,
            questionnaire=hooks.questionnaire,
        )
    else:
        result = _run_with_devices(protocol, args)
    if result.complete:
        print(f"atvs run: session complete — {result.path} ({result.planned} trials)")
        return 0
    print(
        f"atvs run: session stopped ({result.stopped}); {result.done} of {result.planned} "
        f"trials done in {result.path}. "
        f"Continue with: atvs run {args.protocol} --participant {args.participant} "
        f"--session {args.session} --out {args.out} --resume",
        file=sys.stderr,
    )
    return 1


def _run_with_devices(protocol: Protocol, args: argparse.Namespace) -> SessionResult:
    """The participant path: pygame window, joystick or keyboard, real time."""
    try:
        from atvs_study.operators.devices import open_operator
        from atvs_study.ui.window import PygameDisplay
    except ImportError as exc:
        raise UserError(
            "atvs run",
            f"the participant window cannot be loaded ({exc})",
            "install the window (atvs_study.ui.window, pygame) or use `atvs dry-run`",
        ) from None
    system = _make_system(protocol.system)
    pair = mujoco_pair(system)  # the 3D view of a MuJoCo system
    display = PygameDisplay(mujoco=pair)
    import pygame

    pygame.init()  # the keyboard operator looks key codes up before the window opens
    operator = open_operator(protocol.input.mapping, where=str(protocol.source))
    display.stick_kinds = tuple(getattr(operator, "feedback_kinds", ()))
    menu = getattr(operator, "menu_events", None)
    clock = RealTimeClock()

    def stick_check() -> bool:
        if not protocol.input.calibrate or not hasattr(operator, "raw_axes"):
            return True
        from atvs_study.operators.joystick import check_calibration

        screens = _Screens(display=display, clock=clock, interactive=True, menu_events=menu)
        while True:
            result = check_calibration(operator, display)  # type: ignore[arg-type]
            if result.ok:
                return True
            if not screens.confirm("Stick check", result.summary() + "\n\nConfirm: try again."):
                return False

    try:
        return run_session(
            protocol,
            args.participant,
            out=args.out,
            session=args.session,
            resume=args.resume,
            operator_factory=lambda ctx: operator,
            display=display,
            clock=clock,
            system_factory=lambda name: system,
            menu_events=menu,
            interactive=True,
            on_open=stick_check,
        )
    finally:
        disconnect = getattr(operator, "disconnect", None)
        if callable(disconnect):
            disconnect()
