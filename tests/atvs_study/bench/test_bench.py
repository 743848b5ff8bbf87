"""`atvs bench`: the measurement logic, never the speed (no wall-clock thresholds here)."""

import json
import math
import tomllib

import numpy as np
import pytest

from atvs_study.bench.budget import budget
from atvs_study.bench.config import PILOTS, PROTOCOLS_DIR, BenchConfig
from atvs_study.bench.measure import drift_per_minute, end_lag, first_reaction, percentiles
from atvs_study.bench.output import format_table, write_json
from atvs_study.bench.pilot_copies import toml_dumps, write_protocol
from atvs_study.bench.recording_cost import pair_overheads
from atvs_study.bench.run import run_bench
from atvs_study.protocol import load_protocol

# --- helpers on synthetic data ---------------------------------------------------------------


def test_percentiles_of_a_known_sample():
    p = percentiles(np.arange(101.0))
    assert p == pytest.approx({"p50": 50.0, "p95": 95.0, "p99": 99.0})
    assert all(math.isnan(v) for v in percentiles([]).values())


def test_drift_is_the_slope_of_wall_minus_sim_per_minute():
    sim = np.arange(0.0, 60.0, 0.01)
    assert drift_per_minute(sim, sim + 12.3) == pytest.approx(0.0, abs=1e-9)
    # a clock running 10 ppm slow falls 0.6 ms behind per minute
    assert drift_per_minute(sim, 1.00001 * sim) == pytest.approx(6e-4, rel=1e-6)
    # a late first step (then back on time) is an offset, not a drift
    wall = sim.copy()
    wall[0] -= 0.02
    assert abs(drift_per_minute(sim, wall)) < 5e-5  # 0.05 ms per minute
    assert math.isnan(drift_per_minute([1.0], [1.0]))


def test_drift_ignores_late_bursts_that_are_caught_up_but_not_an_accumulating_error():
    sim = np.arange(0.0, 60.0, 0.01)
    # host pauses of 60 ms, caught up over the next six steps, all in the last 20 s: a
    # least-squares line through every step tilts by about 1 ms/min; the clock did not drift
    wall = sim.copy()
    for start in range(4000, 6000, 150):
        wall[start : start + 6] += np.linspace(0.06, 0.01, 6)
    lag = wall - sim
    ds = sim - sim.mean()
    naive = 60.0 * np.dot(ds, lag - lag.mean()) / np.dot(ds, ds)
    assert naive > 5e-4
    assert abs(drift_per_minute(sim, wall)) < 1e-6
    # the same bursts on a clock that really loses 2 ms per minute: the drift is still seen
    slow = wall + sim * (0.002 / 60.0)
    assert drift_per_minute(sim, slow) == pytest.approx(2e-3, rel=0.02)


def test_end_lag_counts_from_the_anchor():
    assert end_lag([0.0, 1.0, 2.0], [10.0, 11.0, 12.5], 0.0, 10.0) == pytest.approx(0.5)
    assert math.isnan(end_lag([], [], 0.0, 0.0))


def _trace(steps=200, inject=150, delay=0, noise=1e-6, seed=0):
    rng = np.random.default_rng(seed)
    u = np.full((steps, 3), 0.3) + noise * rng.standard_normal((steps, 3))
    u[inject + delay :, 1] += 0.05 * (1 - np.exp(-np.arange(steps - inject - delay) / 3.0) + 0.2)
    return u


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_first_reaction_finds_the_step_where_u_reacts(delay):
    u = _trace(delay=delay)
    assert first_reaction(u, inject=150, quiet_from=100) == 150 + delay


def test_first_reaction_sets_each_joints_floor_apart():
    # joint 0 still settles in the quiet window by more than joint 1's whole reaction
    u = _trace(inject=150, delay=2)
    u[100:, 0] += 0.1 * np.sin(np.arange(100))
    assert first_reaction(u, inject=150, quiet_from=100) == 152


