"""The primary tests hold their error rates, shown by simulating the method itself.

Studies with no mode effect (participant, participant × mode and trial variance) must
be rejected about 5 % of the time — the old trial-level model with a participant
intercept only rejected 17–40 % — and a planted effect of 0.8 SD must be found in most
studies of the 12-participant pilot design. Every simulation is seeded.
"""

from __future__ import annotations

import numpy as np
import pytest

from analysis.catalogue import METRICS
from analysis.errorrates import simulate_error_rates
from analysis.models import fit_model
from analysis.plan import AnalysisPlan
from analysis.stats import holm
from analysis.workers import Workers
from tests.analysis.designs import MODES, design, draw

PLAN = AnalysisPlan()  # manual as reference, the five vs-reference contrasts, α = 0.05
PAIRS = PLAN.pairs(MODES)
ALPHA = PLAN.alpha
# With 150 studies a true rate of 5 % exceeds 8 % with probability < 3 %.
STUDIES = 150


def _rejections(rows, kind, studies, seed, effects=None, transform=None):
    rng = np.random.default_rng(seed)
    raw, adjusted = [], []
    for _ in range(studies):
        data = draw(rows, rng, effects=effects)
        if transform is not None:
            data = transform(data, rng)
        p = fit_model(kind, data, MODES, PAIRS, ALPHA).contrasts["p"].to_numpy(float)
        raw.append(p < ALPHA)
        adjusted.append(holm(p, ALPHA) < ALPHA)
    return np.array(raw), np.array(adjusted)


@pytest.mark.slow
@pytest.mark.parametrize("unbalanced", [False, True], ids=["balanced-12x6x4", "unbalanced"])
def test_no_effect_is_rejected_at_most_8_percent(unbalanced: bool):
    raw, adjusted = _rejections(design(unbalanced=unbalanced), "continuous", STUDIES, seed=11)
    per_contrast = raw.mean(axis=0)
    assert per_contrast.mean() <= 0.08, per_contrast
    assert per_contrast.max() <= 0.10, per_contrast  # no single contrast far off either
    assert adjusted.any(axis=1).mean() <= 0.08  # family-wise, Holm over the five
    assert raw.mean() >= 0.01  # and not a test that can never reject


@pytest.mark.slow
def test_a_planted_effect_of_0_8_sd_is_found_in_80_percent_of_12_participant_studies():
    # one mode 0.8 SD faster than the reference; found = its Holm-adjusted test rejects
    _, adjusted = _rejections(design(), "continuous", 100, seed=12, effects={"guidance": -0.8})
    assert adjusted[:, PAIRS.index(("manual", "guidance"))].mean() >= 0.80
    others = [i for i, pair in enumerate(PAIRS) if pair != ("manual", "guidance")]
    assert adjusted[:, others].mean() <= 0.08


def _binary(data, rng):
    """Success from the latent value: a person-and-mode-dependent chance near 80 %."""
    return data.assign(y=(data["y"] + 1.2 > 0).astype(float))


def _counts(data, rng):
    """Collisions as Poisson counts with a log-mean that carries the random parts."""
    return data.assign(y=rng.poisson(np.exp(0.6 * data["y"] - 0.5)).astype(float))


@pytest.mark.slow
@pytest.mark.parametrize("kind, transform", [("binary", _binary), ("count", _counts)])
def test_success_and_count_models_hold_alpha_per_contrast_with_no_effect(kind, transform):
    raw, _ = _rejections(design(), kind, STUDIES, seed=13, transform=transform)
    # Per contrast the bias-reduced GEE holds α (measured 5.5 % for success over 300
    # studies). Its family-wise rate over five contrasts is not asserted: measured at
    # 9–10 % with 12 participants (sandwich tails heavier than t), see the closing
    # note of the statistics issue; these metrics are exploratory in the pilots.
    assert raw.mean() <= 0.08, raw.mean(axis=0)
    assert raw.mean() >= 0.01


def _times(data, rng, limit=30.0):
    """Completion times around 20 s; a trial over the limit is a time-out."""
    t = 20.0 + 5.0 * data["y"]
    done = t <= limit
    return data.assign(y=np.minimum(t, limit), time=np.minimum(t, limit), event=done.astype(float),
                       limit=limit)  # fmt: skip


@pytest.mark.slow
def test_completion_time_with_time_outs_holds_alpha_with_no_effect():
    raw, adjusted = _rejections(design(), "time", STUDIES, seed=14, transform=_times)
    assert raw.mean() <= 0.08 and adjusted.any(axis=1).mean() <= 0.08


def test_simulated_error_rates_of_a_null_study_are_near_alpha_and_power_is_high():
    rows = design()
    data = draw(rows, np.random.default_rng(5), effects={"autonomous": -2.0})
    metric = METRICS["tip_path_length"]  # any continuous metric
    fit = fit_model("continuous", data, MODES, PAIRS, ALPHA)
    rates = simulate_error_rates(data, metric, MODES, PAIRS, PLAN, fit, n=40, seed=1)
    assert rates.n == 40 and "parametric bootstrap" in rates.method
    assert rates.false_positive <= 0.15  # 40 studies: a loose bound, the slow tests are tight
    assert rates.power["autonomous − manual"] >= 0.9  # 2 SD planted: found nearly always
    again = simulate_error_rates(data, metric, MODES, PAIRS, PLAN, fit, n=40, seed=1)
    assert again == rates  # seeded


@pytest.mark.parametrize("name", ["tip_path_length", "success"])
def test_error_rates_do_not_depend_on_the_number_of_processes(name: str):
    # the studies are drawn in one seeded sequence, then fitted in worker processes
    metric = METRICS[name]
    data = draw(design(), np.random.default_rng(6), effects={"autonomous": -1.0})
    if metric.kind == "binary":
        data = _binary(data, None)
    fit = fit_model(metric.kind, data, MODES, PAIRS, ALPHA)
    one = simulate_error_rates(data, metric, MODES, PAIRS, PLAN, fit, n=12, seed=3)
    with Workers(2) as workers:
        two = simulate_error_rates(
            data, metric, MODES, PAIRS, PLAN, fit, n=12, seed=3, workers=workers
        )
    assert two == one
