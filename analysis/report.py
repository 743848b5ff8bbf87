"""The study report: ``OUT_DIR/index.html`` with PNG plots beside it and the tidy tables.

The page reads like a results section: contents, the design, the declared analysis
plan, the primary results in words, the error rates of the primary tests, then every
metric with its definition, model, estimates and CIs in its unit. It is self-contained
and opens offline: inline CSS, no scripts, images referenced by relative paths under
``plots/``. Written next to it: ``trials.parquet``/``.csv`` (one row per trial),
``tlx.csv``, ``comparisons.csv`` (every contrast, its family and verdict),
``error_rates.csv`` (when checked) and ``problems.csv``. When the data come from a dry
run every page and every table says the participants are simulated.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis import plots
from analysis.between import between_groups
from analysis.catalogue import METRICS, RAW_TLX, Metric
from analysis.errorrates import ErrorRates, simulate_error_rates
from analysis.layout import PROTOCOL_COPY
from analysis.load import DataError, StudyData, load_study
from analysis.plan import AnalysisPlan, PlanError, plan_from_table, plan_of_protocol
from analysis.report_html import render_html, slug
from analysis.stats import (
    Comparison,
    compare_modes,
    contrast_table,
    order_balance,
)
from analysis.table import TrialTable, build_trial_table, write_table
from analysis.workers import SERIAL, Workers

PLOTS = "plots"


@dataclass
class StudyResults:
    """What the report shows for one study id."""

    study: str
    modes: list[str]
    plan: AnalysisPlan
    table: pd.DataFrame
    comparisons: list[Comparison]
    tlx: Comparison | None
    balance: pd.DataFrame
    contrasts: pd.DataFrame
    simulated: bool
    figures: dict[str, str]  # caption → path relative to the report
    error_rates: list[ErrorRates] = field(default_factory=list)
    questionnaires: list[Comparison] = field(default_factory=list)  # scores after each block


def mode_order(
    table: pd.DataFrame, reference: str = "manual", protocol: tuple[str, ...] = ()
) -> list[str]:
    """Modes in the protocol's order (else in order of first appearance), the reference
    first."""
    seen = list(dict.fromkeys(table.sort_values(["participant", "index"])["mode"].dropna()))
    seen = [m for m in protocol if m in seen] + [str(m) for m in seen if m not in protocol]
    return ([reference] + [m for m in seen if m != reference]) if reference in seen else seen


def is_simulated(table: pd.DataFrame) -> bool:
    """Whether any trial was run by a simulated operator (trial.json ``operator``)."""
    return bool(table["operator"].astype(str).str.startswith("simulated").any())


def protocol_file(data: StudyData, study: str, protocol: Path | None = None) -> Path | None:
    """``protocol`` if given, else the protocol copy of ``study``'s first session that
    has one (None when no session kept a copy)."""
    if protocol is not None:
        return protocol
    sessions = data.sessions.loc[data.sessions["study"] == study]
    copies = [Path(d) / PROTOCOL_COPY for d in sessions["dir"]]
    return next((c for c in copies if c.is_file()), None)


def study_plan(data: StudyData, study: str, protocol: Path | None = None) -> AnalysisPlan:
    """The declared analysis of ``study``: from ``protocol`` if given, else from the
    protocol copy of its first session. A bad ``[analysis]`` table is a ``DataError``."""
    path = protocol_file(data, study, protocol)
    if path is None:
        return plan_from_table(
            None, modes=mode_order(data.trials.loc[data.trials["study"] == study])
        )
    try:
        return plan_of_protocol(path)[0]
    except PlanError as exc:
        raise DataError(str(exc)) from None


def analyse(
    data: StudyData,
    tt: TrialTable,
    out_dir: Path,
    *,
    seed: int = 0,
    protocol: Path | None = None,
    error_rate_sims: int = 0,
    progress: bool = False,
    workers: Workers = SERIAL,
) -> list[StudyResults]:
    """Statistics and figures per study found in ``data`` (the keyword options are those
    of ``atvs analyze``; ``workers`` is the pool the comparisons, the simulated studies
    and the figures run in)."""
    results = []
    for study, table in tt.table.groupby("study", sort=True):
        study = str(study)
        plan = study_plan(data, study, protocol)
        modes = mode_order(table, plan.reference, plan.modes)
        tlx_table = data.tlx.loc[data.tlx["study"] == study]
        asked = [(table, metric) for metric in METRICS.values()]
        if not tlx_table.empty:
            asked.append((tlx_table, RAW_TLX))
        asked += questionnaire_values(data.scores, study)
        compare = partial(_compare, modes=modes, plan=plan, seed=seed)
        every = list(workers.map(compare, asked))
        comparisons = every[: len(METRICS)]
        tlx = every[len(METRICS)] if not tlx_table.empty else None
        scored = every[len(METRICS) + (tlx is not None) :]
        simulated = is_simulated(table)
        contrasts = contrast_table(every, plan).assign(study=study, simulated=simulated)
        rates = []
        if error_rate_sims:
            for cmp in every:
                if cmp.metric.name in plan.primary and cmp.fit is not None:
                    rates.append(
                        simulate_error_rates(
                            cmp.data, cmp.metric, cmp.modes, cmp.pairs, plan, cmp.fit,
                            n=error_rate_sims, seed=seed, progress=progress, workers=workers,
                        )
                    )  # fmt: skip
        figures = _figures(study, table, tt, comparisons, tlx_table, out_dir, modes, workers)
        results.append(
            StudyResults(
                study, modes, plan, table, comparisons, tlx, order_balance(table),
                contrasts, simulated, figures, rates, scored,
            )
        )  # fmt: skip
    return results


def _compare(
    asked: tuple[pd.DataFrame, Metric], *, modes: list[str], plan: AnalysisPlan, seed: int
) -> Comparison:
    """`compare_modes` of one (table, metric) pair; what a worker process runs."""
    table, metric = asked
    return compare_modes(table, metric, modes=modes, plan=plan, seed=seed)


def questionnaire_values(scores: pd.DataFrame, study: str) -> list[tuple[pd.DataFrame, Metric]]:
    """Every score of a questionnaire asked after each block as a table and metric to
    compare between the modes like the task metrics (exploratory; its direction is not
    declared, so the verdict says higher or lower)."""
    after = scores.loc[(scores["study"] == study) & (scores["placement"] == "after_block")]
    out = []
    for (instrument, score), g in after.groupby(["instrument", "score"], sort=True):
        name = f"{instrument}_{score}" if instrument != score else str(score)
        metric = Metric(name, "score", 0, "continuous", f"{instrument} questionnaire: {score}")
        out.append((g.rename(columns={"value": name}).assign(excluded=""), metric))
    return out


def _figures(
    study: str,
    table: pd.DataFrame,
    tt: TrialTable,
    comparisons: list[Comparison],
    tlx_table: pd.DataFrame,
    out_dir: Path,
    modes: list[str],
    workers: Workers = SERIAL,
) -> dict[str, str]:
    """The figures of one study, by caption, drawn in ``workers`` (eight parameters: what
    one study's figures are drawn from, each a different table, and where)."""
    base = out_dir / PLOTS / slug(study)
    figs: dict[str, tuple[Callable[..., Path], tuple[Any, ...]]] = {}
    for cmp in comparisons:
        name, unit = cmp.metric.name, cmp.metric.unit
        if not cmp.modes:
            continue
        path = base / f"mode-{name}.png"
        if cmp.metric.kind == "time":
            values = cmp.data
            limit = float(np.nanmax(values["limit"])) if len(values) else float("nan")
            figs[name] = plots.completion_curves, (values, cmp.modes, limit, path)
        elif cmp.metric.kind in ("binary", "count") and cmp.fit is not None:
            figs[name] = plots.estimates_by_mode, (cmp.fit.mode_estimates, name, unit, path)
        elif np.isfinite(table[name].to_numpy(dtype=float)).any():
            figs[name] = plots.metric_by_mode, (table, name, cmp.modes, unit, path)
    if not tlx_table.empty:
        tlx = tlx_table.assign(excluded="")
        figs[RAW_TLX.name] = plots.metric_by_mode, (
            tlx, RAW_TLX.name, modes, RAW_TLX.unit, base / "mode-raw_tlx.png"
        )  # fmt: skip
    traces = {t: tt.traces[t] for t in table["trial_id"] if t in tt.traces}  # this study's
    figs["tip paths per mode"] = plots.tip_paths, (table, traces, modes, base / "tip-paths.png")
    figs["learning curve: completion time"] = plots.learning_curve, (
        table, "completion_time", modes, "s", base / "learning-completion_time.png"
    )  # fmt: skip
    figs["authority over time"] = plots.authority_over_time, (
        table, traces, modes, base / "authority.png"
    )  # fmt: skip
    drawn = workers.map(_draw, figs.values())
    return {k: p.relative_to(out_dir).as_posix() for k, p in zip(figs, drawn, strict=True)}


def _draw(figure: tuple[Callable[..., Path], tuple[Any, ...]]) -> Path:
    """One figure: a plot function of `analysis.plots` and its arguments."""
    draw, args = figure
    return draw(*args)


def make_report(
    data_dir: str | Path,
    out_dir: str | Path,
    *,
    seed: int = 0,
    progress: bool = False,
    protocol: Path | None = None,
    error_rate_sims: int = 0,
    xdf: tuple[Path, ...] = (),
    jobs: int = 1,
) -> Path:
    """Read ``data_dir``, analyse it and write the report; returns ``index.html``'s path.
    ``xdf`` files are imported with the sessions' own (`analysis.load.load_study`);
    ``jobs`` processes compute the trials' metrics, the comparisons, the simulated
    studies of ``error_rate_sims`` and the figures (the report does not depend on it).

    Raises ``analysis.load.DataError`` when ``data_dir`` holds no trials or its protocol's
    ``[analysis]`` table is invalid.
    """
    out = Path(out_dir)
    data = load_study(data_dir, progress=progress, xdf=xdf)
    with Workers(jobs) as workers:  # one pool for the trials, comparisons, studies, figures
        tt = build_trial_table(data, progress=progress, workers=workers)
        results = analyse(
            data, tt, out, seed=seed, protocol=protocol, error_rate_sims=error_rate_sims,
            progress=progress, workers=workers,
        )  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    simulated = is_simulated(tt.table)
    # a study run by simulated operators is simulated as a whole, damaged trials included
    by_study = tt.table.groupby("study")["operator"].transform(
        lambda o: o.astype(str).str.startswith("simulated").any()
    )
    write_table(tt.table.assign(simulated=by_study.astype(bool)), out)
    data.tlx.assign(simulated=simulated).to_csv(out / "tlx.csv", index=False)
    data.answers.assign(simulated=simulated).to_csv(out / "answers.csv", index=False)
    data.scores.assign(simulated=simulated).to_csv(out / "scores.csv", index=False)
    pd.DataFrame([p.__dict__ for p in data.problems], columns=["path", "kind", "message"]).to_csv(
        out / "problems.csv", index=False
    )
    frames = [r.contrasts for r in results if len(r.contrasts)]
    (pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()).to_csv(
        out / "comparisons.csv", index=False
    )
    rates = _rates_table(results)
    if len(rates):
        rates.to_csv(out / "error_rates.csv", index=False)
    between = between_groups(tt.table, data.sessions)
    if len(between):
        between.assign(simulated=simulated).to_csv(out / "between.csv", index=False)
    index = out / "index.html"
    index.write_text(render_html(data, results, between), encoding="utf-8")
    return index


def _rates_table(results: list[StudyResults]) -> pd.DataFrame:
    rows = []
    for r in results:
        for e in r.error_rates:
            fp_low, fp_high = e.false_positive_interval()
            rows.append(
                {
                    "study": r.study,
                    "metric": e.metric,
                    "simulated_studies": e.n,
                    "contrasts": e.contrasts,
                    "method": e.method,
                    "false_positive_rate": e.false_positive,
                    "fp_ci_low": fp_low,
                    "fp_ci_high": fp_high,
                    "familywise_rate": e.familywise,
                    "alpha": r.plan.alpha,
                    **{f"power {k}": v for k, v in e.power.items()},
                    "simulated": r.simulated,
                }
            )
    return pd.DataFrame(rows)
