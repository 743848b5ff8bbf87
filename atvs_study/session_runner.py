"""A participant's whole session, trial after trial (`run_session`).

::

    protocol ──group_protocol──► the participant's group of [design.between], if any
             ──plan_session──► SessionPlan (order, trials, seeds)
    system = collaborators.system_factory(protocol.system, **options); regions and
    scenarios checked, and every planned (scenario, seed) placed once (`check_placement`)
    collaborators.streams (the [streams] LSL outlets, open until the session ends)
    SessionStore.create / .resume (recovers an interrupted attempt as aborted; a damaged
    one is printed as a note on stderr and runs again); display.open
    study instructions ─► per block: condition instructions ─► per pending trial:
        trial screen ─► run_trial (`atvs_study.trial_runner`) ─► session.json replaced
    ─► TLX after the block (tlx-<block>.json) ─► break screen ─► … ─► done

with the protocol's other questionnaires (`atvs_study.answers`, ``questionnaires.jsonl``)
before the study instructions (``before_session``), after each block's TLX
(``after_block``) and before the closing screen (``after_session``); each is asked once,
so a resumed session asks only what is still unanswered.

Who operates, the window, the clock, the mode, the simulator and where the data go are
the `SessionCollaborators` (`atvs_study.run_context`): `atvs_study.cli_run` wires the
participant window and the devices, dry runs and tests wire simulated or scripted
operators, a `NullDisplay` and an `AsFastClock`. With a `NullDisplay` nothing waits for
a confirm.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from pathlib import Path

from atvs_study.answers import AnswerStore, Respondent, WindowRespondent
from atvs_study.controls_legend import controls_legend
from atvs_study.protocol import Protocol, check_against_system
from atvs_study.protocol.system_checks import check_placement
from atvs_study.questionnaire import Questionnaire, WindowTLX, check_scales, raw_tlx
from atvs_study.run_context import SessionCollaborators, StreamsRequest
from atvs_study.screens import Screens
from atvs_study.session import SessionStore, session_system_options
from atvs_study.session_plan import PlannedTrial, group_protocol, plan_session
from atvs_study.trial_runner import SessionRun, TrialResult, loop_config, run_trial
from sims import jit


@dataclass(frozen=True, kw_only=True)
class SessionResult:
    path: Path
    complete: bool
    trials: tuple[TrialResult, ...]  # the attempts run by this call
    done: int  # planned trials with a final outcome, over all runs of the session
    planned: int
    stopped: str = ""  # why the session stopped early, if it did
    notes: tuple[str, ...] = ()  # damaged trials --resume found and settled, one line each


class StopSignal(KeyboardInterrupt):
    """A signal that stops the session like Ctrl-C (`atvs_study.cli_run` raises it on
    SIGTERM and SIGHUP); ``name`` is the signal's, e.g. ``"SIGTERM"``."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.name = name


class SessionInterrupted(KeyboardInterrupt):
    """Ctrl-C or a `StopSignal` stopped the session; ``result`` says where it stopped
    (the manifest already says so: ``status`` stopped, the run's ``stopped_because``)."""

    def __init__(self, result: SessionResult, signal_name: str) -> None:
        super().__init__(result.stopped)
        self.result, self.signal_name = result, signal_name

    def __reduce__(self) -> tuple[type[KeyboardInterrupt], tuple[str]]:
        # from a dry run's worker process it reaches the parent as the Ctrl-C it is
        return (KeyboardInterrupt, (self.result.stopped,))


def _interrupted_because(exc: KeyboardInterrupt) -> tuple[str, str]:
    """(reason for the manifest, signal name) of a Ctrl-C or a `StopSignal`."""
    if isinstance(exc, StopSignal):
        return f"stopped by {exc.name}", exc.name
    return "interrupted (Ctrl-C)", "SIGINT"


