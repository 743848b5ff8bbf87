"""The recording section: the same trial with the recorder on and off, the parquet
conversion, and the rerun export."""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from atvs_study.bench.closed_loop import load_pilot, study_trial
from atvs_study.bench.config import BenchConfig, Progress
from atvs_study.bench.trees import alternating
from atvs_study.data_layout import SAMPLES_PARQUET, TRIAL_FILE
from atvs_study.loop import Loop
from sims.base import System


def bench_recording(
    system: System, cfg: BenchConfig, tmp: Path, progress: Progress
) -> dict[str, Any]:
    """The same trial with and without the recorder, then its rerun export.

    Long (about 70 lines) on purpose: one measurement recipe read top to bottom (the
    two timed loops, the parquet conversion, the export), sharing their locals."""
    from atvs_study.recording import write_json_atomic
    from atvs_study.replay import build_recording

    pilot = load_pilot(system, cfg)
    mode = cfg.record_mode
    name = system.spec.name
    progress.step(
        f"{name}: recorder on/off ({cfg.record_pairs} pairs) and rerun export "
        f"({cfg.record_seconds:g} s trial)"
    )
    runs: dict[str, list[float]] = {"off": [], "on": [], "close": [], "record": []}
    tdir = None

    def run(on: bool, rep: int) -> float:
        system.reset(scenario=pilot.scenario, seed=cfg.seed)
        build = study_trial(
            system, pilot, mode, seed=cfg.seed, record_dir=(tmp / "rec") if on else None
        )
        parts = build(system, rep)
        loop = Loop(
            system, parts.operator, parts.arbiter, config=pilot.config, recorder=parts.recorder
        )
        t0 = time.thread_time()
        loop.run(cfg.record_seconds)
        elapsed = time.thread_time() - t0
        if on:
            runs["record"].append(loop.phase_seconds()["record"])
            t0 = time.process_time()
            assert parts.close is not None
            parts.close()
            runs["close"].append(time.process_time() - t0)
        return elapsed

    # In CPU time, not wall time: on a shared host the wall clock also counts the time the
    # process waited for a core, which at load 1-4 moved a 60 s trial by more than the
    # recorder costs (stop 29 read 25.8 % on the forwarder, 7.2 % in CPU time, 6 pairs).
    # The loop runs in this thread (thread CPU); the close may use Arrow's threads
    # (process CPU). A warm-up run first (first calls load code and fill caches); then
    # the pairs, each swapping which run goes first, so a drift of the host between the
    # two does not always fall on the same side; and the median of the pairs' own shares,
    # not the best of each side (which picks the luckiest run of each): even in CPU time
    # one pair's share moved from -20 % to +45 % at load 4, and the two runs of a pair,
    # minutes apart at most, see the same load where runs of different pairs do not.
    run(False, 0)
    for rep, kind in alternating(("off", "on"), cfg.record_pairs):
        runs[kind].append(run(kind == "on", rep))
        if kind == "on":
            tdir = tmp / "rec" / f"{name}-{mode}-{rep + 1}"
    assert tdir is not None
    write_json_atomic(
        tdir / TRIAL_FILE,
        {
            "system": name,
            "seed": cfg.seed,
            "study": "bench",
            "participant": "B01",
            "session": "s1",
            "condition": mode,
        },
    )
    (tdir / "events.jsonl").write_text("")
    rrd = tmp / f"{name}.rrd"
    export = math.inf
    for _ in range(cfg.repeat):
        t0 = time.perf_counter()
        build_recording(tdir, save=rrd)
        export = min(export, time.perf_counter() - t0)
    seconds = round(cfg.record_seconds * pilot.config.control_rate) * pilot.config.period
    parquet_bytes = (tdir / SAMPLES_PARQUET).stat().st_size
    med = {k: statistics.median(v) for k, v in runs.items()}
    shares = pair_overheads(runs["off"], runs["on"], runs["close"])
    return {
        "mode": mode,
        "clock": "cpu",  # loop: thread CPU time, close: process CPU time
        "statistic": "median",
        "pairs": cfg.record_pairs,
        "seconds": seconds,
        "rows": round(seconds * pilot.config.control_rate),
        "loop_off_ms_per_sim_s": 1e3 * med["off"] / seconds,
        "loop_on_ms_per_sim_s": 1e3 * med["on"] / seconds,
        "record_phase_ms_per_sim_s": 1e3 * med["record"] / seconds,
        "parquet_close_s": med["close"],
        "overhead_fraction": statistics.median(shares),
        "pair_overheads": shares,  # in run order: how far one pair strays on this host
        "rerun_export_s": export,
        "rerun_export_s_per_60s": export * 60.0 / seconds,
        "rrd_bytes": rrd.stat().st_size,
        "parquet_bytes": parquet_bytes,
        "parquet_mb_per_min": parquet_bytes / 1e6 * 60.0 / seconds,
    }


def pair_overheads(
    off: Sequence[float], on: Sequence[float], close: Sequence[float]
) -> list[float]:
    """Each pair's recorder cost as a fraction of its loop without the recorder, from pairs
    of runs of the same trial: (on + close − off) / off, the close (the stream's conversion
    to parquet) counted once per recorded trial."""
    return [(a + c - b) / b for b, a, c in zip(off, on, close, strict=True)]
