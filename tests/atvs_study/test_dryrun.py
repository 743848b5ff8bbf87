"""Dry runs: the same data whatever the number of worker processes; a killed run resumes.

One tiny protocol on the real ``loader2d-v1`` (2 conditions, 0 practice + 2 measured
trials, 3 simulated seconds each) and 2 simulated participants, so 8 trials a run.

What may differ between two runs of the same seed, and is therefore left out of the
comparisons (everything else must be equal, value for value):

* ``trial.json``: ``started`` and ``ended`` (wall-clock timestamps) and
  ``timing.phase_seconds`` (wall time spent per loop phase). The other ``timing``
  fields are simulated facts under the as-fast clock of a dry run (lag is 0, frames are
  offered on the simulated frame schedule) and are compared.
* ``session.json``: ``started`` and ``updated`` (timestamps); after an interruption also
  ``runs`` and ``attempts`` (how many invocations and attempts it took).
* ``tlx-<block>.json``: ``answered`` (timestamp).
* after an interruption, a re-run trial's ``attempt`` (2 instead of 1) in ``trial.json``
  and in the parquet metadata.
``events.jsonl`` carries simulated times only and is compared whole.
"""

from __future__ import annotations

import copy
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from atvs_study.dryrun import dry_run, dry_run_studies
from atvs_study.errors import UserError

REPO = Path(__file__).resolve().parents[2]
STUDY = "dryrun-test"
PARTICIPANTS = 2
TRIALS = 4  # per session: 2 conditions × 2 measured trials

PROTOCOL = f"""\
# A tiny copy of protocols/pilot-loader.toml for the dry-run tests.
schema = 1

[study]
id = "{STUDY}"
title = "Dry-run test"
seed = 424242

[system]
name = "loader2d-v1"

[rates]
control = 100
physics = 1000
frame = 30

[task]
source = "store_a"
target = "store_b"
logs = 1
time_limit = 3.0
settle_time = 0.5
rest_speed = 0.05

[design]
counterbalance = "latin"
practice_trials = 0
measured_trials = 2

[[scenarios]]
name = "one-log"
params = {{ n_logs = 1, jitter = 0.15 }}

[[conditions]]
id = "manual"
mode = "manual"
label = "Manual"

[[conditions]]
id = "blending"
mode = "blending"
label = "Shared (blending)"

[input]
device = "auto"
layout = "gamepad"

[questionnaires]
after_block = ["tlx"]
"""

WALL_CLOCK = {
    "trial.json": ("started", "ended", "timing.phase_seconds"),
    "session.json": ("started", "updated", "run_log"),  # run_log: wall-clock history
    "tlx": ("answered",),
}
AFTER_RESUME = {
    "trial.json": ("attempt",),
    "session.json": ("runs", "attempts"),
}


# --- helpers ---------------------------------------------------------------------------------


def write_protocol(folder: Path) -> Path:
    path = folder / "dryrun-test.toml"
    path.write_text(PROTOCOL)
    return path


def without(data: dict, dotted: tuple[str, ...]) -> dict:
    out = copy.deepcopy(data)
    for key in dotted:
        *parents, last = key.split(".")
        node = out
        for p in parents:
            node = node.get(p, {})
        node.pop(last, None)
    return out


def kind_of(name: str) -> str:
    return "tlx" if name.startswith("tlx-") else name


def files_of(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())


def trial_folders(study: Path) -> list[Path]:
    """Every latest-attempt trial folder of the study, in a stable order."""
    return sorted(p for p in study.glob("*/s1/trial-*") if p.is_dir())


def same_column(a: pa.ChunkedArray, b: pa.ChunkedArray) -> bool:
    """Equal value for value; floats bit for bit (so NaN equals NaN, -0.0 is not 0.0)."""
    if pa.types.is_floating(a.type) and a.type == b.type:
        x, y = a.to_numpy(), b.to_numpy()
        return x.shape == y.shape and np.array_equal(x.view(np.uint64), y.view(np.uint64))
    return a.equals(b)


def assert_same_trial_data(a: Path, b: Path, *, resumed: bool = False) -> None:
    """Trial folders ``a`` and ``b`` hold the same recorded data (module docstring)."""
    ta = pq.read_table(a / "samples.parquet")
    tb = pq.read_table(b / "samples.parquet")
    assert ta.column_names == tb.column_names, a
    for name in ta.column_names:
        assert same_column(ta.column(name), tb.column(name)), f"{a}: column {name} differs"
    meta_a, meta_b = dict(ta.schema.metadata), dict(tb.schema.metadata)
    if resumed:
        for m in (meta_a, meta_b):
            m.pop(b"attempt", None)
    assert meta_a == meta_b, a
    assert (a / "events.jsonl").read_bytes() == (b / "events.jsonl").read_bytes(), a
    skip = WALL_CLOCK["trial.json"] + (AFTER_RESUME["trial.json"] if resumed else ())
    ja = json.loads((a / "trial.json").read_text())
    jb = json.loads((b / "trial.json").read_text())
    assert without(ja, skip) == without(jb, skip), a


