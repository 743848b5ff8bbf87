"""The report from a synthetic recorded study, and the command line."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import pytest

from analysis.cli import main


def test_report_files_exist_and_html_references_existing_images(report_dir: Path):
    index = report_dir / "index.html"
    html = index.read_text(encoding="utf-8")
    images = re.findall(r"<img src='([^']+)'", html)
    assert len(images) >= 10
    for src in images:
        assert not src.startswith(("http:", "https:", "/")), src  # relative, offline
        png = report_dir / src
        assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", src
    # no external resources at all
    assert "http://" not in html and "https://" not in html and "<script" not in html
    for name in ("trials.parquet", "trials.csv", "tlx.csv", "comparisons.csv", "problems.csv"):
        assert (report_dir / name).is_file(), name


def test_report_shows_design_problems_and_tlx(report_dir: Path):
    html = (report_dir / "index.html").read_text(encoding="utf-8")
    assert "Condition order per participant" in html and "latin" in html
    assert "Problems and missing data" in html
    for kind in ("not_run", "partial_samples", "no_samples", "missing_file", "aborted"):
        assert kind in html, kind
    assert "raw_tlx [0..100]" in html and "raw NASA-TLX workload" in html
    assert "Contents" in html and "Analysis plan" in html and "Primary results" in html


def test_simulated_data_say_so_on_the_page_and_in_every_table(report_dir: Path):
    html = (report_dir / "index.html").read_text(encoding="utf-8")
    assert html.count("Simulated participants") == 2  # top and bottom of the page
    for name in ("trials.csv", "comparisons.csv", "tlx.csv"):
        assert pd.read_csv(report_dir / name)["simulated"].all(), name


def test_comparisons_csv_has_one_verdict_per_contrast_and_families(report_dir: Path):
    c = pd.read_csv(report_dir / "comparisons.csv")
    primary = c.loc[c["family"] == "primary"]
    assert set(primary["metric"]) == {"completion_time"}  # the default plan
    assert (
        primary["p_holm"].notna().all() and c.loc[c["family"] != "primary", "p_holm"].isna().all()
    )
    assert not c.duplicated(["study", "metric", "a", "b"]).any()  # one answer per contrast
    assert c["verdict"].notna().all()


def test_trials_table_written_as_parquet_and_csv_agree(report_dir: Path):
    pq = pd.read_parquet(report_dir / "trials.parquet")
    csv = pd.read_csv(report_dir / "trials.csv")
    assert len(pq) == len(csv) == 42
    assert pq["completion_time"].round(6).equals(csv["completion_time"].round(6))
    excluded = pq.set_index("trial_id")["excluded"]
    assert excluded["pilot-loader/P01/s1/3"] == "aborted"
    assert excluded["pilot-loader/P01/s1/1"] == "practice"


def test_cli_writes_a_report_and_says_where(clean_study: Path, tmp_path: Path, capsys):
    out = tmp_path / "rep"
    assert main([str(clean_study), "--report", str(out), "--no-progress"]) == 0
    assert (out / "index.html").is_file()
    assert str(out / "index.html") in capsys.readouterr().out


@pytest.mark.parametrize("case", ["missing", "empty", "file"])
def test_cli_bad_input_exits_2_with_one_line(case: str, tmp_path: Path, capsys):
    target = tmp_path / "data"
    if case == "empty":
        target.mkdir()
    elif case == "file":
        target.write_text("not a folder")
    assert main([str(target), "--report", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(target) in err and "Traceback" not in err


def test_cli_refuses_a_report_inside_the_data(clean_study: Path, capsys):
    assert main([str(clean_study), "--report", str(clean_study / "report")]) == 2
    assert "inside the data folder" in capsys.readouterr().err
    assert not (clean_study / "report").exists()


def test_tip_paths_add_a_top_view_when_the_tip_moves_sideways(tmp_path):
    import matplotlib.image as mpimg
    import numpy as np
    import pandas as pd

    from analysis.plots import tip_paths

    s = np.linspace(0.0, 1.0, 50)
    flat = pd.DataFrame({"tip_x": s, "tip_y": 0 * s, "tip_z": 1 + s})
    slewing = pd.DataFrame({"tip_x": np.cos(s), "tip_y": np.sin(s), "tip_z": 1 + s})
    table = pd.DataFrame({"trial_id": ["a", "b"], "mode": ["manual", "trajectory"]})
    table["excluded"] = ""
    side = mpimg.imread(
        tip_paths(table, {"a": flat, "b": flat}, ["manual", "trajectory"], tmp_path / "side.png")
    )
    both = mpimg.imread(
        tip_paths(table, {"a": flat, "b": slewing}, ["manual", "trajectory"], tmp_path / "both.png")
    )
    assert both.shape[0] == 2 * side.shape[0]  # a second row of panels: the top view


def test_report_is_the_same_in_two_processes_as_in_one(damaged_study: Path, tmp_path: Path):
    """Every file of the report (tables, page, figures) byte for byte, whatever --jobs:
    the trials, comparisons, simulated studies and figures run in the pool in pieces,
    and the problems found only when the samples are read come back in trial order."""
    from analysis.report import make_report

    one, two = tmp_path / "one", tmp_path / "two"
    make_report(damaged_study, one, seed=3, error_rate_sims=4, jobs=1)
    make_report(damaged_study, two, seed=3, error_rate_sims=4, jobs=2)
    files = sorted(p.relative_to(one) for p in one.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(two) for p in two.rglob("*") if p.is_file())
    assert any(f.suffix == ".png" for f in files) and (one / "error_rates.csv").is_file()
    assert pd.read_csv(one / "problems.csv")["kind"].nunique() > 1
    for f in files:
        assert (one / f).read_bytes() == (two / f).read_bytes(), f
