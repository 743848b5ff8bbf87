"""The closing table of a dry run: per mode and skill group, task time, success, path
deviation and stick effort, read back from the recorded data.

It reads the data through the analysis package (`analysis.load.load_study`,
`analysis.table.build_trial_table`), so the numbers are the ones ``atvs analyze`` would
compute, from what is on disk rather than from the run's memory. Practice and damaged
trials are left out, as in the analysis. It describes the simulated sample; it is not a
test of anything (that is ``atvs analyze``'s job). The trials' metrics are computed in
the dry run's ``--jobs`` processes (`analysis.workers.Workers`), as ``atvs analyze``
does: reading every trial back is seconds of CPU per pilot, which ran on one core while
the other waited.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

# (column of the trial table, heading, format)
COLUMNS = (
    ("completion_time", "time s", "{:.1f}"),
    ("success", "success", "{:.0%}"),
    ("path_dev_rms", "path dev m", "{:.3f}"),
    ("line_dev_rms", "line dev m", "{:.3f}"),
    ("stick_deflection", "stick effort s", "{:.1f}"),
)


def skill_group(operator: object) -> str:
    """``novice`` / ``intermediate`` / ``expert`` from trial.json's ``simulated:<label>``."""
    text = str(operator)
    return text.split(":", 1)[1] if text.startswith("simulated:") else text


def summary_table(study_dir: Path, *, jobs: int = 1) -> pd.DataFrame:
    """Mean of each summary column per (mode, skill group), with the trial count ``n``;
    the trials' metrics in ``jobs`` processes (the same table for any number)."""
    from analysis.load import load_study
    from analysis.table import build_trial_table
    from analysis.workers import Workers

    study = load_study(study_dir)
    with Workers(jobs) as workers:
        table = build_trial_table(study, workers=workers).table
    table = table.loc[table["excluded"] == ""].copy()
    table["skill"] = table["operator"].map(skill_group)
    names = [c for c, _, _ in COLUMNS]
    grouped = table.groupby(["mode", "skill"], sort=True)[names]
    out = grouped.mean()
    out.insert(0, "n", grouped.size())
    return out


def format_summary(table: pd.DataFrame) -> str:
    """The table as aligned text, one row per mode and skill group."""
    head = f"{'mode':<12} {'skill':<13} {'n':>3} " + " ".join(f"{h:>14}" for _, h, _ in COLUMNS)
    lines = ["dry-run results (SIMULATED participants; measured trials):", head]
    for (mode, skill), row in table.iterrows():
        cells = " ".join(
            f"{'—' if pd.isna(row[c]) else fmt.format(row[c]):>14}" for c, _, fmt in COLUMNS
        )
        lines.append(f"{mode:<12} {skill:<13} {int(row['n']):>3} {cells}")
    return "\n".join(lines)


def print_summary(study_dir: Path, *, jobs: int = 1) -> None:
    """Print the closing table of the dry run whose data are in ``study_dir``, its
    trials read back in ``jobs`` processes."""
    print(format_summary(summary_table(Path(study_dir), jobs=jobs)))