def assert_same_study(a: Path, b: Path, *, resumed: bool = False) -> None:
    """Two dry-run outputs hold the same data, file for file (module docstring)."""
    if not resumed:
        assert files_of(a) == files_of(b)
    trials_a, trials_b = trial_folders(a), trial_folders(b)
    assert [p.relative_to(a) for p in trials_a] == [p.relative_to(b) for p in trials_b]
    assert len(trials_a) == PARTICIPANTS * TRIALS
    for ta, tb in zip(trials_a, trials_b, strict=True):
        assert_same_trial_data(ta, tb, resumed=resumed)
    for sa in sorted(a.glob("*/s1")):
        sb = b / sa.relative_to(a)
        for f in sorted(sa.glob("*.json")):
            kind = kind_of(f.name)
            skip = WALL_CLOCK[kind] + (AFTER_RESUME.get(kind, ()) if resumed else ())
            da, db = json.loads(f.read_text()), json.loads((sb / f.name).read_text())
            assert without(da, skip) == without(db, skip), f
        assert (sa / "protocol.toml").read_bytes() == (sb / "protocol.toml").read_bytes()


def snapshot(root: Path) -> dict[str, tuple[bytes, int]]:
    return {
        str(p.relative_to(root)): (p.read_bytes(), p.stat().st_mtime_ns)
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def cli(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "atvs_study.cli", "dry-run", *args],
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO), "SDL_VIDEODRIVER": "dummy"},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def done_count(study: Path) -> int:
    n = 0
    for manifest in study.glob("*/s1/session.json"):
        try:
            done = json.loads(manifest.read_text())["done"]
        except (OSError, ValueError, KeyError):
            continue  # being replaced right now
        n += sum(1 for v in done.values() if v != "aborted")
    return n


# --- the reference run -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> tuple[Path, Path]:
    """(protocol, study folder) of a dry run with J = 1."""
    folder = tmp_path_factory.mktemp("dryrun")
    protocol = write_protocol(folder)
    summary = dry_run(
        protocol, participants=PARTICIPANTS, jobs=1, seed=3, out=folder / "j1", progress=False
    )
    assert summary.trials == summary.done == PARTICIPANTS * TRIALS
    return protocol, summary.out


def test_reference_run_is_complete_and_labelled(reference):
    _, study = reference
    assert study.name == STUDY
    for manifest in sorted(study.glob("*/s1/session.json")):
        m = json.loads(manifest.read_text())
        assert m["status"] == "complete" and len(m["done"]) == TRIALS
        assert sorted(p.name for p in manifest.parent.glob("tlx-*.json")) == [
            "tlx-1.json",
            "tlx-2.json",
        ]
    for tdir in trial_folders(study):
        info = json.loads((tdir / "trial.json").read_text())
        assert info["operator"].startswith("simulated:"), info["operator"]
        assert not (tdir / "trial.rrd").exists()  # dry runs export rerun only when asked


def test_one_and_two_jobs_give_identical_data(reference, tmp_path):
    protocol, study = reference
    summary = dry_run(
        protocol, participants=PARTICIPANTS, jobs=2, seed=3, out=tmp_path, progress=False
    )
    assert summary.done == PARTICIPANTS * TRIALS
    assert_same_study(study, summary.out)


def _second_study(folder: Path, protocol: Path, study: str = "dryrun-test-b") -> Path:
    path = folder / f"{study}.toml"
    path.write_text(protocol.read_text().replace(f'id = "{STUDY}"', f'id = "{study}"'))
    return path