class _Stopped(Exception):
    """The session stops early for ``reason`` (the participant quit at a screen)."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def run_session(
    protocol: Protocol,
    participant: str,
    collaborators: SessionCollaborators,
    *,
    out: str | Path = "participants",
    session: str = "s1",
    resume: bool = False,
) -> SessionResult:
    """Run (or ``resume``) one participant's session; see the module docstring."""
    kit = collaborators
    protocol = group_protocol(protocol, participant)  # their group's conditions, if any
    plan = plan_session(protocol, participant, session)
    path = SessionStore.preflight(protocol, participant, session, out, resume)
    # A resumed session goes on with the machine its trials were recorded on (a session
    # from before the options existed ran the direct motors, whatever the default is now).
    options = protocol.system_options.make_kwargs()
    if resume:
        options = session_system_options(path) or options
    system = kit.system_factory(protocol.system, **options)
    scenarios = check_against_system(protocol, system)
    check_placement(protocol, system, scenarios, ((t.scenario, t.seed) for t in plan.trials))
    config = loop_config(protocol, system)
    # The kernels (the loop's PID bank, the modes') compile or load before anything is
    # recorded: a Ctrl-C that came while numba compiles would be lost in its C callbacks.
    jit.load()
    # The live outlets ([streams]) open before anything is recorded: a liblsl that
    # cannot load stops the session here, in one line.
    request = StreamsRequest(protocol=protocol, plan=plan, system=system, resume=resume)
    streams = kit.streams(request)
    kit = dataclasses.replace(kit, sinks=streams.sinks(kit.sinks))
    try:
        if resume:
            store = SessionStore.resume(protocol, participant, session, out)
        else:
            store = SessionStore.create(protocol, plan, out)
    except BaseException:
        streams.close()
        raise
    for note in store.notes:  # before the window opens, so the person at the desk sees it
        print(f"atvs: {note}", file=sys.stderr)
    interactive = kit.waits_for_people
    screens = Screens(
        display=kit.display,
        clock=kit.clock,
        interactive=interactive,
        menu_events=kit.menu_events,
        on_note=lambda text: store.add_note(text, trial=None, attempt=None, t=None),
    )
    questionnaire = kit.questionnaire
    if questionnaire is None and interactive:
        questionnaire = WindowTLX(kit.display, screens.events, kit.clock.idle)
    respondent = kit.respondent
    if respondent is None and interactive:
        respondent = WindowRespondent(kit.display, screens.events, kit.clock.idle)
    run = SessionRun(
        protocol=protocol,
        store=store,
        system=system,
        scenarios=scenarios,
        config=config,
        collaborators=kit,
        screens=screens,
        streams=streams,
    )
    results: list[TrialResult] = []
    kit.display.open(system.scene(), system.spec.name)
    try:
        streams.mark("session_resume" if resume else "session_start", plan.participant,
                     session=plan.session, run=store.manifest.get("runs", 1))  # fmt: skip
        asked = _Asker(run, respondent)
        asked.consent()
        if kit.on_open is not None and not kit.on_open():
            raise _Stopped("stopped at the stick check")
        asked.ask("before_session", 0, "")
        _blocks(run, resume, questionnaire, asked, results)
        if store.complete:
            asked.ask("after_session", 0, "")
        kit.display.message("Thank you", "The session is complete.")
    except _Stopped as stop:
        store.stop(stop.reason)
        return _result(store, results, stop.reason)
    except SessionInterrupted:
        raise
    except KeyboardInterrupt as exc:  # Ctrl-C or a stop signal: said once, with the resume
        reason, name = _interrupted_because(exc)
        store.stop(reason)
        raise SessionInterrupted(_result(store, results, reason), name) from None
    except BaseException as exc:  # a bug: the manifest says the session stopped
        store.stop(f"{type(exc).__name__}: {exc}")
        raise
    finally:
        streams.mark("session_end", "complete" if store.complete else "stopped")
        streams.close()
        kit.display.close()
    return _result(store, results, "")


class _Asker:
    """The protocol's instruments (but the TLX) at one placement, each asked once."""

    def __init__(self, run: SessionRun, respondent: Respondent | None) -> None:
        self.run, self.respondent = run, respondent
        self.answers = AnswerStore(run.store.path)
        self.modes = tuple(dict.fromkeys(c.mode for c in run.protocol.conditions))

    def consent(self) -> None:
        """The protocol's consent screen first; a decline stops the session there, with
        only the decline recorded, and a resumed declined session stays stopped."""
        from atvs_study.questionnaires import AGREE, CONSENT, consent_form
        from atvs_study.session import now_iso

        text = self.run.protocol.study.consent
        if not text or self.respondent is None:
            return
        given = self.answers.record("consent", 0, CONSENT)
        if given is None:
            form = consent_form(text)
            self.run.streams.mark("questionnaire_start", "consent", placement="consent")
            answer = self.respondent.answer(form, placement="consent", block=0, condition="")
            self.run.streams.mark("questionnaire_end", "consent", placement="consent")
            if answer is None:
                raise _Stopped("quit at the consent screen")
            self.answers.write(form, answer, placement="consent", block=0, condition="",
                               answered=now_iso())  # fmt: skip
            given = self.answers.record("consent", 0, CONSENT)
        if given is None or given["answers"].get(CONSENT) != AGREE:
            raise _Stopped("declined consent")

    def ask(self, placement: str, block: int, condition: str) -> None:
        from atvs_study.questionnaires import find_instrument
        from atvs_study.session import now_iso

        q = self.run.protocol.questionnaires
        names = [n for n in dict(q.placements())[placement] if n != "tlx"]
        if self.respondent is None or not names:
            return
        done = self.answers.answered()
        for name in names:
            if (placement, block, name) in done:
                continue
            instrument = find_instrument(name, q.own).with_modes(self.modes)
            mark = self.run.streams.mark
            mark("questionnaire_start", name, placement=placement, block=block)
            answer = self.respondent.answer(
                instrument, placement=placement, block=block, condition=condition
            )
            mark("questionnaire_end", name, placement=placement, block=block)
            if answer is None:
                where = f"after block {block}" if block else placement.replace("_", " ")
                raise _Stopped(f"quit at the {name} questionnaire {where}")
            self.answers.write(
                instrument, answer, placement=placement, block=block, condition=condition,
                answered=now_iso(),
            )  # fmt: skip