def test_first_reaction_ignores_settling_before_the_quiet_half_and_reports_none():
    u = _trace(inject=150, delay=0)
    u[:, 1] = 0.3
    u[100:120, 0] += np.linspace(0.1, 0.0, 20)  # PID still settling early in the quiet window
    assert first_reaction(u, inject=150, quiet_from=100) is None
    with pytest.raises(ValueError):
        first_reaction(u, inject=100, quiet_from=150)


def test_each_pair_of_recorder_runs_gives_its_own_share_with_the_close_counted_once():
    off, on, close = [10.0, 30.0, 11.0], [12.0, 33.0, 11.0], [0.5, 0.3, 0.0]
    shares = pair_overheads(off, on, close)
    assert shares == pytest.approx([2.5 / 10.0, 3.3 / 30.0, 0.0])
    with pytest.raises(ValueError):  # a pair is two runs: no run left without its other
        pair_overheads(off, on[:2], close[:2])


def test_toml_round_trip_and_the_reduced_protocol(tmp_path):
    source = PROTOCOLS_DIR / PILOTS["loader2d-v1"]
    data = tomllib.loads(source.read_text(encoding="utf-8"))
    assert tomllib.loads(toml_dumps(data)) == data
    path = write_protocol(
        source, tmp_path / "p.toml", time_limit=7.5, measured_trials=2, modes=("guidance",)
    )
    p = load_protocol(path)
    assert p.task.time_limit == 7.5
    assert (p.design.practice_trials, p.design.measured_trials) == (0, 2)
    assert [c.mode for c in p.conditions] == ["guidance"]
    assert p.condition("guidance").param_dict()["force_max"] == 0.6


def test_budget_says_met_and_missed():
    mode = {"loop_realtime_factor": 60.0, "loop_over_raw": 1.2}
    results = {
        "loop": {
            "forwarder830-v1": {
                "modes": {"manual": mode, "guidance": {**mode, "loop_over_raw": 1.6}}
            }
        },
        "interactive": {
            "loader2d-v1": {
                "frame_ms": {"p99": 17.0},
                "drift_ms_per_min": 0.2,
                "guidance_updated_every_period": True,
            }
        },
    }
    by_goal = {g.goal.split(" (")[0]: g for g in budget(results)}
    assert by_goal["forwarder closed loop ≥ 50× real time"].met is True
    ratio = by_goal["forwarder closed loop ≤ 1.5× raw engine"]
    assert (ratio.met, ratio.note, ratio.measured) == (False, "guidance", 1.6)
    assert by_goal["interactive p99 frame time ≤ 16.7 ms"].met is False
    assert by_goal["interactive drift < 1 ms per minute"].met is True
    assert by_goal["guidance force updated every control period"].met is True


# --- the whole run on a tiny configuration ------------------------------------------------------


def _finite_positive(x):
    return isinstance(x, int | float) and math.isfinite(x) and x > 0