def test_two_studies_in_one_pool_give_each_the_data_of_its_own_dry_run(reference, tmp_path, capsys):
    # `atvs dry-run A B` (one batch, one pool, the studies' sessions in that order)
    from atvs_study.cli import main

    protocol, study = reference
    other = _second_study(tmp_path, protocol)
    alone = dry_run(
        other, participants=PARTICIPANTS, jobs=1, seed=3, out=tmp_path / "a", progress=False
    )
    argv = ["dry-run", str(other), str(protocol), "--participants", str(PARTICIPANTS)]
    assert main([*argv, "--jobs", "2", "--seed", "3", "--out", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert out.count(f"{PARTICIPANTS * TRIALS}/{PARTICIPANTS * TRIALS} trials done") == 2
    assert out.count("dry-run results") == 2  # a summary table per study
    assert f"dry run: {2 * PARTICIPANTS * TRIALS} trials run in" in out
    assert_same_study(alone.out, tmp_path / "b" / "dryrun-test-b")
    assert_same_study(study, tmp_path / "b" / STUDY)


def test_two_protocols_of_one_study_are_refused_before_anything_runs(reference, tmp_path):
    protocol, _ = reference
    copy_ = _second_study(tmp_path, protocol, STUDY)  # another file, the same study id
    with pytest.raises(UserError, match="share folders"):
        dry_run_studies([protocol, copy_], participants=1, out=tmp_path / "o", progress=False)
    assert not any((tmp_path / "o").rglob("session.json"))


def test_another_seed_gives_other_data(reference, tmp_path):
    """The comparison above can fail: a different seed changes the samples."""
    protocol, study = reference
    other = dry_run(protocol, participants=1, jobs=1, seed=4, out=tmp_path, progress=False)
    a = pq.read_table(trial_folders(study)[0] / "samples.parquet")
    b = pq.read_table(trial_folders(other.out)[0] / "samples.parquet")
    assert not a.column("ax_left_x").equals(b.column("ax_left_x"))


def test_killed_dry_run_refuses_without_resume_and_resumes_to_the_same_data(reference, tmp_path):
    # long on purpose: one kill-and-resume story, told in order
    protocol, study = reference
    out = tmp_path / "killed"
    args = (str(protocol), "--participants", str(PARTICIPANTS), "--jobs", "2", "--seed", "3")
    args += ("--out", str(out))
    target = out / STUDY
    # its own process group, so SIGKILL reaches the workers as well as the parent
    proc = cli(*args, start_new_session=True)
    deadline = time.monotonic() + 120
    while done_count(target) == 0:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no trial finished in time"
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate()
    for _ in range(200):  # until the orphaned workers are gone too
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.01)
    after_kill = done_count(target)
    assert 0 < after_kill < PARTICIPANTS * TRIALS, "the kill came too late to interrupt"

    # without --resume: one line, exit 2, nothing touched
    before = snapshot(out)
    refused = cli(*args)
    stdout, stderr = refused.communicate(timeout=120)
    assert refused.returncode == 2, (stdout, stderr)
    line = stderr.strip()
    assert line.startswith("atvs dry-run:") and "\n" not in line and "--resume" in line
    assert snapshot(out) == before

    resumed = cli(*args, "--resume")
    stdout, stderr = resumed.communicate(timeout=180)
    assert resumed.returncode == 0, stderr
    assert f"{PARTICIPANTS * TRIALS}/{PARTICIPANTS * TRIALS} trials" in stdout

    for sdir in sorted(target.glob("*/s1")):
        m = json.loads((sdir / "session.json").read_text())
        planned = [t["index"] for t in m["trials"]]
        assert planned == list(range(1, TRIALS + 1))
        assert m["status"] == "complete"
        assert set(m["done"]) == {str(i) for i in planned}
        assert all(v in ("success", "timeout") for v in m["done"].values())
        # every planned trial exactly once: one folder each, its latest attempt final
        assert sorted(p.name for p in sdir.glob("trial-*")) == [f"trial-{i:03d}" for i in planned]
        for i in planned:
            tdir = sdir / f"trial-{i:03d}"
            info = json.loads((tdir / "trial.json").read_text())
            assert info["index"] == i and info["attempt"] == m["attempts"][str(i)]
            # a killed attempt is kept aside, marked aborted; one killed before it wrote a
            # file leaves no folder (there is nothing to keep) but still counts
            earlier = sorted(tdir.glob("attempt-*"))
            expected = {f"attempt-{k}" for k in range(1, info["attempt"])}
            assert {p.name for p in earlier} <= expected
            for old in earlier:
                assert json.loads((old / "trial.json").read_text())["outcome"] == "aborted"
    leftovers = [p for p in target.rglob("*") if p.name.endswith((".arrows", ".tmp"))]
    assert leftovers == []
    # and the resumed study holds exactly the data of the uninterrupted one
    assert_same_study(study, target, resumed=True)


def test_workers_stop_when_the_dry_run_is_killed(reference, tmp_path):
    # only the parent killed (`kill PID`, a batch system ending the job): its pool workers
    # must not run on with their sessions, writing where a resumed run will write
    psutil = pytest.importorskip("psutil")
    protocol, _ = reference
    out = tmp_path / "parent-killed"
    args = (str(protocol), "--participants", str(PARTICIPANTS), "--jobs", "2", "--seed", "3")
    proc = cli(*args, "--out", str(out))
    deadline = time.monotonic() + 120
    workers: list = []
    while len(workers) < 2 or not list((out / STUDY).glob("*/s1/trial-*")):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the workers did not start a trial in time"
        workers = [
            c for c in psutil.Process(proc.pid).children() if "spawn" in " ".join(c.cmdline())
        ]
        time.sleep(0.01)
    proc.kill()
    proc.wait()  # not communicate(): an orphaned worker would hold the pipes open
    gone, alive = psutil.wait_procs(workers, timeout=10)
    for p in alive:  # the failure's own clean-up
        p.kill()
    proc.stdout.close()
    proc.stderr.close()
    assert alive == [], f"{len(alive)} workers still running after their dry run was killed"
    assert len(gone) == 2


def test_a_two_job_dry_run_prints_nothing_but_its_progress(reference, tmp_path):
    # no shipped command prints warnings: pool workers that ended with a thread still
    # polling made the trajectory library's bindings print leak reports at their exit
    protocol, _ = reference
    args = (str(protocol), "--participants", str(PARTICIPANTS), "--jobs", "2", "--seed", "3")
    proc = cli(*args, "--out", str(tmp_path))
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    lines = stderr.replace("\r", "\n").splitlines()
    assert [line for line in lines if line.strip() and not line.startswith("dry run:")] == []


FORWARDER_PROTOCOL = """\
schema = 1

[study]
id = "forwarder-left-over"
title = "A trial after another"
seed = 77

[system]
name = "forwarder830-v1"

[rates]
control = 100
physics = 500
frame = 20

[task]
source = "ground"
target = "bunk"
logs = 1
time_limit = 2.0

[design]
practice_trials = 0
measured_trials = 1

[[conditions]]
id = "manual"
mode = "manual"
label = "Manual"
"""


def test_a_trial_does_not_depend_on_where_the_trial_before_left_the_machine(tmp_path):
    # The simulated operator reads the scene and its stick layout (the crane's column)
    # off the system; a forwarder rocked by the trial before stands a few mm elsewhere
    # until the trial resets it. The same trial on a fresh and on a used machine must
    # record the same data, or a resumed session would not repeat an uninterrupted one.
    import sims
    from atvs_study.clock import AsFastClock
    from atvs_study.dryrun import operator_factory
    from atvs_study.operators.population import draw_population
    from atvs_study.protocol import load_protocol
    from atvs_study.run_context import SessionCollaborators
    from atvs_study.session_runner import run_session

    path = tmp_path / "forwarder.toml"
    path.write_text(FORWARDER_PROTOCOL)
    protocol = load_protocol(path)
    person = draw_population(1, 5)[0]

    def session(system, out):
        run_session(
            protocol,
            "S01",
            SessionCollaborators(
                operator_factory=operator_factory(person, protocol.task.goal),
                clock=AsFastClock(),
                system_factory=lambda _name, **_options: system,
                interactive=False,
            ),
            out=out,
        )
        return trial_folders(out / "forwarder-left-over")

    used = sims.make("forwarder830-v1")
    used.reset(seed=1)
    u = np.zeros(len(used.spec.joints))
    u[used.spec.index("slew")], u[used.spec.index("boom")] = 0.8, -0.6
    for _ in range(150):  # swing the loaded crane: the machine rocks on its tyres
        used.actuate(u)
        used.step(0.01, 5)
    base_before, _ = used.base_pose()
    fresh = session(sims.make("forwarder830-v1"), tmp_path / "fresh")
    again = session(used, tmp_path / "used")
    base_fresh, _ = sims.make("forwarder830-v1").base_pose()
    assert np.abs(base_before - base_fresh).max() > 1e-4  # the used machine had moved
    assert len(fresh) == len(again) == 1
    assert_same_trial_data(fresh[0], again[0])


def test_rerun_flag_writes_every_trials_recording(reference, tmp_path, capsys):
    from atvs_study.cli import main

    protocol, _ = reference
    argv = ["dry-run", str(protocol), "--participants", "1", "--out", str(tmp_path), "--rerun"]
    assert main(argv) == 0
    assert f"{TRIALS}/{TRIALS} trials" in capsys.readouterr().out
    trials = trial_folders(tmp_path / STUDY)
    assert len(trials) == TRIALS
    assert all((t / "trial.rrd").stat().st_size > 0 for t in trials)


def test_help_documents_the_rerun_switch(capsys):
    from atvs_study.cli import main

    with pytest.raises(SystemExit):
        main(["dry-run", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "--rerun" in out and "trial.rrd" in out and "off by default" in out
