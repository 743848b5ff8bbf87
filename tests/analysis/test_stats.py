"""Mode comparisons on the synthetic study, whose true effects are known."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis import stats
from analysis.load import load_study
from analysis.plan import AnalysisPlan
from analysis.table import build_trial_table
from tests.analysis.synthetic import MODE_TIME, MODES


@pytest.fixture(scope="module")
def table(clean_study: Path) -> pd.DataFrame:
    return build_trial_table(load_study(clean_study)).table


def test_table_has_one_row_per_trial_with_design_columns(table: pd.DataFrame):
    assert len(table) == 42
    assert (table.loc[table["practice"], "excluded"] == "practice").all()
    assert (table.loc[~table["practice"], "excluded"] == "").all()
    assert {"participant", "system", "mode", "order_position", "index"} <= set(table.columns)


def test_mixed_model_recovers_the_planted_mode_effect(table: pd.DataFrame):
    plan = AnalysisPlan(contrasts="all_pairs")
    cmp = stats.compare_modes(table, "completion_time", modes=list(MODES), plan=plan)
    assert cmp.n_participants == 6 and cmp.n_trials == 36 and cmp.n_excluded == 6
    assert cmp.fit is not None and cmp.metric.kind == "time"
    pairs = cmp.fit.contrasts.set_index(["a", "b"])
    for a, b in [("manual", "blending"), ("manual", "trajectory"), ("blending", "trajectory")]:
        true = MODE_TIME[b] - MODE_TIME[a]
        est, low, high = pairs.loc[(a, b), ["estimate", "ci_low", "ci_high"]]
        # participants' pace varies ±5 %, so the estimate is within 10 % of the truth
        assert est == pytest.approx(true, rel=0.1)
        assert low < est < high
        assert pairs.loc[(a, b), "p"] < 1e-4
    # between-cell df: 6 × 3 cells − 6 participants − 2 mode terms − 1 (order position)
    assert (pairs["df"] == 9).all()
    rows = stats.contrast_table([cmp], plan)
    assert (rows["family"] == "primary").all() and (rows["p_holm"] >= rows["p"]).all()
    assert set(rows["verdict"]) == {
        "blending better than manual",
        "trajectory better than manual",
        "trajectory better than blending",
    }


def test_rank_route_with_six_participants(table: pd.DataFrame):
    cmp = stats.compare_modes(table, "completion_time", modes=list(MODES))
    w = cmp.robustness
    assert w is not None and (w["n"] == 6).all() and len(w) == 2  # vs the reference
    # all 6 differences negative: exact two-sided p = 2/2⁶
    assert np.allclose(w["p"], 2 / 64)
    assert (w["rank_biserial"] == -1.0).all()
    wide = table.loc[table["excluded"] == ""].pivot_table(
        index="participant", columns="mode", values="completion_time"
    )
    # every participant is fastest with trajectory and slowest with manual: ranks are
    # the same in all 6 blocks, so Friedman χ² = n(k−1) = 12, p = exp(−6)
    assert stats.friedman(wide[list(MODES)]) == pytest.approx(
        {"chi2": 12.0, "df": 2.0, "p": np.exp(-6.0)}
    )


def test_too_few_participants_says_so_instead_of_a_p(table: pd.DataFrame):
    two = table.loc[table["participant"].isin(["P01", "P02"])]
    cmp = stats.compare_modes(two, "completion_time", modes=list(MODES))
    assert cmp.fit is None
    assert "model not fitted: 2 participant(s)" in " ".join(cmp.notes)
    assert cmp.robustness["p"].isna().all()  # fewer than 6 pairs: no Wilcoxon p


def test_constant_metric_is_not_tested(table: pd.DataFrame):
    cmp = stats.compare_modes(table, "logs_delivered", modes=list(MODES))
    assert cmp.fit is None
    assert any("same value in every trial" in n for n in cmp.notes)


def test_order_balance_of_a_rotation_design(table: pd.DataFrame):
    balance = stats.order_balance(table)
    # 6 participants, 3 rotations: every mode twice at every position
    assert balance.shape == (3, 3) and (balance.to_numpy() == 2).all()
    assert stats.is_balanced(balance)
    assert not stats.is_balanced(pd.DataFrame([[2, 1], [1, 2]]))


def test_cohen_dz_known_value():
    assert stats.cohen_dz(np.array([1.0, 2.0, 3.0])) == pytest.approx(2.0)
