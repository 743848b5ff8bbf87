"""The output of a run: the human-readable table and the JSON file (non-finite numbers
as null)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from atvs_study.loop import PHASES


def _f(x: Any, spec: str = ".1f") -> str:
    if x is None:
        return "—"
    if isinstance(x, float) and not math.isfinite(x):
        return "n/a"
    return format(x, spec)


def format_table(r: Mapping[str, Any]) -> str:
    """The human-readable summary of a `run_bench` result, one block per section."""
    out = _host_lines(r["machine"])
    if "loop" in r:  # each section only where it ran (``atvs bench --only``)
        out += _loop_lines(r["loop"])
    if "recording" in r:
        out += _recording_lines(r["recording"])
    if "automation" in r:
        out += _automation_lines(r["automation"])
    if "dry_run" in r:
        out += _dry_run_lines(r["dry_run"])
    if "interactive" in r:
        out += _interactive_lines(r["interactive"])
    if r.get("interactive_lsl"):
        out += _lsl_lines(r["interactive"], r["interactive_lsl"])
    out += _actuation_lines(r.get("actuation", {}))
    out += _budget_lines(r["budget"])
    return "\n".join(out)


def _actuation_lines(act: Mapping[str, Any]) -> list[str]:
    if not act:
        return []
    out = [
        "",
        "Closed loop by drive (ms of wall time per simulated second; manual + trajectory)",
        f"{'system':<16} {'direct':>8} {'hydraulic':>10} {'hyd/dir':>8}",
    ]
    for name, x in act.items():
        out.append(
            f"{name:<16} {_f(x['direct']['loop_ms_per_sim_s'], '.1f'):>8} "
            f"{_f(x['hydraulic']['loop_ms_per_sim_s'], '.1f'):>10} "
            f"{_f(x['hydraulic_over_direct'], '.2f'):>8}"
        )
    return out


def _host_lines(m: Mapping[str, Any]) -> list[str]:
    v = m["versions"]
    return [
        f"atvs bench — {m['date']} · {m['cpu']} · {m['cpu_count']} CPUs · Python {m['python']} · "
        f"numpy {v['numpy']} · mujoco {v['mujoco']} · pymunk {v['pymunk']} · "
        f"load {_f(m['load_average'][0], '.2f') if m['load_average'] else '—'}",
    ]


def _loop_lines(loops: Mapping[str, Any]) -> list[str]:
    out = [
        "",
        "Raw engine vs closed loop (ms of wall time per simulated second; × = real-time factor)",
        f"{'system':<16} {'mode':<11} {'raw':>8} {'loop':>8} {'loop ×':>8} {'loop/raw':>9}"
        "   phases (ms per sim s)",
    ]
    for name, sys_r in loops.items():
        rows = [*sys_r["modes"].items(), ("all modes", sys_r["all_modes"])]
        for mode, x in rows:
            ph = x["phases_ms_per_sim_s"]
            out.append(
                f"{name:<16} {mode:<11} {_f(x['raw_ms_per_sim_s']):>8} "
                f"{_f(x['loop_ms_per_sim_s']):>8} {_f(x['loop_realtime_factor']):>8} "
                f"{_f(x['loop_over_raw'], '.2f'):>9}   "
                + " ".join(f"{k[:4]} {_f(ph[k])}" for k in PHASES)
            )
        frac = sys_r["all_modes"]["phases_fraction"]
        out.append(f"{'':<16} phase split: " + ", ".join(f"{k} {frac[k]:.0%}" for k in PHASES))
    return out


def _recording_lines(recording: Mapping[str, Any]) -> list[str]:
    out = [
        "",
        "Recording (same trial, recorder on vs off, in CPU time, medians of "
        f"{_pairs(recording)} alternating pairs; overhead: the median pair's) and rerun "
        "export (wall)",
        f"{'system':<16} {'trial s':>7} {'off ms/s':>9} {'on ms/s':>8} {'parquet s':>9} "
        f"{'overhead':>9} {'rerun s':>8} {'per 60 s':>9} {'MB/min':>7}",
    ]
    for name, x in recording.items():
        out.append(
            f"{name:<16} {_f(x['seconds'], 'g'):>7} {_f(x['loop_off_ms_per_sim_s']):>9} "
            f"{_f(x['loop_on_ms_per_sim_s']):>8} {_f(x['parquet_close_s'], '.3f'):>9} "
            f"{_f(100 * x['overhead_fraction'], '.1f') + ' %':>9} "
            f"{_f(x['rerun_export_s'], '.3f'):>8} {_f(x['rerun_export_s_per_60s'], '.3f'):>9} "
            f"{_f(x.get('parquet_mb_per_min'), '.2f'):>7}"
        )
    return out


def _pairs(recording: Mapping[str, Any]) -> str:
    """The pairs the recording section ran (results before they were counted: best of N)."""
    counts = {x.get("pairs") for x in recording.values()}
    return "?" if None in counts else "/".join(str(c) for c in sorted(counts))


def _automation_lines(auto: Mapping[str, Any]) -> list[str]:
    out = [
        "",
        "Automation: one autonomous cycle against its lower bound (time-optimal joint-space "
        "moves, same limits, no obstacles)",
        f"{'system':<16} {'cycle s':>7} {'bound s':>7} {'ratio':>6} {'goal':>5} "
        f"{'swing°':>7} {'last 1 s°':>9} {'re-plan p50/p99 ms':>19} {'CPU p50/p99':>13} "
        f"{'period':>7} {'step p99 µs':>11}",
    ]
    for name, x in auto.items():
        rp = x["replan_ms"]
        cp = x.get("replan_cpu_ms", {"p50": math.nan, "p99": math.nan})
        out.append(
            f"{name:<16} {_f(x['cycle_s'], '.2f'):>7} {_f(x['bound_s'], '.2f'):>7} "
            f"{_f(x['ratio'], '.2f'):>6} {'≤' + format(x['goal_ratio'], 'g'):>5} "
            f"{_f(x['swing_deg'], '.2f'):>7} {_f(x['swing_last_s_deg'], '.2f'):>9} "
            f"{_f(rp['p50'], '.2f') + ' / ' + _f(rp['p99'], '.2f'):>19} "
            f"{_f(cp['p50'], '.2f') + ' / ' + _f(cp['p99'], '.2f'):>13} "
            f"{_f(x['period_ms'], 'g') + ' ms':>7} {_f(x['step_us']['p99'], '.0f'):>11}"
        )
    return out


def _dry_run_lines(d: Mapping[str, Any]) -> list[str]:
    out = [
        "",
        f"Dry run ({d['participants']} simulated participants × pilot conditions × "
        f"{d['measured_trials']} trial, time limit {d['time_limit']:g} s)",
        f"{'system':<16} {'jobs':>7} {'trials':>6} {'wall s':>7} {'trials/min':>10} "
        f"{'sim s/s':>8} {'speed-up':>8} {'CPU ms/sim s':>12}",
    ]
    for name, x in d["systems"].items():
        for jobs, y in x["jobs"].items():
            out.append(
                f"{name:<16} {jobs:>7} {y['trials']:>6} {_f(y['seconds']):>7} "
                f"{_f(y['trials_per_min']):>10} {_f(y['sim_s_per_wall_s'], '.2f'):>8} "
                f"{_f(y['speedup'], '.2f'):>8} {_f(1e3 * y['cpu_s_per_sim_s']):>12}"
            )
    p = d["pilot"]
    out.append(
        f"pilot estimate: {p['trials']} trials, ≤ {p['sim_s_upper'] / 3600:.1f} simulated h → "
        f"{p['estimate_s'] / 60:.1f} min with {p['jobs']} jobs; overall speed-up "
        f"{d['speedup']:.2f}×"
    )
    if d.get("cluster"):
        c = d["cluster"]
        over = ", ".join(f"{100 * v:+.1f} % at {n}" for n, v in c["overhead"].items())
        out.append(
            f"Dask --cluster local:N against --jobs N: {over}; speed-up with "
            f"{c['workers']} workers {c['speedup']:.2f}×"
        )
    if d.get("baseline"):
        b = d["baseline"]
        per = "; ".join(
            f"{name} {1e3 * x['this']['cpu_s_per_sim_s']:.1f} / "
            f"{1e3 * x['base']['cpu_s_per_sim_s']:.1f} = {x['cpu_ratio']:.2f}× "
            f"(speed {100 * x['speed_change']:+.1f} %)"
            for name, x in b["systems"].items()
        )
        out.append(
            f"against {b['tree']} ({b['jobs']} job, {b['repeat']} alternating run(s) per tree), "
            f"CPU ms per simulated s this / old: {per}; issue 15: speed falls ≤ 20 %"
        )
    return out


def _interactive_lines(interactive: Mapping[str, Any]) -> list[str]:
    out = [
        "",
        "Interactive loop (runner + PygameDisplay, SDL dummy video, real-time clock)",
        f"{'system':<16} {'s':>4} {'frames':>6} {'p50 ms':>7} {'p95 ms':>7} {'p99 ms':>7} "
        f"{'drift ms/min':>12} {'late':>5} {'host pauses':>12} {'latency':>8} "
        f"{'guidance':>9}  view",
    ]
    for name, x in interactive.items():
        fm = x["frame_ms"]
        out.append(
            f"{name:<16} {_f(x['seconds'], '.0f'):>4} {x['frames']:>6} {_f(fm['p50'], '.2f'):>7} "
            f"{_f(fm['p95'], '.2f'):>7} {_f(fm['p99'], '.2f'):>7} "
            f"{_f(x['drift_ms_per_min'], '.3f'):>12} {x['late_steps']:>5} {_pauses(x):>12} "
            f"{_f(x['latency_periods'], 'd'):>8} "
            f"{'every' if x['guidance_updated_every_period'] else 'STALE':>9}  {x['view'][:40]}"
        )
    return out


def _lsl_lines(off: Mapping[str, Any], on: Mapping[str, Any]) -> list[str]:
    """The interactive trial without and with the LSL outlets (a recorder connected)."""
    out = [
        "",
        "Interactive loop, LSL outlets off vs on (a recorder process connected)",
        f"{'system':<16} {'p99 ms off':>10} {'p99 ms on':>10} {'drift off':>10} "
        f"{'drift on':>9} {'late off':>8} {'late on':>8} {'received':>14}",
    ]
    for name, x in on.items():
        y = off.get(name)
        if y is None:
            continue
        got = x.get("lsl_received") or {}
        received = f"{got.get('samples', '—')}/{x['steps']}"
        out.append(
            f"{name:<16} {_f(y['frame_ms']['p99'], '.2f'):>10} "
            f"{_f(x['frame_ms']['p99'], '.2f'):>10} "
            f"{_f(y['drift_ms_per_min'], '.3f'):>10} {_f(x['drift_ms_per_min'], '.3f'):>9} "
            f"{y['late_steps']:>8} {x['late_steps']:>8} {received:>14}"
        )
    return out


def _budget_lines(goals: list[Mapping[str, Any]]) -> list[str]:
    out = ["", "Budget"]
    for g in goals:
        met = {True: "met   ", False: "MISSED", None: "n/a   "}[g["met"]]
        value = (
            ("yes" if g["measured"] else "no")
            if g["better"] == "true"
            else (f"{_f(g['measured'], '.2f')}{g['unit']}")
        )
        note = f" ({g['note']})" if g["note"] else ""
        out.append(f"  {met}  {g['goal']}: {value}{note}")
    return out


def _pauses(x: Mapping[str, Any]) -> str:
    """Host pauses before the run: per minute and the longest (absent in older results)."""
    h = x.get("host_pauses")
    if not h:
        return "—"
    return f"{h['pauses_per_minute']:.0f}/min ≤{h['longest_ms']:.0f}ms"


def _jsonable(x: Any) -> Any:
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return _jsonable(x.item())
    return x


def write_json(results: Mapping[str, Any], path: str | Path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_jsonable(results), indent=1, allow_nan=False) + "\n")
