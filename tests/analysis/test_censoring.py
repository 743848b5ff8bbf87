"""Completion time as time to event: time-outs are kept (censored at the limit), so a
mode that is slower *and* times out more cannot come out faster, and a mode whose trials
all failed is named instead of disappearing."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from analysis.plan import AnalysisPlan
from analysis.stats import compare_modes, contrast_table

LIMIT = 60.0


def _study(times: dict[str, list[float]], participants: int = 12, seed: int = 0) -> pd.DataFrame:
    """Trials per mode with the given completion times (> LIMIT: a time-out), each
    participant with their own pace."""
    rng = np.random.default_rng(seed)
    rows = []
    for p in range(participants):
        pace = rng.normal(0, 1.0)
        for k, (mode, values) in enumerate(times.items()):
            pos = (k + p) % len(times) + 1  # counterbalanced order
            for r, t in enumerate(values):
                t = t + pace + rng.normal(0, 0.5)
                done = t <= LIMIT
                rows.append(
                    dict(participant=f"P{p}", mode=mode, order_position=pos, repetition=r + 1,
                         outcome="success" if done else "timeout",
                         completion_time=t if done else np.nan, duration=min(t, LIMIT),
                         time_limit=LIMIT, excluded="", operator="person")
                )  # fmt: skip
    return pd.DataFrame(rows)


def test_a_slower_mode_that_times_out_more_does_not_come_out_faster():
    # "slow" completes its quick trials at 45 s but times out in half of them; dropping
    # its time-outs (the old analysis) would make it look 5 s faster than "manual"
    table = _study({"manual": [50.0] * 4, "slow": [45.0, 45.0, 90.0, 90.0]})
    done_only = table.dropna(subset=["completion_time"]).groupby("mode")["completion_time"].mean()
    assert done_only["slow"] < done_only["manual"]  # the bias the censoring removes
    cmp = compare_modes(table, "completion_time", modes=["manual", "slow"])
    row = cmp.fit.contrasts.iloc[0]
    assert row["estimate"] > 0 and row["p"] < 0.05  # restricted mean: slow is slower
    # restricted means: slow (45 + 45 + 60 + 60) / 4 = 52.5 s, manual 50 s
    assert row["estimate"] == pytest.approx(2.5, abs=0.5)
    desc = cmp.descriptives.set_index("mode")
    assert desc.loc["slow", "timeouts"] == 24 and desc.loc["manual", "timeouts"] == 0
    assert cmp.cox is not None and cmp.cox.iloc[0]["hr"] < 1  # completes at a lower rate
    verdicts = contrast_table([cmp], AnalysisPlan())
    assert verdicts.iloc[0]["verdict"] == "slow worse than manual"


def test_a_mode_whose_trials_all_timed_out_is_named_and_compared():
    table = _study({"manual": [30.0] * 3, "broken": [99.0] * 3})
    cmp = compare_modes(table, "completion_time", modes=["manual", "broken"])
    assert cmp.no_success == ["broken"]
    assert "no successful trial in broken" in cmp.notes
    # still compared: all of its trials count as the limit
    assert cmp.fit.mode_estimates.set_index("mode").loc["broken", "estimate"] == pytest.approx(
        LIMIT
    )
    row = contrast_table([cmp], AnalysisPlan()).iloc[0]
    assert (
        row["note"] == "broken: no successful trial"
        and row["verdict"] == "broken worse than manual"
    )
    assert np.isnan(cmp.cox.iloc[0]["hr"])  # a hazard ratio against zero events: not estimable
    success = compare_modes(table.assign(success=(table["outcome"] == "success").astype(float)),
                            "success", modes=["manual", "broken"])  # fmt: skip
    assert success.no_success == ["broken"]
    assert success.fit.contrasts.iloc[0]["effect"] == "difference in proportion"
    assert success.fit.contrasts.iloc[0]["estimate"] == pytest.approx(-1.0)
