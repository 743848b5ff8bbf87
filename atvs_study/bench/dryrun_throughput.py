"""The dry-run section: `atvs_study.dryrun.dry_run` on small pilot copies with 1 and 2
jobs and on a Dask `LocalCluster` of 1 and 2 workers (``--cluster local:N``) side by
side, and the whole pilot's estimate from the pool's throughput.

The cluster runs are timed like the pool runs, start-up included (the pool spawns its
processes, the cluster its scheduler and nannies), so the overhead at equal workers is
what a user of ``--cluster local:N`` pays over ``--jobs N``.

Each row also has the CPU time of the run (this process and the workers it started) per
simulated second of trial, which does not depend on how busy the host is. With
``BenchConfig.baseline`` (``atvs bench --baseline OLD_TREE``) each system's pilot copy is
also dry-run with one job in child interpreters, the old tree's pilot on the old tree and
this tree's on this one, taking turns, and the section gives this tree's CPU per
simulated second over the old tree's (issue 15: the dry-run speed falls by ≤ 20 %)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from atvs_study.bench.config import PILOT_PARTICIPANTS, PILOTS, BenchConfig, Progress
from atvs_study.bench.pilot_copies import write_protocol
from atvs_study.bench.trees import THIS_TREE, alternating, cpu_seconds, run_in_tree
from atvs_study.cluster import ClusterSpec
from atvs_study.data_layout import TRIAL_FILE


def _trial_durations(folder: Path) -> list[float]:
    out = []
    for f in folder.rglob(TRIAL_FILE):
        meta = json.loads(f.read_text(encoding="utf-8"))
        if meta.get("outcome") in ("success", "timeout", "failed"):
            out.append(float(meta["duration"]))
    return out


def _throughput(summary: Any, cpu_s: float) -> dict[str, Any]:
    """One timed dry run's row: trials run and planned, wall and CPU time, throughput."""
    sim = sum(_trial_durations(summary.out))
    return {
        "trials": summary.ran,
        "planned": summary.trials,
        "seconds": summary.seconds,
        "trials_per_min": 60.0 * summary.ran / summary.seconds,
        "sim_s_per_wall_s": sim / summary.seconds,
        "sim_s": sim,
        "cpu_s": cpu_s,
        "cpu_s_per_sim_s": cpu_s / sim,
    }


def _timed_dry_run(path: Path, dest: Path, cfg: BenchConfig, **how: Any) -> dict[str, Any]:
    from atvs_study.dryrun import dry_run

    cpu0 = cpu_seconds()
    summary = dry_run(
        path, participants=cfg.dry_participants, seed=cfg.seed, out=dest, progress=False, **how
    )
    return _throughput(summary, cpu_seconds() - cpu0)


def bench_dry_run(cfg: BenchConfig, tmp: Path, progress: Progress) -> dict[str, Any]:
    """Dry runs of a small copy of each pilot with 1 and 2 jobs; the pilot's estimate.

    One measurement recipe read top to bottom — the set-up, the timed runs and the
    numbers — sharing its locals; each timed run's row is `_throughput`."""
    from atvs_study.protocol import load_protocol

    out: dict[str, Any] = {
        "participants": cfg.dry_participants,
        "measured_trials": cfg.dry_measured_trials,
        "time_limit": cfg.dry_time_limit,
        "systems": {},
    }
    totals = dict.fromkeys(cfg.dry_jobs, 0.0)
    cluster_totals = dict.fromkeys(cfg.dry_cluster, 0.0)
    pilot_sim_s = 0.0
    pilot_trials = 0
    for name in cfg.systems:
        source = cfg.protocols_dir / PILOTS[name]
        path = write_protocol(
            source,
            tmp / "dry" / f"{name}.toml",
            time_limit=cfg.dry_time_limit,
            measured_trials=cfg.dry_measured_trials,
        )
        rows: dict[str, Any] = {}
        for jobs in cfg.dry_jobs:
            progress.step(f"{name}: dry run, {cfg.dry_participants} participants, {jobs} job(s)")
            rows[str(jobs)] = _timed_dry_run(path, tmp / "dry" / f"{name}-j{jobs}", cfg, jobs=jobs)
            totals[jobs] += rows[str(jobs)]["seconds"]
        base = rows[str(cfg.dry_jobs[0])]["seconds"]
        for jobs in cfg.dry_jobs:
            rows[str(jobs)]["speedup"] = base / rows[str(jobs)]["seconds"]
        for workers in cfg.dry_cluster:
            progress.step(f"{name}: dry run on --cluster local:{workers}")
            dest = tmp / "dry" / f"{name}-local{workers}"
            row = _timed_dry_run(path, dest, cfg, cluster=ClusterSpec(workers=workers))
            row["speedup"] = base / row["seconds"]  # against --jobs 1, like the pool's rows
            rows[f"local:{workers}"] = row
            cluster_totals[workers] += row["seconds"]
        pilot = load_protocol(source)
        n = (
            PILOT_PARTICIPANTS
            * len(pilot.conditions)
            * (pilot.design.practice_trials + pilot.design.measured_trials)
        )
        # Upper bound: every trial runs to its time limit. The bench's own trials are cut
        # at dry_time_limit, so their lengths say nothing about the pilot's; the real
        # figure comes from running the pilot (README "Performance").
        sim_total = n * pilot.task.time_limit
        jobs_max = max(cfg.dry_jobs)
        est = sim_total / rows[str(jobs_max)]["sim_s_per_wall_s"]
        out["systems"][name] = {
            "jobs": rows,
            "pilot_trials": n,
            "pilot_sim_s_upper": sim_total,
            "pilot_estimate_s": est,
        }
        pilot_sim_s += sim_total
        pilot_trials += n
    jobs_max = max(cfg.dry_jobs)
    out["speedup"] = totals[cfg.dry_jobs[0]] / totals[jobs_max]
    if cfg.dry_cluster:
        # over both systems: cluster wall time over pool wall time at equal workers − 1
        out["cluster"] = {
            "overhead": {
                str(n): cluster_totals[n] / totals[n] - 1.0 for n in cfg.dry_cluster if n in totals
            },
            "speedup": cluster_totals[min(cfg.dry_cluster)] / cluster_totals[max(cfg.dry_cluster)],
            "workers": max(cfg.dry_cluster),
        }
    out["pilot"] = {
        "participants": PILOT_PARTICIPANTS,
        "trials": pilot_trials,
        "sim_s_upper": pilot_sim_s,
        "jobs": jobs_max,
        "estimate_s": sum(s["pilot_estimate_s"] for s in out["systems"].values()),
        "basis": "every pilot trial runs to its time limit; wall time from the measured "
        f"simulated-seconds throughput with {jobs_max} jobs",
    }
    if cfg.baseline is not None:
        out["baseline"] = against_baseline(cfg, tmp, progress)
    return out


