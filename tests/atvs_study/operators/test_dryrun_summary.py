"""The dry run's closing table: means per mode and skill group of the measured trials."""

from __future__ import annotations

import pandas as pd
import pytest

from atvs_study import dryrun_summary as ds


def test_skill_group_reads_the_simulated_label():
    assert ds.skill_group("simulated:novice") == "novice"
    assert ds.skill_group("P07") == "P07"


def test_summary_averages_per_mode_and_skill_and_leaves_practice_out(monkeypatch, tmp_path):
    trials = pd.DataFrame(
        {
            "mode": ["manual", "manual", "manual", "blending"],
            "operator": ["simulated:novice"] * 2 + ["simulated:expert", "simulated:novice"],
            "excluded": ["", "practice", "", ""],
            "completion_time": [40.0, 99.0, 20.0, 30.0],
            "success": [1.0, 0.0, 1.0, 0.0],
            "path_dev_rms": [0.1, 9.0, 0.2, 0.3],
            "line_dev_rms": [0.4, 9.0, 0.5, 0.6],
            "stick_deflection": [10.0, 99.0, 5.0, 2.0],
        }
    )

    class _Table:
        table = trials

    import analysis.load
    import analysis.table

    monkeypatch.setattr(analysis.load, "load_study", lambda root: root)
    monkeypatch.setattr(analysis.table, "build_trial_table", lambda study, **_: _Table())
    out = ds.summary_table(tmp_path)
    assert out.loc[("manual", "novice"), "completion_time"] == pytest.approx(40.0)
    assert out.loc[("manual", "novice"), "n"] == 1
    assert out.loc[("blending", "novice"), "success"] == 0.0
    assert out.loc[("manual", "expert"), "line_dev_rms"] == pytest.approx(0.5)
    text = ds.format_summary(out)
    assert "SIMULATED" in text and "expert" in text and "40.0" in text and "99" not in text