@pytest.mark.slow  # the whole bench, every section (about 40 s)
@pytest.mark.filterwarnings("ignore::UserWarning:glfw")  # no OpenGL here: the 2D fallback
def test_tiny_bench_has_every_section_with_finite_positive_numbers(tmp_path):
    # long on purpose: the one (costly) run, checked section by section
    cfg = BenchConfig(
        modes=("manual", "guidance"),
        loop_seconds=0.2,
        repeat=1,
        record_seconds=0.3,
        dry_participants=1,
        dry_time_limit=0.2,
        interactive_seconds=0.4,
    )
    r = run_bench(cfg, progress=False, workdir=tmp_path)
    assert set(r) == {
        "machine",
        "config",
        "loop",
        "recording",
        "automation",
        "dry_run",
        "interactive",
        "interactive_lsl",
        "actuation",
        "budget",
    }
    assert set(r["automation"]) == {"loader2d-v1", "forwarder830-v1"}
    assert all(_finite_positive(x["ratio"]) for x in r["automation"].values())
    m = r["machine"]
    assert m["cpu_count"] >= 1 and m["python"] and m["date"]
    assert all(m["versions"][k] for k in ("numpy", "mujoco", "pymunk"))
    systems = {"loader2d-v1", "forwarder830-v1"}
    assert set(r["loop"]) == set(r["recording"]) == set(r["interactive"]) == systems
    for name in systems:
        loop = r["loop"][name]
        assert set(loop["modes"]) == {"manual", "guidance"}
        for x in [*loop["modes"].values(), loop["all_modes"]]:
            for key in ("raw_ms_per_sim_s", "loop_ms_per_sim_s", "loop_realtime_factor"):
                assert _finite_positive(x[key]), (name, key, x[key])
            assert _finite_positive(x["loop_over_raw"])
            assert set(x["phases_ms_per_sim_s"]) == {
                "sense",
                "input",
                "tasks",
                "control",
                "actuate",
                "physics",
                "record",
            }
            assert all(_finite_positive(v) for v in x["phases_ms_per_sim_s"].values())
        assert sum(loop["all_modes"]["phases_fraction"].values()) == pytest.approx(1.0)
        rec = r["recording"][name]
        for key in (
            "loop_off_ms_per_sim_s",
            "loop_on_ms_per_sim_s",
            "parquet_close_s",
            "rerun_export_s",
            "rrd_bytes",
            "parquet_bytes",
            "parquet_mb_per_min",
        ):
            assert _finite_positive(rec[key]), (name, key)
        assert rec["rows"] == 30
        assert rec["statistic"] == "median" and rec["pairs"] == cfg.record_pairs == 6
        assert len(rec["pair_overheads"]) == cfg.record_pairs
        middle = sorted(rec["pair_overheads"])[2:4]  # of 6: the median is their mean
        assert rec["overhead_fraction"] == pytest.approx(sum(middle) / 2)
        dry = r["dry_run"]["systems"][name]
        for jobs in ("1", "2", "local:1", "local:2"):
            row = dry["jobs"][jobs]
            assert row["trials"] == row["planned"] == 6
            assert _finite_positive(row["trials_per_min"]) and _finite_positive(row["speedup"])
            # CPU of the run (pool workers and Dask workers included) per simulated second
            assert _finite_positive(row["cpu_s"]) and _finite_positive(row["sim_s"])
            assert row["cpu_s_per_sim_s"] == pytest.approx(row["cpu_s"] / row["sim_s"])
        assert dry["pilot_trials"] == 12 * 6 * 5
        act = r["actuation"][name]  # the same trials on both drives, side by side
        for actuators in ("direct", "hydraulic"):
            assert _finite_positive(act[actuators]["loop_ms_per_sim_s"]), (name, actuators)
        assert _finite_positive(act["hydraulic_over_direct"])
        inter = r["interactive"][name]
        assert inter["steps"] == 40
        assert all(_finite_positive(v) for v in inter["frame_ms"].values())
        assert math.isfinite(inter["drift_ms_per_min"])
        assert inter["latency_periods"] == 0  # input and PID output in the same period
        assert inter["guidance_updated_every_period"] is True
        assert inter["guidance_acts"] == 40
        with_lsl = r["interactive_lsl"][name]  # the same trial, the recorder took every step
        assert with_lsl["steps"] == 40 and with_lsl["lsl_received"]["samples"] == 40
        assert math.isfinite(with_lsl["drift_ms_per_min"])
    assert _finite_positive(r["dry_run"]["speedup"])
    assert _finite_positive(r["dry_run"]["pilot"]["estimate_s"])
    # every goal is judged from the numbers measured above, by its own rule
    jobs = r["dry_run"]["pilot"]["jobs"]
    goals = {g["goal"].split(" (")[0]: g for g in r["budget"]}
    assert set(goals) == {
        "forwarder closed loop ≥ 50× real time",
        "forwarder closed loop ≤ 1.5× raw engine",
        "loader2d closed loop ≥ 200× real time",
        "loader2d closed loop ≤ 2× raw engine",
        "pilot dry run",
        f"dry run speed-up with {jobs} jobs ≥ 1.8×",
        "Dask overhead ≤ 5 % at equal workers",
        "Dask speed-up with 2 workers ≥ 1.8×",
        "interactive p99 frame time ≤ 16.7 ms",
        "interactive drift < 1 ms per minute",
        "guidance force updated every control period",
        "interactive p99 frame time with LSL on ≤ 16.7 ms",
        "interactive drift with LSL on < 1 ms per minute",
        "the LSL recorder received every control step",
        "forwarder recorder overhead ≤ 10 %",
        "forwarder samples ≤ 0.5 MB per simulated minute",
        "loader2d recorder overhead ≤ 10 %",
        "loader2d samples ≤ 0.5 MB per simulated minute",
    }
    for name in systems:
        short = name.split("-")[0].rstrip("0123456789")
        size = goals[f"{short} samples ≤ 0.5 MB per simulated minute"]
        rec = r["recording"][name]
        assert size["measured"] == pytest.approx(rec["parquet_bytes"] / 1e6 * 60 / rec["seconds"])
        assert size["met"] is (size["measured"] <= 0.5)
    fwd = r["loop"]["forwarder830-v1"]["modes"]
    realtime = goals["forwarder closed loop ≥ 50× real time"]
    assert realtime["measured"] == min(m["loop_realtime_factor"] for m in fwd.values())
    assert realtime["met"] is (realtime["measured"] >= 50.0)
    over_raw = goals["forwarder closed loop ≤ 1.5× raw engine"]
    assert over_raw["measured"] == max(m["loop_over_raw"] for m in fwd.values())
    assert over_raw["met"] is (over_raw["measured"] <= 1.5)
    drift = goals["interactive drift < 1 ms per minute"]
    assert drift["measured"] == max(abs(r["interactive"][n]["drift_ms_per_min"]) for n in systems)
    assert drift["met"] is (drift["measured"] < 1.0)
    speedup = goals[f"dry run speed-up with {jobs} jobs ≥ 1.8×"]
    assert speedup["measured"] == r["dry_run"]["speedup"]
    assert speedup["met"] is (speedup["measured"] >= 1.8)
    cluster = r["dry_run"]["cluster"]
    overhead = goals["Dask overhead ≤ 5 % at equal workers"]
    assert overhead["measured"] == 100.0 * max(cluster["overhead"].values())
    assert set(cluster["overhead"]) == {"1", "2"}
    assert goals["Dask speed-up with 2 workers ≥ 1.8×"]["measured"] == cluster["speedup"]
    assert goals["guidance force updated every control period"]["met"] is True
    table = format_table(r)
    assert "Budget" in table and "guidance" in table and "LSL outlets off vs on" in table
    write_json(r, tmp_path / "bench.json")
    assert json.loads((tmp_path / "bench.json").read_text())["loop"].keys() == systems


