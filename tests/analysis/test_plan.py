"""The declared analysis: the protocol's [analysis] table, checked once, printed as a plan."""

from __future__ import annotations

from pathlib import Path

import pytest

from analysis.cli import main as analyze
from analysis.plan import AnalysisPlan, PlanError, describe, plan_from_table
from atvs_study.cli import main as atvs

MODES = ["manual", "blending", "guidance"]
PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot-loader.toml"


def _pilot_without_analysis() -> str:
    return PILOT.read_text().split("\n[analysis]")[0]


def test_defaults_and_contrast_families():
    plan = plan_from_table(None, modes=MODES)
    assert plan == AnalysisPlan(modes=tuple(MODES)) and not plan.declared
    assert plan.pairs(MODES) == [("manual", "blending"), ("manual", "guidance")]
    every = plan_from_table({"contrasts": "all_pairs", "reference": "guidance"}, modes=MODES)
    assert every.pairs(MODES) == [
        ("guidance", "manual"),
        ("guidance", "blending"),
        ("manual", "blending"),
    ]


@pytest.mark.parametrize(
    "table, field, words",
    [
        ({"primary": ["complet_time"]}, "analysis.primary", "did you mean 'completion_time'"),
        ({"reference": "manul"}, "analysis.reference", "did you mean 'manual'"),
        ({"contrasts": "each"}, "analysis.contrasts", "vs_reference, all_pairs"),
        ({"alpha": 0.7}, "analysis.alpha", "(0, 0.5)"),
        ({"alpha": float("nan")}, "analysis.alpha", "(0, 0.5)"),
        ({"primery": []}, "analysis.primery", "did you mean 'primary'"),
    ],
)
def test_bad_tables_name_the_field_and_the_fix(table, field, words):
    with pytest.raises(PlanError) as err:
        plan_from_table(table, modes=MODES)
    assert err.value.field == field and words in str(err.value)


@pytest.mark.parametrize("line", ['primary = ["no_such_metric"]', 'reference = "warp"'])
def test_validate_refuses_an_unknown_metric_or_mode_in_one_line(line, tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(_pilot_without_analysis() + f"\n[analysis]\n{line}\n")
    assert atvs(["validate", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(bad) in err and "analysis." in err
    assert "Traceback" not in err


def test_plan_prints_the_analysis_without_touching_data(tmp_path, capsys):
    protocol = tmp_path / "p.toml"
    protocol.write_text(
        _pilot_without_analysis()
        + '\n[analysis]\nprimary = ["completion_time", "success"]\nalpha = 0.01\n'
    )
    assert analyze([str(protocol), "--plan"]) == 0
    text = capsys.readouterr().out
    assert "Primary metric(s): completion_time, success." in text
    assert "Holm step-down over the 10 primary tests" in text and "0.01" in text
    assert list(tmp_path.iterdir()) == [protocol]  # nothing written


def test_describe_states_each_primary_model():
    text = describe(AnalysisPlan(primary=("completion_time", "collisions")), MODES)
    assert "time limit as censoring" in text and "Poisson GEE" in text


def test_error_rates_are_checked_and_reported(clean_study: Path, tmp_path: Path, capsys):
    out = tmp_path / "rep"
    assert analyze([str(clean_study), "--report", str(out), "--no-progress",
                    "--check-error-rates", "20"]) == 0  # fmt: skip
    printed = capsys.readouterr().out
    assert "completion_time: false-positive rate" in printed
    html = (out / "index.html").read_text(encoding="utf-8")
    assert "20 simulated studies of this design" in html and "power at the observed effect" in html
    assert (out / "error_rates.csv").is_file()
