"""The whole run (`run_bench`, every section in order) and the ``atvs bench`` command;
the only module that imports all the sections."""

from __future__ import annotations

import argparse
import contextlib
import os
import tempfile
from collections.abc import Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

from atvs_study.bench.actuation import bench_actuation
from atvs_study.bench.automation import bench_automation
from atvs_study.bench.budget import budget
from atvs_study.bench.closed_loop import bench_loops, pilot_system_options
from atvs_study.bench.config import BenchConfig, Progress
from atvs_study.bench.dryrun_throughput import bench_dry_run
from atvs_study.bench.host import host_info
from atvs_study.bench.interactive import bench_interactive
from atvs_study.bench.output import format_table, write_json
from atvs_study.bench.recording_cost import bench_recording
from atvs_study.errors import UserError

# The sections in run order (``interactive`` includes the run with LSL on).
SECTIONS: tuple[str, ...] = (
    "loop",
    "recording",
    "automation",
    "dry_run",
    "interactive",
    "actuation",
)


def _steps(cfg: BenchConfig, n_modes: int, sections: Sequence[str]) -> int:
    """The progress lines ``sections`` print per system (one each, the loop one a mode)."""
    dry = len(cfg.dry_jobs) + len(cfg.dry_cluster) + (2 * cfg.repeat + 2 if cfg.baseline else 0)
    per = {"loop": n_modes, "dry_run": dry, "interactive": 2, "actuation": 2}
    return sum(per.get(s, 1) for s in sections)


def run_bench(
    cfg: BenchConfig | None = None,
    *,
    progress: bool = True,
    workdir: Path | None = None,
    sections: Sequence[str] = SECTIONS,
) -> dict[str, Any]:
    """``sections`` (all by default) for ``cfg``; returns the JSON-ready results (see
    `atvs_study.bench`), the budget judged on what was measured."""
    import sims
    from atvs_study.modes import mode_names

    cfg = cfg or BenchConfig()
    unknown = set(sections) - set(SECTIONS)
    if unknown:
        raise ValueError(f"no bench section {sorted(unknown)}; the sections: {SECTIONS}")
    n_modes = len(cfg.modes or mode_names())
    n_sys = len(cfg.systems)
    bar = Progress(n_sys * _steps(cfg, n_modes, sections) + 1, enabled=progress)
    results: dict[str, Any] = {"machine": host_info(), "config": _config_dict(cfg)}
    with contextlib.ExitStack() as stack:
        if workdir is None:
            workdir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="atvs-bench-")))
        bar.step("building the systems")
        # each machine as its pilot protocol builds it ([system]: e.g. hydraulic actuators)
        systems = {name: sims.make(name, **pilot_system_options(name, cfg)) for name in cfg.systems}
        if "loop" in sections:
            results["loop"] = {n: bench_loops(s, cfg, workdir, bar) for n, s in systems.items()}
        if "recording" in sections:
            results["recording"] = {
                n: bench_recording(s, cfg, workdir, bar) for n, s in systems.items()
            }
        if "automation" in sections:
            results["automation"] = {n: bench_automation(s, cfg, bar) for n, s in systems.items()}
        if "dry_run" in sections:
            results["dry_run"] = bench_dry_run(cfg, workdir, bar)
        if "interactive" in sections:
            results["interactive"] = {n: bench_interactive(n, cfg, workdir, bar) for n in systems}
            # The same trial with LSL on, in the same view as the run without: where the
            # MuJoCo renderer did not start (no OpenGL), a second start in this process can
            # hang inside the GL library instead of failing, so the fallback is taken directly.
            results["interactive_lsl"] = {
                n: bench_interactive(
                    n, cfg, workdir, bar, lsl=True,
                    mujoco_view=results["interactive"][n]["view"] == "MuJoCo view",
                )
                for n in systems
            }  # fmt: skip
        if "actuation" in sections:
            results["actuation"] = {n: bench_actuation(n, cfg, workdir, bar) for n in systems}
    results["machine"]["load_average_end"] = (
        list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    )
    results["budget"] = [{**asdict(g), "met": g.met} for g in budget(results)]
    return results


_TREE_FIX = "give a checkout of this repository, e.g. `git worktree add /tmp/old REV`"


def _config_dict(cfg: BenchConfig) -> dict[str, Any]:
    d = asdict(cfg)
    d["protocols_dir"] = str(cfg.protocols_dir)
    d["baseline"] = None if cfg.baseline is None else str(cfg.baseline)
    return d


def cli_bench(args: argparse.Namespace) -> int:
    """``atvs bench [--json FILE] [--quick] [--only SECTION] [--baseline OLD_TREE]``."""
    cfg = BenchConfig.quick() if getattr(args, "quick", False) else BenchConfig()
    baseline = getattr(args, "baseline", None)
    if baseline is not None:
        cfg = replace(cfg, baseline=Path(baseline))
    if baseline is not None and not (Path(baseline) / "atvs_study").is_dir():
        raise UserError("--baseline", f"{baseline} holds no atvs_study package", _TREE_FIX)
    only = getattr(args, "only", None)
    if only is not None and only not in SECTIONS:
        raise UserError("--only", f"no section {only!r}", f"one of {', '.join(SECTIONS)}")
    results = run_bench(cfg, sections=SECTIONS if only is None else (only,))
    print(format_table(results))
    if args.json:
        write_json(results, args.json)
        print(f"\nresults written to {args.json}")
    return 0