def test_the_automation_section_measures_one_cycle_against_the_sum_of_its_bounds():
    import sims
    from atvs_study.bench.automation import bench_automation, swing_angle
    from atvs_study.bench.config import Progress
    from atvs_study.bench.output import _automation_lines

    assert swing_angle(np.zeros(3), np.array([0.0, 0.0, -1.0])) == pytest.approx(0.0)
    assert swing_angle(np.zeros(3), np.array([1.0, 0.0, -1.0])) == pytest.approx(45.0)
    r = bench_automation(sims.make("loader2d-v1"), BenchConfig(), Progress(1, enabled=False))
    assert r["completed"]
    assert [b["state"] for b in r["bounds"]] == ["to_pick", "grab", "to_place"]
    assert r["bound_s"] == pytest.approx(sum(b["s"] for b in r["bounds"]))
    assert r["ratio"] == pytest.approx(r["cycle_s"] / r["bound_s"])
    assert r["replans"] > 0 and math.isfinite(r["replan_ms"]["p99"])
    # CPU time of the same re-plans: never more than their wall time (one thread)
    assert 0 < r["replan_cpu_ms"]["p50"] <= r["replan_ms"]["p50"] * 1.05 + 0.05
    assert r["period_ms"] == pytest.approx(10.0)
    assert r["replan_fits_period"] == (r["replan_ms"]["p99"] <= r["period_ms"])
    assert math.isfinite(r["swing_deg"]) and math.isfinite(r["swing_last_s_deg"])
    line = _automation_lines({"loader2d-v1": r})[-1]
    assert line.startswith("loader2d-v1") and f"{r['ratio']:.2f}" in line


