"""`atvs power`: power of the primary tests by simulation, against closed forms."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from analysis.catalogue import METRICS
from analysis.models import ModelFit
from analysis.power import PowerTask, main, parse_counts, run_task, run_tasks

SIGMA = 1.0  # trial SD; one trial per participant and mode, so the paired SD is √2 σ


def _paired_design(n: int = 6) -> pd.DataFrame:
    """Two modes, one trial each, everybody in the same order (so order is confounded
    with mode and left out): the mixed model is then exactly the paired t test."""
    rows = [
        dict(participant=f"P{i}", mode=m, order_position=k + 1, repetition=1.0, fitted_fixed=0.0)
        for i in range(n)
        for k, m in enumerate(("manual", "guidance"))
    ]
    return pd.DataFrame(rows)


def _task(participants: int, effect: float, sims: int, seed: int = 3) -> PowerTask:
    fit = ModelFit(
        model="",
        contrasts=pd.DataFrame(),
        mode_estimates=pd.DataFrame(),
        variances={"participant": 0.5, "participant_x_mode": float("nan"), "residual": SIGMA**2},
        baseline={"Intercept": 0.0},
    )
    return PowerTask(
        METRICS["path_dev_rms"], _paired_design(), fit, ("manual", "guidance"),
        (("manual", "guidance"),), {"manual": 0.0, "guidance": effect}, 0.05,
        participants, sims, seed,
    )  # fmt: skip


def paired_t_power(n: int, effect: float, alpha: float = 0.05) -> float:
    """Two-sided power of the paired t test: noncentral t with n − 1 df."""
    df, ncp = n - 1, effect / (np.sqrt(2) * SIGMA) * np.sqrt(n)
    crit = sps.t.ppf(1 - alpha / 2, df)
    return float(sps.nct.sf(crit, df, ncp) + sps.nct.cdf(-crit, df, ncp))


@pytest.mark.slow
@pytest.mark.parametrize("participants", [6, 10, 16])
def test_power_matches_the_noncentral_t_power_of_the_paired_test(participants: int):
    from statsmodels.stats.proportion import proportion_confint

    sims = 200
    hits = run_task(_task(participants, effect=1.0, sims=sims))[:, 0]
    low, high = proportion_confint(int(hits.sum()), sims, method="wilson", alpha=0.01)
    assert low <= paired_t_power(participants, 1.0) <= high


@pytest.mark.slow
def test_power_at_zero_effect_is_the_false_positive_rate():
    hits = run_task(_task(12, effect=0.0, sims=300))[:, 0]
    assert 0.01 <= hits.mean() <= 0.09


@pytest.mark.slow
def test_power_rises_with_participants_and_with_effect():
    by_n = [run_task(_task(n, effect=0.8, sims=60)).mean() for n in (4, 8, 16)]
    by_effect = [run_task(_task(8, effect=d, sims=60)).mean() for d in (0.4, 0.8, 1.6)]
    assert by_n == sorted(by_n) and by_n[0] < by_n[-1]
    assert by_effect == sorted(by_effect) and by_effect[0] < by_effect[-1]


def test_same_seed_same_power_for_any_number_of_jobs():
    tasks = [_task(n, effect=1.0, sims=6) for n in (4, 6)]
    one, two = run_tasks(tasks, 1, False), run_tasks(tasks, 2, False)
    assert one.keys() == two.keys()
    assert all(np.array_equal(one[k], two[k]) for k in one)


def test_participant_ranges():
    assert parse_counts("6:24:6") == [6, 12, 18, 24]
    assert parse_counts("8,12,24") == [8, 12, 24]
    for bad in ("48:6", "2:10:2", "x", "12,8", "6:24:0"):
        with pytest.raises(ValueError):
            parse_counts(bad)


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--participants", "48:6"], "--participants '48:6'"),
        (["--effect", "warp=-3"], "'warp' is not a contrast against the reference"),
        (["--effect", "trajectory=fast"], "'fast' is not a number"),
    ],
)
def test_bad_input_gets_one_line_and_exit_2(clean_study: Path, extra, words, capsys):
    assert main([str(clean_study), "--sims", "2", "--no-progress", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err and "Traceback" not in err


def test_a_folder_without_trials_is_refused(tmp_path: Path, capsys):
    assert main([str(tmp_path), "--sims", "2"]) == 2
    assert str(tmp_path) in capsys.readouterr().err


def test_power_report_on_a_recorded_study(clean_study: Path, tmp_path: Path, capsys):
    out = tmp_path / "power"
    args = [str(clean_study), "--participants", "4,6", "--sims", "4", "--report", str(out)]
    assert main([*args, "--no-progress"]) == 0
    assert "n for 80%" in capsys.readouterr().out
    power = pd.read_csv(out / "power.csv")
    assert set(power["participants"]) == {4, 6} and power["simulated"].all()
    page = (out / "power.html").read_text(encoding="utf-8")
    assert "Simulated participants" in page and (out / "plots" / "power.png").is_file()
