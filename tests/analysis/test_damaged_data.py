"""Damaged data through ``atvs analyze`` (issue 17): each kind of damage, planted once.

One synthetic study carries every file damage of `Damage` (each in its own trial or
session, `SPOTS`) and is analysed once through the command line. For each damage: no
traceback, exactly one line in ``problems.csv`` naming the trial, and the trial left out
(``excluded`` = damaged); for every other trial the metrics equal those of the same
study undamaged — nothing silently wrong, nothing counted twice.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.catalogue import METRICS
from analysis.cli import main as analyze
from analysis.load import load_study
from analysis.table import build_trial_table
from tests.analysis.synthetic import SPOTS, Damage, write_study

# The problem each damage must be reported as.
KIND = {
    "truncated_parquet": "bad_samples",
    "garbage_parquet": "bad_samples",
    "garbage_stream": "bad_samples",
    "binary_event_line": "bad_events",
    "non_object_event_line": "bad_events",
    "binary_trial_json": "bad_trial_json",
    "non_object_trial_json": "bad_trial_json",
    "unknown_outcome": "unknown_outcome",
    "missing_t_column": "bad_samples",
    "duplicated_rows": "sample_count",
    "flipped_bytes": "samples_checksum",
    "foreign_trial_json": "trial_identity",
    "tlx_wrong_types": "bad_tlx",
    "malformed_manifest": "bad_manifest",
    "backup_copy": "duplicate_session",
}
TRIAL_DAMAGES = [name for name, (_, index) in SPOTS.items() if index > 0]


def test_every_damage_has_its_problem_kind():
    assert set(KIND) == set(SPOTS)


@pytest.fixture(scope="module")
def clean(tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    study = write_study(tmp_path_factory.mktemp("clean"))
    return build_trial_table(load_study(study)).table.set_index("trial_id")


@pytest.fixture(scope="module")
def analysed(tmp_path_factory: pytest.TempPathFactory) -> dict[str, pd.DataFrame | Path]:
    study = write_study(tmp_path_factory.mktemp("damaged"), damage=Damage.every_file_damage())
    out = tmp_path_factory.mktemp("report")
    assert analyze([str(study), "--report", str(out), "--no-progress"]) == 0
    return {
        "study": study,
        "trials": pd.read_csv(out / "trials.csv", keep_default_na=False, na_values=[""]),
        "problems": pd.read_csv(out / "problems.csv"),
        "tlx": pd.read_csv(out / "tlx.csv"),
    }


def _trial_id(name: str) -> str:
    pid, index = SPOTS[name]
    return f"pilot-loader/{pid}/s1/{index}"


@pytest.mark.parametrize("name", TRIAL_DAMAGES)
def test_a_damaged_trial_is_one_problem_and_left_out(analysed, name: str):
    pid, index = SPOTS[name]
    tdir = Path(analysed["study"]) / pid / "s1" / f"trial-{index:03d}"
    problems = analysed["problems"]
    about = problems.loc[problems["path"].map(lambda p: Path(p) == tdir)]
    assert list(about["kind"]) == [KIND[name]], about.to_dict("records")
    trials = analysed["trials"].set_index("trial_id")
    row = trials.loc[_trial_id(name)]
    assert row["excluded"] == f"damaged ({KIND[name]})"
    assert row[list(METRICS)].isna().all(), "no number of a damaged trial is shown"


def test_the_undamaged_trials_keep_their_numbers(analysed, clean: pd.DataFrame):
    trials = analysed["trials"].set_index("trial_id")
    damaged = {_trial_id(n) for n in TRIAL_DAMAGES}
    kept = [t for t in trials.index if t not in damaged]
    assert len(kept) == len(clean) - len(damaged) - 7, "P06 is out, nothing doubled"
    np.testing.assert_allclose(
        trials.loc[kept, list(METRICS)].to_numpy(float),
        clean.loc[kept, list(METRICS)].to_numpy(float),
        rtol=0,
        atol=0,
    )
    assert (trials.loc[kept, "excluded"].fillna("") == clean.loc[kept, "excluded"]).all()


def test_a_malformed_manifest_leaves_its_session_out(analysed):
    problems = analysed["problems"]
    assert "P06" not in set(analysed["trials"]["participant"])
    bad = problems.loc[problems["kind"] == "bad_manifest"]
    assert len(bad) == 1 and "P06" in bad["path"].iloc[0] and "index" in bad["message"].iloc[0]


def test_a_backup_copy_of_a_session_is_reported_and_counted_once(analysed):
    trials = analysed["trials"]
    assert (trials["participant"] == "P05").sum() == 7
    assert trials["trial_id"].is_unique
    dup = analysed["problems"].query("kind == 'duplicate_session'")
    assert len(dup) == 1 and dup["path"].iloc[0].endswith("P05/s1-backup")


def test_tlx_answers_of_the_wrong_type_are_left_out(analysed):
    tlx = analysed["tlx"]
    per = tlx.groupby("participant").size()
    assert per["P04"] == 2 and per.drop(["P04"]).eq(3).all()
    bad = analysed["problems"].query("kind == 'bad_tlx'")
    assert len(bad) == 1 and bad["path"].iloc[0].endswith("P04/s1/tlx-1.json")
    assert "mental" in bad["message"].iloc[0]


def test_old_data_without_a_checksum_still_load_with_the_count_check(tmp_path: Path):
    import pyarrow.parquet as pq

    study = write_study(tmp_path, n_participants=1, reps=1)
    path = study / "P01" / "s1" / "trial-002" / "samples.parquet"
    pq.write_table(pq.read_table(path).replace_schema_metadata({"schema": "1"}), path)
    data = load_study(study)
    table = build_trial_table(data).table
    assert data.problems == [] and (table["excluded"] != "damaged").all()
