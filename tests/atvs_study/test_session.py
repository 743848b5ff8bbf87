"""Session planning, the manifest on disk, refusing to overwrite, attempts and recovery."""

import json
import os
from pathlib import Path

import pytest

from atvs_study.counterbalance import williams
from atvs_study.data_layout import SAMPLES_PARQUET, SAMPLES_STREAM, session_dir
from atvs_study.errors import UserError
from atvs_study.protocol import load_protocol
from atvs_study.recording import EventLog, Recorder, write_json_atomic
from atvs_study.session import SessionStore
from atvs_study.session_plan import plan_session, session_seed
from tests.atvs_study import runner_fakes
from tests.atvs_study.test_protocol import BASE
from tests.atvs_study.test_recording import JOINTS, N_LOGS, make_steps

runner_fakes.register()


@pytest.fixture
def protocol(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(BASE)
    return load_protocol(path)


def test_plan_is_deterministic_and_complete(protocol):
    plan = plan_session(protocol, "P02")
    assert plan == plan_session(protocol, "P02")
    assert len(plan.trials) == 3 * (1 + 2)
    assert [t.index for t in plan.trials] == list(range(1, 10))
    assert [t.dir for t in plan.trials][:2] == ["trial-001", "trial-002"]
    row = williams(3)[1]  # P02 takes row 2 of the square
    assert plan.condition_order == tuple(protocol.design.order[i] for i in row)
    for b, cid in enumerate(plan.condition_order, start=1):
        block = plan.block(b)
        assert [t.condition for t in block] == [cid] * 3
        assert [(t.practice, t.repetition) for t in block] == [(True, 1), (False, 1), (False, 2)]
        assert {t.order_position for t in block} == {b}
        assert block[0].mode == protocol.condition(cid).mode
    assert len({t.seed for t in plan.trials}) == 9
    assert plan.seed == session_seed(7, "P02", "s1")


def test_participants_get_their_own_orders_and_seeds(protocol):
    plans = [plan_session(protocol, f"P{k:02d}") for k in range(1, 7)]
    assert [p.condition_order for p in plans] == [
        tuple(protocol.design.order[i] for i in row) for row in williams(3)
    ]
    assert len({p.trials[0].seed for p in plans}) == 6
    assert plan_session(protocol, "P01", "s2").trials[0].seed != plans[0].trials[0].seed


def test_fixed_seeds_apply_to_measured_trials(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(BASE.replace("measured_trials = 2", "measured_trials = 2\nseeds = [11, 12]"))
    plan = plan_session(load_protocol(path), "P01")
    measured = [t for t in plan.trials if not t.practice]
    assert [t.seed for t in measured] == [11, 12] * 3


def test_random_and_fixed_counterbalancing(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(BASE.replace("practice_trials = 1", 'counterbalance = "random"'))
    p = load_protocol(path)
    orders = {plan_session(p, f"X{k}").condition_order for k in range(12)}
    assert len(orders) > 1 and all(sorted(o) == sorted(p.design.order) for o in orders)
    assert plan_session(p, "Alice").condition_order == plan_session(p, "Alice").condition_order
    path.write_text(
        BASE.replace(
            "practice_trials = 1",
            'counterbalance = "fixed"\norder = ["guide", "manual", "traj"]',
        )
    )
    fixed = load_protocol(path)
    assert plan_session(fixed, "Bob").condition_order == ("guide", "manual", "traj")


def test_create_writes_manifest_and_protocol_copy_and_never_overwrites(tmp_path, protocol):
    out = tmp_path / "data"
    store = SessionStore.create(protocol, plan_session(protocol, "P01"), out)
    assert store.path == out / "shuttle-study" / "P01" / "s1"
    manifest = json.loads((store.path / "session.json").read_text())
    assert manifest["schema"] == 1 and manifest["protocol_sha256"] == protocol.sha256
    assert manifest["done"] == {} and len(manifest["trials"]) == 9
    assert set(manifest["versions"]) >= {
        "atvs_study",
        "numpy",
        "mujoco",
        "pymunk",
        "pygame",
        "pandas",
        "pyarrow",
    }
    assert (store.path / "protocol.toml").read_bytes() == protocol.raw
    before = (store.path / "session.json").read_bytes()
    with pytest.raises(UserError, match=r"already exists.*never overwritten") as info:
        SessionStore.create(protocol, plan_session(protocol, "P01"), out)
    assert "--resume" in info.value.fix
    assert (store.path / "session.json").read_bytes() == before


def test_a_kill_while_creating_leaves_no_half_made_session(tmp_path, protocol, monkeypatch):
    # Found by the killed-dry-run test: a worker killed between making the session folder
    # and writing its manifest left a folder that a new run refused ("already exists")
    # and --resume refused too ("no session to resume").
    from analysis.load import find_sessions

    out = tmp_path / "data"
    plan = plan_session(protocol, "P01")
    final = out / "shuttle-study" / "P01" / "s1"
    for point in ("save", "rename"):  # dies writing the manifest, or just after it

        def killed(*args, **kwargs):
            raise KeyboardInterrupt

        with monkeypatch.context() as m:
            if point == "save":
                m.setattr(SessionStore, "save", killed)
            else:
                m.setattr(os, "rename", killed)
            with pytest.raises(KeyboardInterrupt):
                SessionStore.create(protocol, plan, out)
        assert not final.exists()
        assert find_sessions(out) == []  # a hidden leftover with a manifest is no session
    store = SessionStore.create(protocol, plan, out)  # a new run simply starts it
    assert store.path == final and (final / "session.json").is_file()
    assert find_sessions(out) == [final]


def test_user_errors_cross_process_boundaries_intact():
    # a dry-run worker's error reaches the parent pickled; it must arrive as the same line
    import pickle

    e = pickle.loads(pickle.dumps(UserError("p.toml", "bad field", "fix it")))
    assert isinstance(e, UserError) and str(e) == "p.toml: bad field — fix it"
    assert (e.where, e.problem, e.fix) == ("p.toml", "bad field", "fix it")


def test_resume_needs_a_session_and_the_same_protocol(tmp_path, protocol):
    out = tmp_path / "data"
    with pytest.raises(UserError, match="no session to resume"):
        SessionStore.resume(protocol, "P01", "s1", out)
    SessionStore.create(protocol, plan_session(protocol, "P01"), out)
    changed = tmp_path / "changed.toml"
    changed.write_text(BASE.replace("time_limit = 30.0", "time_limit = 31.0"))
    with pytest.raises(UserError, match="differs from the protocol") as info:
        SessionStore.resume(load_protocol(changed), "P01", "s1", out)
    assert "protocol.toml" in info.value.fix
    assert SessionStore.resume(protocol, "P01", "s1", out).manifest["runs"] == 2


def test_a_manifest_from_before_run_log_resumes_with_what_it_knew(tmp_path, protocol):
    # the old format: a count of runs and the last stop's reason, kept even after the
    # run that followed it completed; a resume turns it into run_log without inventing
    out = tmp_path / "data"
    store = SessionStore.create(protocol, plan_session(protocol, "P01"), out)
    old = dict(store.manifest, runs=2, status="stopped", stopped_because="quit at a screen")
    del old["run_log"]
    write_json_atomic(store.path / "session.json", old)
    resumed = SessionStore.resume(protocol, "P01", "s1", out).manifest
    assert resumed["runs"] == 3
    assert [(r["run"], r["status"], r["stopped_because"]) for r in resumed["run_log"]] == [
        (1, "unknown", ""),
        (2, "stopped", "quit at a screen"),
        (3, "running", ""),
    ]
    assert resumed["run_log"][0]["started"] == old["started"]
    # a run a resume finds still running was killed (nothing said why)
    again = SessionStore.resume(protocol, "P01", "s1", out).manifest["run_log"]
    assert again[2]["status"] == "killed" and again[3]["status"] == "running"
    # a run_log that is not a list of objects is damage, refused before anything changes
    write_json_atomic(store.path / "session.json", dict(old, run_log="yesterday"))
    with pytest.raises(UserError, match="run_log must be a list"):
        SessionStore.resume(protocol, "P01", "s1", out)


def test_session_dir_refuses_escapes(tmp_path):
    out = tmp_path / "data"
    (out / "study").mkdir(parents=True)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    os.symlink(elsewhere, out / "study" / "P01")
    with pytest.raises(UserError, match="outside the data folder"):
        session_dir(out, "study", "P01", "s1")
    with pytest.raises(UserError, match="participant id"):
        session_dir(out, "study", "..", "s1")
    (tmp_path / "file").write_text("x")
    with pytest.raises(UserError, match="not a folder"):
        session_dir(tmp_path / "file", "study", "P01", "s1")


def _crash_mid_trial(store, trial, n_steps=12, flush=5):
    """Start an attempt and leave it as a killed process would."""
    tdir, attempt = store.begin_trial(trial)
    write_json_atomic(tdir / "trial.json", {"schema": 1, "attempt": attempt, "outcome": "running"})
    events = EventLog(tdir / "events.jsonl")
    events.write(0.0, "trial_start")
    rec = Recorder(tdir, joints=JOINTS, n_logs=N_LOGS, rows_per_flush=flush)
    for s in make_steps(n_steps):
        rec.record(s)
    events._file.write('{"schema": 1, "t": 0.1, "kind": "gra')  # torn line
    events._file.flush()
    return tdir, attempt


def test_an_interrupted_attempt_is_recovered_as_aborted_and_rerun_as_a_new_one(tmp_path, protocol):
    out = tmp_path / "data"
    store = SessionStore.create(protocol, plan_session(protocol, "P01"), out)
    first = store.plan.trials[0]
    store.finish_trial(first, "success")  # pretend trial 1 was done
    trial = store.plan.trials[1]
    tdir, attempt = _crash_mid_trial(store, trial)
    assert attempt == 1

    resumed = SessionStore.resume(protocol, "P01", "s1", out)
    assert resumed.outcome(trial) == "aborted"
    assert resumed.pending()[0] == trial  # re-run next, in the same place of the order
    assert not (tdir / SAMPLES_STREAM).exists()
    import pyarrow.parquet as pq

    assert pq.read_table(tdir / SAMPLES_PARQUET).num_rows == 10  # 2 whole batches of 5
    info = json.loads((tdir / "trial.json").read_text())
    assert info["outcome"] == "aborted" and info["attempt"] == 1 and info["samples"] == 10
    events = [json.loads(x) for x in (tdir / "events.jsonl").read_text().splitlines()]
    assert [e["kind"] for e in events] == ["trial_start", "abort"]

    tdir2, attempt2 = resumed.begin_trial(trial)
    assert (tdir2, attempt2) == (tdir, 2)
    kept = tdir / "attempt-1"
    assert sorted(p.name for p in kept.iterdir()) == ["events.jsonl", SAMPLES_PARQUET, "trial.json"]
    assert [p.name for p in tdir.iterdir()] == ["attempt-1"]
    assert json.loads((out / "shuttle-study/P01/s1/session.json").read_text())["attempts"] == {
        "2": 2
    }


def test_a_trial_finished_before_the_manifest_was_written_is_adopted(tmp_path, protocol):
    out = tmp_path / "data"
    store = SessionStore.create(protocol, plan_session(protocol, "P01"), out)
    trial = store.plan.trials[0]
    tdir, _ = store.begin_trial(trial)
    rec = Recorder(tdir, joints=JOINTS, n_logs=N_LOGS, rows_per_flush=5)
    for s in make_steps(7):
        rec.record(s)
    rec.close()
    write_json_atomic(tdir / "trial.json", {"schema": 1, "attempt": 1, "outcome": "timeout"})
    (tdir / ".trial.json.123.tmp").write_text("half")  # a crash's leftover
    resumed = SessionStore.resume(protocol, "P01", "s1", out)
    assert resumed.outcome(trial) == "timeout"
    assert resumed.pending()[0] == resumed.plan.trials[1]
    assert not (tdir / ".trial.json.123.tmp").exists()


def test_tlx_is_written_once(tmp_path, protocol):
    store = SessionStore.create(protocol, plan_session(protocol, "P01"), tmp_path)
    scales = dict.fromkeys(
        ("mental", "physical", "temporal", "performance", "effort", "frustration"), 30
    )
    store.write_tlx(1, "manual", scales, 30.0)
    store.write_tlx(1, "manual", {**scales, "mental": 90}, 40.0)
    data = json.loads(Path(store.tlx_path(1)).read_text())
    assert data["scales"]["mental"] == 30 and data["raw_tlx"] == 30.0 and data["schema"] == 1


@pytest.mark.parametrize(
    "system, options",
    [
        ("loader2d-v1", {"actuators": "direct", "open_claws": "drop"}),
        (
            "forwarder830-v1",
            {
                "actuators": "hydraulic",
                "held_sensor": "period",
                "hydraulic_tuning": "simc",
                "coupled_claw_damping": "zeroed",
            },
        ),
    ],
)
def test_a_session_resumes_with_the_options_its_machine_records(tmp_path, system, options):
    """The options a protocol records today (`sims.current_options`) read back from a
    session.json; a key no machine takes is refused with one line naming it."""
    import sims
    from atvs_study.session import session_system_options

    assert set(options) == {"actuators", *sims.current_options(system)}
    manifest = {"system": system, "system_options": options}
    (tmp_path / "session.json").write_text(json.dumps(manifest))
    assert session_system_options(tmp_path) == options
    manifest["system_options"] = {**options, "wheels": "square"}
    (tmp_path / "session.json").write_text(json.dumps(manifest))
    with pytest.raises(UserError, match=r"system_options\.wheels: is not a system option"):
        session_system_options(tmp_path)