def test_the_pilot_forwarders_cycle_meets_the_issue_24_goal():
    """The default cycle_version (11; on the forwarder as 10) on the pilot's hydraulic
    forwarder: 23.39 s against a bound of 19.75 s (1.18x; 8: 26.55 s, 1.34x)."""
    import sims
    from atvs_study.bench import automation
    from atvs_study.bench.config import Progress
    from atvs_study.bench.run import pilot_system_options

    cfg = BenchConfig()
    name = "forwarder830-v1"
    system = sims.make(name, **pilot_system_options(name, cfg))
    assert system.spec.actuators == "hydraulic"
    r = automation.bench_automation(system, cfg, Progress(1, enabled=False))
    assert r["completed"] and r["ratio"] <= automation.GOAL_RATIO


def test_the_forwarders_cycle_on_the_direct_motors_meets_the_issue_24_goal():
    """The default cycle_version (11; on the forwarder as 10) on the direct motors: 24.32 s
    against 19.61 s (1.24x; 8: 26.91 s, 1.37x)."""
    import sims
    from atvs_study.bench import automation
    from atvs_study.bench.config import Progress

    system = sims.make("forwarder830-v1")
    r = automation.bench_automation(system, BenchConfig(), Progress(1, enabled=False))
    assert r["completed"] and r["ratio"] <= automation.GOAL_RATIO


def _bench_version(monkeypatch, actuators: str, version: int) -> dict:
    """The bench's automation section on the pilot's forwarder with ``actuators``, its
    automated condition forced to ``cycle_version`` = ``version``."""
    import sims
    from atvs_study.bench import automation
    from atvs_study.bench.config import Progress
    from atvs_study.bench.run import pilot_system_options

    cfg = BenchConfig()
    pilot_condition = automation.condition

    def condition(pilot, name):
        c, params = pilot_condition(pilot, name)
        return c, {**params, "cycle_version": version}

    opts = {**pilot_system_options("forwarder830-v1", cfg), "actuators": actuators}
    if actuators != "hydraulic":
        opts.pop("hydraulic_tuning", None)
    system = sims.make("forwarder830-v1", **opts)
    with monkeypatch.context() as patch:  # undone after each run: the next wraps the original
        patch.setattr(automation, "condition", condition)
        return automation.bench_automation(system, cfg, Progress(1, enabled=False))


@pytest.mark.parametrize("actuators", ["hydraulic", "direct"])
def test_version_10_meets_the_issue_24_goal_on_both_drives(monkeypatch, actuators):
    """cycle_version 10: the legs change speed over one swing period instead of
    ramping the acceleration over one (`time_path`'s ``one_period``), and the held log is
    counted inside the claws' reach (`WorkCycle._held_depth`). Against the same bound
    (its definition unchanged: version 8's cycle has the same bound within 0.5 %) the
    pilot's forwarder is within the 1.3x goal on both drives (8: 1.34x and 1.37x), with
    less swing at the release than version 1 (1.50 deg on the direct motors)."""
    from atvs_study.bench import automation

    old, new = (_bench_version(monkeypatch, actuators, v) for v in (8, 10))
    assert old["completed"] and new["completed"]
    assert old["ratio"] > automation.GOAL_RATIO  # version 8 misses it
    assert new["bound_s"] == pytest.approx(old["bound_s"], rel=0.005)
    assert new["ratio"] <= automation.GOAL_RATIO
    assert new["swing_deg"] < 1.5
    assert new["replan_cpu_ms"]["p99"] <= new["period_ms"]