# The child's dry run, timed like `_timed_dry_run` (the same sum as `cpu_seconds`, written
# out: the child imports the tree under test only, which may predate `bench.trees`).
_CHILD = """
import json, os, sys
import atvs_study
from atvs_study.dryrun import dry_run
a = json.loads(sys.argv[1])
t = os.times()
cpu0 = t.user + t.system + t.children_user + t.children_system
s = dry_run(a["protocol"], participants=a["participants"], jobs=1, seed=a["seed"],
            out=a["out"], progress=False)
t = os.times()
cpu = t.user + t.system + t.children_user + t.children_system - cpu0
print(json.dumps({"cpu_s": cpu, "seconds": s.seconds, "trials": s.ran, "planned": s.trials,
                  "out": str(s.out), "package": os.path.dirname(atvs_study.__file__)}))
"""


def _child_dry_run(
    root: Path, source: Path, dest: Path, cfg: BenchConfig, *, time_limit: float, people: int
) -> dict[str, Any]:
    """A dry run of a shortened copy of protocol ``source`` on tree ``root``, one job, in a
    child interpreter; its CPU and wall seconds, trials, and simulated seconds of trial."""
    path = write_protocol(
        source,
        dest.with_suffix(".toml"),
        time_limit=time_limit,
        measured_trials=cfg.dry_measured_trials,
    )
    args = {"protocol": str(path), "participants": people, "seed": cfg.seed, "out": str(dest)}
    run = run_in_tree(root, ["-c", _CHILD, json.dumps(args)])
    run["sim_s"] = sum(_trial_durations(Path(run["out"])))
    return run


def against_baseline(cfg: BenchConfig, tmp: Path, progress: Progress) -> dict[str, Any]:
    """Each system's pilot copy dry-run with one job on the baseline tree and on this one,
    in child interpreters taking turns (`alternating`), ``cfg.repeat`` times each; the CPU
    per simulated second summed over the repetitions, and this tree's over the old one's.

    Each tree runs its own pilot protocol, shortened as the section's: the dry run a
    researcher of that tree would have made. One job: CPU per simulated second does not
    depend on the jobs, and one heavy process at a time keeps a shared host usable."""
    assert cfg.baseline is not None
    trees = {"base": Path(cfg.baseline).resolve(), "this": THIS_TREE}
    protocols = {"base": trees["base"] / "protocols", "this": cfg.protocols_dir}
    folder = tmp / "dry-baseline"
    systems: dict[str, Any] = {}
    for name in cfg.systems:
        for tree, root in trees.items():
            # untimed: a fresh checkout compiles its numba kernels into __pycache__ on the
            # first run (seconds of CPU), which no later dry run of that tree pays again
            progress.step(f"{name}: warm-up dry run on the {tree} tree")
            source = protocols[tree] / PILOTS[name]
            _child_dry_run(
                root, source, folder / f"{name}-{tree}-warm", cfg, time_limit=0.1, people=1
            )
        runs: dict[str, list[dict[str, Any]]] = {tree: [] for tree in trees}
        for i, tree in alternating(tuple(trees), cfg.repeat):
            progress.step(f"{name}: dry run on the {tree} tree, repetition {i + 1}")
            run = _child_dry_run(
                trees[tree],
                protocols[tree] / PILOTS[name],
                folder / f"{name}-{tree}-{i}",
                cfg,
                time_limit=cfg.dry_time_limit,
                people=cfg.dry_participants,
            )
            runs[tree].append(run)
        per = {
            tree: sum(r["cpu_s"] for r in rs) / sum(r["sim_s"] for r in rs)
            for tree, rs in runs.items()
        }
        systems[name] = {
            **{tree: {"runs": rs, "cpu_s_per_sim_s": per[tree]} for tree, rs in runs.items()},
            "cpu_ratio": per["this"] / per["base"],
            # speed = simulated seconds per CPU second, so its change is the ratio's inverse
            "speed_change": per["base"] / per["this"] - 1.0,
        }
    return {
        "tree": str(trees["base"]),
        "this_tree": str(trees["this"]),
        "jobs": 1,
        "repeat": cfg.repeat,
        "order": [tree for _, tree in alternating(tuple(trees), cfg.repeat)],
        "systems": systems,
    }
