"""The statistics routes against reference data sets with published results.

* Friedman: Hollander & Wolfe (1973), *Nonparametric Statistical Methods*, p. 140ff —
  times of 22 baseball players rounding first base by three methods. The data are printed
  in the example of R's ``friedman.test`` help page (``RoundingTimes``); R reports
  "Friedman chi-squared = 11.143, df = 2, p-value = 0.003805" for them.
* Wilcoxon signed-rank: Hollander & Wolfe (1973), p. 29f — Hamilton depression scale
  factor IV of 9 patients at first (x) and second (y) visit, the example of R's
  ``wilcox.test`` help page; ``wilcox.test(x, y, paired = TRUE, alternative = "greater")``
  gives "V = 40, p-value = 0.01953". The exact value is 10/512: only 10 of the 2⁹ sign
  patterns have a positive rank sum ≥ 40 (checked here by enumeration too).
* Mixed model: the ``dietox`` pig-growth data (R package geepack, shipped with
  statsmodels' test suite as ``regression/tests/results/dietox.csv``) fitted by R lme4
  ``lmer(Weight ~ Time + (1 | Pig), data = dietox)`` (REML): fixed effects 15.723523 and
  6.942505, standard errors 0.78805374 and 0.03338727, residual variance 11.36692,
  Pig variance 40.39395, log-likelihood −2404.775 — the R output recorded in
  statsmodels' ``test_lme.py::TestMixedLM::test_dietox``.
* Holm: the step-down rule of Holm (1979), Scand. J. Statist. 6:65–70, on a hand-computed
  case.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import statsmodels
from numpy.testing import assert_allclose

from analysis import models, stats

ROUNDING_TIMES = np.array(
    [
        [5.40, 5.50, 5.55],
        [5.85, 5.70, 5.75],
        [5.20, 5.60, 5.50],
        [5.55, 5.50, 5.40],
        [5.90, 5.85, 5.70],
        [5.45, 5.55, 5.60],
        [5.40, 5.40, 5.35],
        [5.45, 5.50, 5.35],
        [5.25, 5.15, 5.00],
        [5.85, 5.80, 5.70],
        [5.25, 5.20, 5.10],
        [5.65, 5.55, 5.45],
        [5.60, 5.35, 5.45],
        [5.05, 5.00, 4.95],
        [5.50, 5.50, 5.40],
        [5.45, 5.55, 5.50],
        [5.55, 5.55, 5.35],
        [5.45, 5.50, 5.55],
        [5.50, 5.45, 5.25],
        [5.65, 5.60, 5.40],
        [5.70, 5.65, 5.55],
        [6.30, 6.30, 6.25],
    ]
)
METHODS = ("round_out", "narrow_angle", "wide_angle")

DEPRESSION_X = np.array([1.83, 0.50, 1.62, 2.48, 1.68, 1.88, 1.55, 3.06, 1.30])
DEPRESSION_Y = np.array([0.878, 0.647, 0.598, 2.05, 1.06, 1.29, 1.06, 3.14, 1.29])


def test_friedman_reproduces_hollander_wolfe_rounding_first_base():
    wide = pd.DataFrame(ROUNDING_TIMES, columns=list(METHODS))
    res = stats.friedman(wide)
    assert res["df"] == 2
    assert res["chi2"] == pytest.approx(11.143, abs=5e-4)
    assert res["p"] == pytest.approx(0.003805, abs=5e-7)


def test_compare_modes_robustness_column_is_wilcoxon_on_the_long_form_of_the_same_data():
    from scipy.stats import wilcoxon

    long = pd.DataFrame(
        [
            {"participant": f"p{i}", "mode": mth, "order_position": j + 1, "y": v}
            for i, row in enumerate(ROUNDING_TIMES)
            for j, (mth, v) in enumerate(zip(METHODS, row, strict=True))
        ]
    )
    plan = stats.AnalysisPlan(reference="round_out")
    cmp = stats.compare_modes(long, "y", modes=list(METHODS), plan=plan)
    assert cmp.n_participants == 22
    rob = cmp.robustness.set_index("b")
    for j, method in enumerate(METHODS[1:], start=1):
        ref = wilcoxon(ROUNDING_TIMES[:, j], ROUNDING_TIMES[:, 0])
        assert rob.loc[method, "p"] == pytest.approx(ref.pvalue)


def test_wilcoxon_reproduces_hollander_wolfe_depression_example():
    from scipy.stats import wilcoxon

    res = wilcoxon(DEPRESSION_X, DEPRESSION_Y, alternative="greater")
    assert res.statistic == 40
    assert res.pvalue == pytest.approx(0.01953, abs=5e-6)
    # independent check of the exact tail: enumerate all sign patterns of ranks 1..9
    ranks = np.arange(1, 10)
    tail = sum(
        1
        for signs in itertools.product((0, 1), repeat=9)
        if ranks[np.array(signs, dtype=bool)].sum() >= 40
    )
    assert tail == 10 and res.pvalue == pytest.approx(tail / 2**9)


def test_wilcoxon_pairs_two_sided_p_and_rank_biserial_on_depression_data():
    wide = pd.DataFrame({"first": DEPRESSION_X, "second": DEPRESSION_Y})
    out = stats.wilcoxon_pairs(wide, seed=1)
    row = out.iloc[0]
    # two-sided exact p is twice the one-sided 10/512; scipy's W is min(T+, T−) = 5
    assert row["W"] == 5 and row["p"] == pytest.approx(20 / 512)
    # Kerby's simple difference (T+ − T−)/(T+ + T−) for second − first: (5 − 40)/45
    assert row["rank_biserial"] == pytest.approx(-35 / 45)
    diff = DEPRESSION_Y - DEPRESSION_X
    assert row["mean_diff"] == pytest.approx(diff.mean())
    assert row["dz"] == pytest.approx(diff.mean() / diff.std(ddof=1))
    assert row["mean_low"] < row["mean_diff"] < row["mean_high"]
    again = stats.wilcoxon_pairs(wide, seed=1).iloc[0]
    assert again["mean_low"] == row["mean_low"]  # seeded: reproducible


def _dietox() -> pd.DataFrame:
    path = Path(statsmodels.__file__).parent / "regression/tests/results/dietox.csv"
    if not path.is_file():
        pytest.skip(f"statsmodels without its test data: {path}")
    return pd.read_csv(path)


def test_fit_mixed_reproduces_lme4_on_dietox():
    data = _dietox()
    result, _ = models.fit_mixed(data, "Weight ~ Time", "Pig")
    # the R values carry 7–8 significant digits; the tight optimiser matches them to 1e-6
    assert_allclose(result.fe_params, [15.723523, 6.942505], rtol=1e-6)
    assert_allclose(result.bse[:2], [0.78805374, 0.03338727], rtol=1e-6)
    assert result.scale == pytest.approx(11.36692, rel=1e-6)
    assert float(np.asarray(result.cov_re).squeeze()) == pytest.approx(40.39395, rel=1e-6)
    assert result.llf == pytest.approx(-2404.775, rel=1e-6)


def test_holm_step_down():
    # sorted p 0.01, 0.03, 0.04 → ×3, ×2, ×1 = 0.03, 0.06, 0.04 → monotone 0.03, 0.06, 0.06
    assert_allclose(stats.holm([0.04, 0.01, 0.03]), [0.06, 0.03, 0.06])
    out = stats.holm([0.2, np.nan])
    assert out[0] == pytest.approx(0.2) and np.isnan(out[1])


def test_holm_matches_statsmodels_multipletests():
    # statsmodels' implementation as the reference: ties, values adjusted past 1, NaNs
    from statsmodels.stats.multitest import multipletests

    rng = np.random.default_rng(7)
    for m in (1, 2, 3, 6, 15):
        for _ in range(50):
            p = rng.uniform(0, 1, m) ** rng.uniform(0.5, 4)
            p[rng.uniform(size=m) < 0.2] = p[0]  # ties
            want = multipletests(p, method="holm")[1]
            assert_allclose(stats.holm(p), want, rtol=0, atol=1e-15)
            with_nan = np.insert(p, m // 2, np.nan)
            got = stats.holm(with_nan)
            assert np.isnan(got[m // 2])
            assert_allclose(np.delete(got, m // 2), want, rtol=0, atol=1e-15)