def test_the_forwarders_cycle_on_the_direct_motors_beats_version_1_which_stays(monkeypatch):
    """Issue 24: on the direct motors (eqs. 5.5/5.6) the forwarder's autonomous cycle is
    shorter, with less residual swing at the release, than the cycle before
    (``cycle_version = 1``), which still runs as it did (32.67 s, the bench before the
    change)."""
    import sims
    from atvs_study.bench import automation
    from atvs_study.bench.config import Progress

    def run() -> dict:
        system = sims.make("forwarder830-v1")
        return automation.bench_automation(system, BenchConfig(), Progress(1, enabled=False))

    r = run()
    assert r["completed"] and r["mode_params"]["cycle_version"] == 11
    pilot_condition = automation.condition

    def version_1(pilot, name):
        c, params = pilot_condition(pilot, name)
        return c, {**params, "cycle_version": 1}

    monkeypatch.setattr(automation, "condition", version_1)
    old = run()
    assert old["cycle_s"] == pytest.approx(32.67, abs=1e-6)
    assert r["cycle_s"] < old["cycle_s"] and r["swing_deg"] < old["swing_deg"]
    assert r["swing_last_s_deg"] < old["swing_last_s_deg"]


@pytest.mark.parametrize("actuators", ["direct", "hydraulic"])
def test_the_swing_is_damped_while_the_log_is_lowered(monkeypatch, actuators):
    """cycle_version 7 against 6 (the same paths): the tip following the grapple's swing
    while the log is lowered into the bunk leaves less swing over the last second before
    the release (6: 2.0 deg on the direct motors, 3.3 on the hydraulic drive, the swing
    the corner into the descent set going)."""
    old, new = (_bench_version(monkeypatch, actuators, v) for v in (6, 7))
    assert old["completed"] and new["completed"]
    assert new["swing_last_s_deg"] < 0.75 * old["swing_last_s_deg"]
    assert new["cycle_s"] <= old["cycle_s"] + 0.1  # and it costs no more than a few periods


def _pilot_cycle_to_the_release(actuators: str, version: int) -> dict:
    """The pilot's autonomous forwarder cycle (as the bench runs it) with
    ``cycle_version`` up to the release: the tip, grapple and held log there against the
    to_place leg's end (the place point, above the spot the log is set down on), the
    held log's middle off the grapple, and the swing at the release."""
    import sims
    from atvs_study.bench.automation import swing_angle
    from atvs_study.bench.closed_loop import condition, load_pilot
    from atvs_study.bench.run import pilot_system_options
    from atvs_study.loop import Loop
    from atvs_study.modes import make_arbiter
    from atvs_study.operators.scripted import ScriptedOperator, Segment

    cfg = BenchConfig()
    opts = {**pilot_system_options("forwarder830-v1", cfg), "actuators": actuators}
    if actuators != "hydraulic":
        opts.pop("hydraulic_tuning", None)
    system = sims.make("forwarder830-v1", **opts)
    pilot = load_pilot(system, cfg)
    _, params = condition(pilot, "autonomous")
    system.reset(pilot.scenario, seed=cfg.seed)
    arb = make_arbiter(
        system,
        "autonomous",
        {**params, "cycle_version": version},
        goal=pilot.protocol.task.goal,
        seed=cfg.seed,
    )
    task = arb.task
    start = ScriptedOperator([Segment(start=0.0, end=0.2, buttons=("start",))])
    loop = Loop(system, start, arb, config=pilot.config)
    target, log = None, -1
    for _ in range(round(60.0 / pilot.config.period)):
        rec = loop.step()
        o = rec.obs
        if task.phase == "to_place" and task.leg is not None and o.held:
            target, log = task.leg.target.copy(), o.held[0]
        if task.phase == "release":
            break
    assert task.phase == "release" and target is not None
    return {
        "tip": float(np.hypot(*(o.tip - target)[:2])),
        "grapple": float(np.hypot(*(o.grapple_pos - target)[:2])),
        "log": float(np.hypot(*(o.log_pos[log] - target)[:2])),
        "grip": float(np.hypot(*(o.log_pos[log] - o.grapple_pos)[:2])),
        "swing_deg": swing_angle(o.tip, o.grapple_pos),
    }


