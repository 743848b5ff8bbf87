"""Kill a running `atvs run` with SIGKILL at several points; `--resume` must finish the plan.

The session runs as a subprocess (``python -m tests.atvs_study.runner_fakes run …``: the
real CLI with the scripted crane registered) on a real-time clock 8× faster than wall
time. The scripted operator appends ``"<trial> <attempt> <t>"`` for every control step to
a progress file, so after each kill the test knows which attempt was running and how far
it got, whatever the machine's speed. Afterwards:

* every planned trial exists exactly once, with a final outcome, none skipped;
* each killed attempt is kept inside its trial folder as ``attempt-<k>/``, marked aborted;
* it lost at most 1 s of samples (the flush interval), and what it kept equals the start
  of the re-run attempt, sample for sample (same seed, deterministic simulation).
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq

from analysis.load import load_study
from tests.atvs_study.test_protocol import BASE

REPO = Path(__file__).resolve().parents[2]
PERIOD = 0.01


def progress_of(path: Path, index: int, attempt: int) -> float | None:
    """The last step time the given attempt started, from whole lines only."""
    if not path.exists():
        return None
    last = None
    for line in path.read_text().split("\n")[:-1]:  # the last piece may be torn
        parts = line.split()
        if len(parts) == 3 and parts[:2] == [str(index), str(attempt)]:
            last = float(parts[2])
    return last


def manifest_of(sdir: Path) -> dict | None:
    try:
        return json.loads((sdir / "session.json").read_text())
    except (OSError, ValueError):
        return None


def running(manifest: dict | None) -> tuple[int, int] | None:
    """(trial index, attempt) started but not finished, per the manifest."""
    if not manifest:
        return None
    for key, attempt in manifest["attempts"].items():
        if key not in manifest["done"]:
            return int(key), int(attempt)
    return None


def start(tmp_path: Path, proto: Path, resume: bool) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO), "SDL_VIDEODRIVER": "dummy"}
    args = [
        sys.executable,
        "-m",
        "tests.atvs_study.runner_fakes",
        "--speed",
        "8",
        "--progress",
        str(tmp_path / "progress.txt"),
        "run",
        str(proto),
        "--participant",
        "P01",
        "--out",
        str(tmp_path / "data"),
    ]
    if resume:
        args.append("--resume")
    return subprocess.Popen(
        args,
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_terminal_sigint,
    )


def _terminal_sigint() -> None:
    # Ctrl-C reaches the session as it does from a terminal. A test run started in the
    # background of a script (``cmd &``) has SIGINT ignored, which its children inherit,
    # and Python then leaves it ignored: the SIGINT test would see the session run on.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def kill_when(proc: subprocess.Popen, sdir: Path, progress: Path, point: tuple[int, int, float]):
    """SIGKILL once attempt ``point[1]`` of trial ``point[0]`` has reached simulated time
    ``point[2]`` (or a later trial runs); returns (index, attempt) running and its time."""
    trial, attempt, t = point
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"the session ended before the kill point: {proc.stderr.read()}")
        now = running(manifest_of(sdir))
        if now and (now[0] > trial or now == (trial, attempt)):
            reached = progress_of(progress, *now)
            if now[0] > trial or (reached if reached is not None else -1.0) >= t:
                proc.send_signal(signal.SIGKILL)
                proc.wait()
                # Read after the process is dead: nothing more can be written.
                now = running(manifest_of(sdir))
                return now, (progress_of(progress, *now) if now else None)
        time.sleep(0.005)
    proc.kill()
    raise AssertionError("kill point not reached in time")


def test_sigkill_at_several_points_then_resume_runs_every_trial_exactly_once(tmp_path):
    proto = tmp_path / "p.toml"
    proto.write_text(BASE)
    sdir = tmp_path / "data" / "shuttle-study" / "P01" / "s1"
    progress = tmp_path / "progress.txt"
    # (trial, simulated time reached): mid-trial, before the first flush of a re-run,
    # mid-trial later on, and right as a trial starts.
    points = [(1, 1, 2.35), (1, 2, 0.3), (4, 1, 3.05), (6, 1, 0.0)]
    killed = []
    for k, point in enumerate(points):
        proc = start(tmp_path, proto, resume=k > 0)
        what, reached = kill_when(proc, sdir, progress, point)
        assert what is not None, "a trial was running when killed"
        killed.append((what, reached))
        assert not (sdir / f"trial-{what[0]:03d}" / "samples.parquet").exists()
    assert killed[1][0] == (1, 2), "the killed trial is re-run first, as attempt 2"

    proc = start(tmp_path, proto, resume=True)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert "session complete" in out

    manifest = manifest_of(sdir)
    planned = [t["index"] for t in manifest["trials"]]
    assert planned == list(range(1, 10))
    assert manifest["status"] == "complete" and manifest["runs"] == 5
    assert manifest["done"] == {str(i): "success" for i in planned}
    assert sorted(p.name for p in sdir.glob("trial-*")) == [f"trial-{i:03d}" for i in planned]
    assert not list(sdir.rglob("samples.arrows")), "every stream was converted"
    for i in planned:
        info = json.loads((sdir / f"trial-{i:03d}" / "trial.json").read_text())
        assert info["outcome"] == "success" and info["index"] == i
        assert info["attempt"] == manifest["attempts"][str(i)]

    for (index, attempt), reached in killed:
        tdir = sdir / f"trial-{index:03d}"
        old = tdir / f"attempt-{attempt}"
        info = json.loads((old / "trial.json").read_text())
        assert info["outcome"] == "aborted" and info["attempt"] == attempt
        rows = (
            pq.read_metadata(old / "samples.parquet").num_rows
            if (old / "samples.parquet").exists()
            else 0
        )
        assert info["samples"] == rows
        if reached is not None:
            # Steps before the one in progress were complete; at most 1 s of them lost.
            assert reached - rows * PERIOD <= 1.0 + 1e-9, (index, attempt, reached, rows)
        events = [json.loads(x) for x in (old / "events.jsonl").read_text().splitlines()]
        assert events[0]["kind"] == "trial_start" and events[-1]["kind"] == "abort"
        if rows:
            kept = pq.read_table(old / "samples.parquet").to_pandas()
            final = pq.read_table(tdir / "samples.parquet").to_pandas().iloc[:rows]
            pd.testing.assert_frame_equal(kept, final.reset_index(drop=True))

    data = load_study(tmp_path / "data")
    assert data.problems == []
    assert list(data.trials["outcome"]) == ["success"] * 9
