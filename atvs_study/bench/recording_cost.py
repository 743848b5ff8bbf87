"""The recording section: the same trial with the recorder on and off, the parquet
conversion, and the rerun export."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

from atvs_study.bench.closed_loop import load_pilot, study_trial
from atvs_study.bench.config import BenchConfig, Progress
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
    progress.step(f"{name}: recorder on/off and rerun export ({cfg.record_seconds:g} s trial)")
    best = {"off": math.inf, "on": math.inf, "close": math.inf}
    record_phase = math.inf
    tdir = None
    # In CPU time, not wall time: on a shared host the wall clock also counts the time the
    # process waited for a core, which at load 1-4 moved a 60 s trial by more than the
    # recorder costs (stop 29 read 25.8 % on the forwarder, 7.2 % in CPU time, 6 pairs).
    # The loop runs in this thread (thread CPU); the close may use Arrow's threads
    # (process CPU). Each repetition swaps which run goes first, so a drift of the host
    # between the two does not always fall on the same side.
    for rep in range(cfg.repeat):
        for on in (False, True) if rep % 2 == 0 else (True, False):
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
            best["on" if on else "off"] = min(best["on" if on else "off"], elapsed)
            if on:
                record_phase = min(record_phase, loop.phase_seconds()["record"])
                t0 = time.process_time()
                assert parts.close is not None
                parts.close()
                best["close"] = min(best["close"], time.process_time() - t0)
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
    return {
        "mode": mode,
        "clock": "cpu",  # loop: thread CPU time, close: process CPU time
        "seconds": seconds,
        "rows": round(seconds * pilot.config.control_rate),
        "loop_off_ms_per_sim_s": 1e3 * best["off"] / seconds,
        "loop_on_ms_per_sim_s": 1e3 * best["on"] / seconds,
        "record_phase_ms_per_sim_s": 1e3 * record_phase / seconds,
        "parquet_close_s": best["close"],
        "overhead_fraction": (best["on"] + best["close"] - best["off"]) / best["off"],
        "rerun_export_s": export,
        "rerun_export_s_per_60s": export * 60.0 / seconds,
        "rrd_bytes": rrd.stat().st_size,
        "parquet_bytes": parquet_bytes,
        "parquet_mb_per_min": parquet_bytes / 1e6 * 60.0 / seconds,
    }