def test_the_swing_is_damped_about_the_lean_of_a_log_gripped_off_its_middle():
    """cycle_version 9 against 7 on the hydraulic pilot, whose first log is gripped
    5.8 cm off its middle and so hangs leaning (its centre of mass under the tip): 7
    damped the grapple's offset from plumb, so the tip kept following a lean that was no
    swing and the tracker held it 3.4 cm short of the place point; 9 damps the offset
    from the rest it estimates, and the tip stands on the place point at the release.
    With the tip there and the load's centre of mass under it, the log's middle lies
    between the spot and the grip's offset from it (it is set down by the grip, which the
    aim does not count)."""
    old, new = (
        _pilot_cycle_to_the_release("hydraulic", 7),
        _pilot_cycle_to_the_release("hydraulic", 9),
    )
    assert new["grip"] == pytest.approx(0.058, abs=0.005)  # the off-centre grip
    assert old["tip"] >= 0.03  # version 7: the tip held back by the lean it chased
    assert new["tip"] <= 0.01
    assert new["log"] <= new["grip"]
    assert new["swing_deg"] < old["swing_deg"]  # and less of the lean left at the release


def test_damping_about_the_rest_leaves_no_more_swing_on_the_direct_motors():
    """… and where the log is gripped at its middle (the direct motors' pilot: 2 mm off)
    version 9 leaves no more swing at the release than 7 did (0.26 deg), the tip within
    1.5 cm of the place point (7: 0.5 cm; 9: 1.1 cm, the rest estimate's error across
    the log, where some of the swing comes through it)."""
    old, new = _pilot_cycle_to_the_release("direct", 7), _pilot_cycle_to_the_release("direct", 9)
    assert new["grip"] <= 0.005
    assert new["swing_deg"] <= old["swing_deg"]
    assert new["tip"] <= 0.015


def test_the_dry_run_section_runs_a_baseline_tree_beside_this_one_in_turns(tmp_path):
    """``--baseline``: a throwaway copy of this tree as the old one; both trees ran their
    own pilot copies, alternating, and the ratio is read from their CPU per simulated s."""
    import shutil

    from atvs_study.bench.config import Progress
    from atvs_study.bench.dryrun_throughput import bench_dry_run
    from atvs_study.bench.output import _dry_run_lines
    from atvs_study.bench.trees import THIS_TREE

    old = tmp_path / "old-tree"
    for part in ("atvs_study", "sims", "analysis", "protocols"):  # what a dry run imports
        shutil.copytree(THIS_TREE / part, old / part)
    cfg = BenchConfig(
        systems=("loader2d-v1",),
        repeat=2,
        dry_participants=1,
        dry_time_limit=0.2,
        dry_jobs=(1,),
        dry_cluster=(),
        baseline=old,
    )
    d = bench_dry_run(cfg, tmp_path / "work", Progress(1, enabled=False))
    row = d["systems"]["loader2d-v1"]["jobs"]["1"]
    assert _finite_positive(row["cpu_s_per_sim_s"])
    b = d["baseline"]
    assert (b["tree"], b["this_tree"], b["jobs"]) == (str(old.resolve()), str(THIS_TREE), 1)
    assert b["order"] == ["base", "this", "this", "base"]
    x = b["systems"]["loader2d-v1"]
    for tree, root in (("base", old.resolve()), ("this", THIS_TREE)):
        runs = x[tree]["runs"]
        assert len(runs) == 2
        for run in runs:  # each tree's own package ran, all its trials
            assert run["package"] == str(root / "atvs_study")
            assert run["trials"] == run["planned"] == 6
            assert _finite_positive(run["cpu_s"]) and _finite_positive(run["sim_s"])
        per = sum(r["cpu_s"] for r in runs) / sum(r["sim_s"] for r in runs)
        assert x[tree]["cpu_s_per_sim_s"] == pytest.approx(per)
    assert x["cpu_ratio"] == pytest.approx(
        x["this"]["cpu_s_per_sim_s"] / x["base"]["cpu_s_per_sim_s"]
    )
    assert x["speed_change"] == pytest.approx(1.0 / x["cpu_ratio"] - 1.0)
    (goal,) = [g for g in budget({"dry_run": d}) if "baseline" in g.goal]
    assert goal.measured == pytest.approx(-100.0 * x["speed_change"])
    assert goal.met is (goal.measured <= 20.0)
    assert f"{x['cpu_ratio']:.2f}×" in _dry_run_lines(d)[-1]