def _blocks(
    run: SessionRun,
    resume: bool,
    questionnaire: Questionnaire | None,
    asked: _Asker,
    results: list[TrialResult],
) -> None:
    """The instructions, then every block's pending trials; `_Stopped` on a quit."""
    protocol, store, screens = run.protocol, run.store, run.screens
    title = protocol.study.title
    intro = protocol.study.instructions or "Press confirm to begin."
    if resume and store.pending():
        intro = "Welcome back — the session continues where it stopped.\n\n" + intro
    if store.pending() and not screens.confirm(title, intro):
        raise _Stopped("quit at the instructions")
    n_blocks = store.plan.n_blocks
    for b in range(1, n_blocks + 1):
        block = store.plan.block(b)
        condition = protocol.condition(block[0].condition)
        pending = [t for t in block if not store.is_complete(t)]
        legend = controls_legend(
            run.system,
            condition.mode,
            condition.param_dict(),
            run.collaborators.channel_names,
            run.system.read().q,
        )
        controls = "Your controls:\n" + "\n".join(legend.lines())
        if pending and not screens.confirm(
            f"Block {b} of {n_blocks}: {condition.label}",
            (condition.instructions + "\n\n" if condition.instructions else "")
            + controls
            + "\n\nPress confirm when you are ready.",
        ):
            raise _Stopped("quit at the block instructions")
        if pending:
            run.streams.mark("block_start", condition.mode, block=b, condition=condition.id,
                             mode=condition.mode)  # fmt: skip
        for trial in pending:
            _one_trial(run, block, trial, results)
        _after_block(run, b, block, questionnaire)
        if all(run.store.is_complete(t) for t in block):
            asked.ask("after_block", b, condition.id)
        if (
            pending
            and b < n_blocks
            and not screens.confirm(
                "Break", f"Block {b} is done. Rest a moment, then press confirm."
            )
        ):
            raise _Stopped(f"quit after block {b}")


def _one_trial(
    run: SessionRun,
    block: tuple[PlannedTrial, ...],
    trial: PlannedTrial,
    results: list[TrialResult],
) -> None:
    """One planned trial: its screen, then attempts until one is not redone (F5 runs the
    same planned trial, same seed, again; the aborted attempt moves to attempt-<k>/)."""
    kind = "Practice trial" if trial.practice else "Trial"
    count = sum(1 for t in block if t.practice == trial.practice)
    again = ""
    while True:
        title = f"{kind} {trial.repetition} of {count}{again}"
        if not run.screens.confirm(title, "Press confirm to start."):
            raise _Stopped("quit between trials")
        result = run_trial(run, trial)
        results.append(result)
        if result.quit:
            raise _Stopped(f"quit during trial {trial.index}")
        if not result.redo:
            return
        again = " (again)"


def _after_block(
    run: SessionRun, b: int, block: tuple[PlannedTrial, ...], questionnaire: Questionnaire | None
) -> None:
    """The TLX after a finished block, once (an answer given before a crash is kept)."""
    store = run.store
    condition = run.protocol.condition(block[0].condition)
    if (
        all(store.is_complete(t) for t in block)
        and "tlx" in run.protocol.questionnaires.after_block
        and questionnaire is not None
        and not store.tlx_path(b).exists()
    ):
        mark = run.streams.mark
        mark("questionnaire_start", "tlx", placement="after_block", block=b)
        answer = questionnaire.ask(block=b, condition=condition.id)
        mark("questionnaire_end", "tlx", placement="after_block", block=b)
        if answer is None:
            raise _Stopped(f"quit at the questionnaire after block {b}")
        scales = check_scales(answer)
        store.write_tlx(b, condition.id, scales, raw_tlx(scales))


def _result(store: SessionStore, results: list[TrialResult], stopped: str) -> SessionResult:
    planned = len(store.plan.trials)
    return SessionResult(
        path=store.path,
        complete=store.complete,
        trials=tuple(results),
        done=planned - len(store.pending()),
        planned=planned,
        stopped=stopped,
        notes=tuple(store.notes),
    )
