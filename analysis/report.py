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

import html
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from analysis import plots
from analysis.catalogue import METRICS, RAW_TLX
from analysis.errorrates import ErrorRates, simulate_error_rates
from analysis.layout import PROTOCOL_COPY
from analysis.load import DataError, StudyData, load_study
from analysis.plan import AnalysisPlan, PlanError, modes_of_protocol, plan_from_table
from analysis.stats import (
    Comparison,
    analysis_values,
    compare_modes,
    contrast_table,
    is_balanced,
    order_balance,
    summary_row,
)
from analysis.table import TrialTable, build_trial_table, write_table

PLOTS = "plots"
SIMULATED_BANNER = (
    "Simulated participants: these data come from a dry run with simulated operators "
    "(atvs dry-run); the NASA-TLX answers are synthetic. Nothing here is a result about people."
)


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


def study_plan(data: StudyData, study: str, protocol: Path | None = None) -> AnalysisPlan:
    """The declared analysis of ``study``: from ``protocol`` if given, else from the
    protocol copy of its first session. A bad ``[analysis]`` table is a ``DataError``."""
    sessions = data.sessions.loc[data.sessions["study"] == study]
    path = protocol
    if path is None:
        copies = [Path(d) / PROTOCOL_COPY for d in sessions["dir"]]
        path = next((c for c in copies if c.is_file()), None)
    if path is None:
        return plan_from_table(
            None, modes=mode_order(data.trials.loc[data.trials["study"] == study])
        )
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise DataError(
            f"{path}: cannot be read as a protocol ({exc}); pass --protocol FILE"
        ) from None
    try:
        return plan_from_table(raw.get("analysis"), modes=modes_of_protocol(raw))
    except PlanError as exc:
        raise DataError(f"{path}: {exc}") from None


def analyse(
    data: StudyData,
    tt: TrialTable,
    out_dir: Path,
    *,
    seed: int = 0,
    protocol: Path | None = None,
    error_rate_sims: int = 0,
    progress: bool = False,
) -> list[StudyResults]:
    """Statistics and figures per study found in ``data``."""
    results = []
    for study, table in tt.table.groupby("study", sort=True):
        study = str(study)
        plan = study_plan(data, study, protocol)
        modes = mode_order(table, plan.reference, plan.modes)
        comparisons = [
            compare_modes(table, metric, modes=modes, plan=plan, seed=seed)
            for metric in METRICS.values()
        ]
        tlx_table = data.tlx.loc[data.tlx["study"] == study]
        tlx = (
            compare_modes(tlx_table, RAW_TLX, modes=modes, plan=plan, seed=seed)
            if not tlx_table.empty
            else None
        )
        every = [*comparisons, *([tlx] if tlx else [])]
        simulated = is_simulated(table)
        contrasts = contrast_table(every, plan).assign(study=study, simulated=simulated)
        rates = []
        if error_rate_sims:
            for cmp in every:
                if cmp.metric.name in plan.primary and cmp.fit is not None:
                    source = tlx_table if cmp is tlx else table
                    kept = (
                        source.loc[source["excluded"].fillna("") == ""]
                        if "excluded" in source
                        else source
                    )
                    values = analysis_values(kept, cmp.metric)
                    values = values.loc[values["mode"].isin(cmp.modes)].reset_index(drop=True)
                    rates.append(
                        simulate_error_rates(
                            values, cmp.metric, cmp.modes, cmp.pairs, plan, cmp.fit,
                            n=error_rate_sims, seed=seed, progress=progress,
                        )
                    )  # fmt: skip
        figures = _figures(study, table, tt, comparisons, tlx_table, out_dir, modes)
        results.append(
            StudyResults(
                study, modes, plan, table, comparisons, tlx, order_balance(table),
                contrasts, simulated, figures, rates,
            )
        )  # fmt: skip
    return results


def _figures(
    study: str,
    table: pd.DataFrame,
    tt: TrialTable,
    comparisons: list[Comparison],
    tlx_table: pd.DataFrame,
    out_dir: Path,
    modes: list[str],
) -> dict[str, str]:
    base = out_dir / PLOTS / _slug(study)
    figs: dict[str, Path] = {}
    kept = table.loc[table["excluded"] == ""]
    for cmp in comparisons:
        name, unit = cmp.metric.name, cmp.metric.unit
        if not cmp.modes:
            continue
        path = base / f"mode-{name}.png"
        if cmp.metric.kind == "time":
            values = analysis_values(kept, cmp.metric)
            limit = float(np.nanmax(values["limit"])) if len(values) else float("nan")
            figs[name] = plots.completion_curves(values, cmp.modes, limit, path)
        elif cmp.metric.kind in ("binary", "count") and cmp.fit is not None:
            figs[name] = plots.estimates_by_mode(cmp.fit.mode_estimates, name, unit, path)
        elif np.isfinite(table[name].to_numpy(dtype=float)).any():
            figs[name] = plots.metric_by_mode(table, name, cmp.modes, unit, path)
    if not tlx_table.empty:
        tlx = tlx_table.assign(excluded="")
        figs[RAW_TLX.name] = plots.metric_by_mode(
            tlx, RAW_TLX.name, modes, RAW_TLX.unit, base / "mode-raw_tlx.png"
        )
    figs["tip paths per mode"] = plots.tip_paths(table, tt.traces, modes, base / "tip-paths.png")
    figs["learning curve: completion time"] = plots.learning_curve(
        table, "completion_time", modes, "s", base / "learning-completion_time.png"
    )
    figs["authority over time"] = plots.authority_over_time(
        table, tt.traces, modes, base / "authority.png"
    )
    return {k: p.relative_to(out_dir).as_posix() for k, p in figs.items()}


def make_report(
    data_dir: str | Path,
    out_dir: str | Path,
    *,
    seed: int = 0,
    progress: bool = False,
    protocol: Path | None = None,
    error_rate_sims: int = 0,
) -> Path:
    """Read ``data_dir``, analyse it and write the report; returns ``index.html``'s path.

    Raises ``analysis.load.DataError`` when ``data_dir`` holds no trials or its protocol's
    ``[analysis]`` table is invalid.
    """
    out = Path(out_dir)
    data = load_study(data_dir, progress=progress)
    tt = build_trial_table(data, progress=progress)
    results = analyse(
        data, tt, out, seed=seed, protocol=protocol, error_rate_sims=error_rate_sims,
        progress=progress,
    )  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    simulated = is_simulated(tt.table)
    # a study run by simulated operators is simulated as a whole, damaged trials included
    by_study = tt.table.groupby("study")["operator"].transform(
        lambda o: o.astype(str).str.startswith("simulated").any()
    )
    write_table(tt.table.assign(simulated=by_study.astype(bool)), out)
    data.tlx.assign(simulated=simulated).to_csv(out / "tlx.csv", index=False)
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
    index = out / "index.html"
    index.write_text(render_html(data, results), encoding="utf-8")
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


# --- HTML ------------------------------------------------------------------------------

CSS = """
body{font-family:sans-serif;max-width:72em;margin:1em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.5em 0 1em;font-size:90%}
td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}
th{background:#eee} td:first-child,th:first-child{text-align:left}
.note{color:#8a4b00} figure{display:inline-block;margin:.5em}
figcaption{font-size:85%;color:#555} .caption{color:#444;font-style:italic}
.banner{background:#fff3cd;border:2px solid #c98a00;padding:.5em 1em;font-weight:bold}
pre{background:#f6f6f6;padding:.5em;white-space:pre-wrap}
"""


def _e(x: object) -> str:
    return html.escape(str(x))


def _fmt(x: object) -> str:
    if isinstance(x, float | np.floating):
        if not np.isfinite(x):
            return "–"
        if x != 0 and (abs(x) < 1e-3 or abs(x) >= 1e5):
            return f"{x:.3g}"
        return f"{x:.4g}"
    return str(x)


def _table(df: pd.DataFrame, index: bool = False) -> str:
    if index:
        df = df.reset_index()
    head = "".join(f"<th>{_e(c)}</th>" for c in df.columns)
    body = "".join(
        "<tr>" + "".join(f"<td>{_e(_fmt(v))}</td>" for v in row) + "</tr>"
        for row in df.itertuples(index=False)
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def _slug(s: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in s)


def _notes(notes: list[str]) -> str:
    return "".join(f'<p class="note">{_e(n)}</p>' for n in notes)


def _estimate_text(row: pd.Series) -> str:
    """'−3.2 s [−5.1, −1.3]' or 'odds ratio 0.41 [0.2, 0.83]'."""
    if not np.isfinite(row["estimate"]):
        return "–"
    ci = f"[{_fmt(row['ci_low'])}, {_fmt(row['ci_high'])}]"
    if row["effect"] in ("odds ratio", "rate ratio"):
        return f"{row['effect']} {_fmt(row['estimate'])} {ci}"
    return f"{_fmt(row['estimate'])} {row['unit']} {ci}"


def _contrasts_view(rows: pd.DataFrame) -> pd.DataFrame:
    view = pd.DataFrame(
        {
            "contrast": rows["b"] + " − " + rows["a"],
            "family": rows["family"],
            "estimate [95 % CI]": rows.apply(_estimate_text, axis=1),
            "df": rows["df"],
            "p": rows["p"],
            "p (Holm, primary)": rows["p_holm"],
            "verdict": rows["verdict"],
            "robustness: Wilcoxon p": rows["rank_p"],
            "rank-biserial r": rows["rank_biserial"],
            "d_z": rows["dz"],
            "d_z 95 % CI": rows.apply(
                lambda r: f"[{_fmt(r['dz_low'])}, {_fmt(r['dz_high'])}]", axis=1
            ),
        }
    )
    if rows["kind"].eq("time").any():
        view["robustness: Cox hazard ratio of completing"] = rows["cox_hr"]
        view["Cox p"] = rows["cox_p"]
    if rows["note"].fillna("").ne("").any():
        view["note"] = rows["note"]
    return view


def _metric_html(cmp: Comparison, contrasts: pd.DataFrame, figure: str | None, anchor: str) -> str:
    m = cmp.metric
    parts = [
        f"<h3 id='{anchor}'>{_e(m.name)} [{_e(m.unit)}]</h3>",
        f"<p class='caption'>{_e(m.definition)}; "
        + (
            "smaller is better"
            if m.direction < 0
            else "larger is better"
            if m.direction > 0
            else "no better direction"
        )
        + f". Kind: {_e(m.kind)}.</p>",
        f"<p>{cmp.n_participants} participants, {cmp.n_trials} observations used, "
        f"{cmp.n_excluded} excluded, {cmp.n_missing} without a value.</p>",
        _table(cmp.descriptives),
    ]
    if cmp.no_success:
        parts.append(
            f"<p class='note'>No successful trial in: {_e(', '.join(cmp.no_success))}.</p>"
        )
    if cmp.fit is not None:
        parts.append(f"<p>Model: {_e(cmp.fit.model)}</p>")
        est = cmp.fit.mode_estimates
        parts.append("<p>Estimate per mode (95 % CI):</p>" + _table(est))
        rows = contrasts.loc[contrasts["metric"] == m.name]
        if len(rows):
            parts.append("<p>Contrasts (b − a):</p>" + _table(_contrasts_view(rows)))
    if cmp.by_group is not None:
        parts.append("<p>Mean per mode by skill group (descriptive):</p>" + _table(cmp.by_group))
    parts.append(_notes(cmp.notes))
    if figure:
        parts.append(_figure(figure, f"{m.name} by mode"))
    return "\n".join(parts)


def _design_html(data: StudyData, r: StudyResults) -> str:
    t = r.table
    sessions = data.sessions.loc[data.sessions["study"] == r.study]
    kept = t["excluded"] == ""
    counts = pd.DataFrame(
        {
            "participants": [t["participant"].nunique()],
            "sessions": [len(sessions)],
            "trials planned": [len(t)],
            "trials analysed": [int(kept.sum())],
            "excluded": [int((~kept).sum())],
        }
    )
    reasons = t.loc[~kept, "excluded"].value_counts().rename_axis("reason").rename("trials")
    outcomes = (
        t.assign(outcome=t["outcome"].fillna("none"))
        .loc[t["excluded"] != "practice"]
        .groupby(["mode", "outcome"]).size().unstack("outcome", fill_value=0)
        .reindex(r.modes)
    )  # fmt: skip
    systems = ", ".join(sorted({str(s) for s in t["system"].dropna()}))
    counterbalance = ", ".join(sorted({str(s) for s in sessions["counterbalance"].dropna()}))
    parts = [
        f"<p>System: {_e(systems)}. Modes (reference first): {_e(', '.join(r.modes))}. "
        f"Counterbalancing: {_e(counterbalance or 'not recorded')}.</p>",
        _table(counts),
        "<p>Outcomes per mode (measured trials; time-outs and failures are results and are "
        "kept, aborted trials are excluded):</p>",
        _table(outcomes, index=True),
    ]
    if len(reasons):
        parts += ["<p>Excluded trials by reason:</p>", _table(reasons.to_frame(), index=True)]
    parts.append("<p>Condition order per participant (from session.json):</p>")
    parts.append(
        _table(sessions[["participant", "session", "condition_order", "n_planned", "n_done"]])
    )
    balanced = is_balanced(r.balance)
    parts.append(
        "<p>Participants per mode and order position (non-practice trials): "
        + (
            "balanced."
            if balanced
            else "<span class='note'>not balanced</span>: mode and "
            "order position are partly confounded; read the order effects with care."
        )
        + "</p>"
    )
    parts.append(_table(r.balance, index=True))
    return "\n".join(parts)


def _primary_html(r: StudyResults) -> str:
    rows = r.contrasts.loc[r.contrasts["family"] == "primary"]
    if rows.empty:
        return "<p class='note'>No primary contrast could be tested.</p>"
    words = []
    for row in rows.itertuples(index=False):
        est = _estimate_text(pd.Series(row._asdict()))
        words.append(
            f"<li><b>{_e(row.metric)}</b>, {_e(row.b)} − {_e(row.a)}: {_e(est)}, "
            f"Holm p = {_e(_fmt(row.p_holm))}: {_e(row.verdict)}"
            + (f" ({_e(row.note)})" if isinstance(row.note, str) and row.note else "")
            + "</li>"
        )
    return (
        f"<p>{len(rows)} primary tests, family-wise α = {r.plan.alpha:g} (Holm).</p><ul>"
        + "".join(words)
        + "</ul>"
    )


def _error_rates_html(r: StudyResults) -> str:
    if not r.error_rates:
        return (
            "<p class='note'>Not checked for this report: run <code>atvs analyze DATA "
            "--check-error-rates</code> to simulate studies of this design with no effect "
            "and at the observed effect.</p>"
        )
    parts = []
    for e in r.error_rates:
        low, high = e.false_positive_interval()
        parts.append(
            f"<p><b>{_e(e.metric)}</b>: {e.n} simulated studies of this design "
            f"({_e(e.method)}). With no mode effect the primary tests rejected "
            f"{e.false_positive:.1%} of the time per contrast (95 % MC interval "
            f"{low:.1%}–{high:.1%}; nominal {r.plan.alpha:.0%}), and at least one contrast "
            f"after Holm in {e.familywise:.1%} of studies.</p>"
        )
        if e.power:
            power = pd.DataFrame(
                {"contrast": list(e.power), "power at the observed effect": list(e.power.values())}
            )
            parts.append(_table(power))
    return "\n".join(parts)


def _contents(results: list[StudyResults]) -> str:
    items = []
    for r in results:
        s = _slug(r.study)
        sub = [
            f"<li><a href='#{s}-design'>Design</a></li>",
            f"<li><a href='#{s}-plan'>Analysis plan</a></li>",
            f"<li><a href='#{s}-primary'>Primary results</a></li>",
            f"<li><a href='#{s}-rates'>Error rates</a></li>",
            "<li>Metrics: "
            + ", ".join(
                f"<a href='#{s}-{c.metric.name}'>{_e(c.metric.name)}</a>"
                for c in [*r.comparisons, *([r.tlx] if r.tlx else [])]
            )
            + "</li>",
            f"<li><a href='#{s}-trajectories'>Trajectories and learning</a></li>",
        ]
        items.append(f"<li><a href='#{s}'>Study {_e(r.study)}</a><ul>{''.join(sub)}</ul></li>")
    items.append("<li><a href='#problems'>Problems and missing data</a></li>")
    return "<h2>Contents</h2><ul>" + "".join(items) + "</ul>"


def render_html(data: StudyData, results: list[StudyResults]) -> str:
    """The report page."""
    from analysis.plan import describe

    simulated = any(r.simulated for r in results)
    banner = f"<p class='banner'>{_e(SIMULATED_BANNER)}</p>" if simulated else ""
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>ATVS study report{' (simulated participants)' if simulated else ''}</title>"
        f"<style>{CSS}</style></head><body>",
        banner,
        "<h1>ATVS study report</h1>",
        f"<p>Data: {_e(data.root)}. Tables: <a href='trials.csv'>trials.csv</a>, "
        "<a href='trials.parquet'>trials.parquet</a>, <a href='tlx.csv'>tlx.csv</a>, "
        "<a href='comparisons.csv'>comparisons.csv</a>, "
        "<a href='problems.csv'>problems.csv</a>.</p>",
        _contents(results),
    ]
    for r in results:
        s = _slug(r.study)
        parts.append(f"<h2 id='{s}'>Study {_e(r.study)}</h2>")
        parts.append(f"<h3 id='{s}-design'>Design</h3>")
        parts.append(_design_html(data, r))
        parts.append(f"<h3 id='{s}-plan'>Analysis plan</h3>")
        parts.append(f"<pre>{_e(describe(r.plan, r.modes, study=r.study))}</pre>")
        parts.append(f"<h3 id='{s}-primary'>Primary results</h3>")
        parts.append(_primary_html(r))
        parts.append(f"<h3 id='{s}-rates'>Error rates of the primary tests</h3>")
        parts.append(_error_rates_html(r))
        parts.append("<h3>Overview</h3>")
        parts.append(
            _table(
                pd.DataFrame(
                    [summary_row(c) for c in [*r.comparisons, *([r.tlx] if r.tlx else [])]]
                )
            )
        )
        parts.append("<h2>Results per metric</h2>")
        for cmp in [*r.comparisons, *([r.tlx] if r.tlx else [])]:
            parts.append(
                _metric_html(
                    cmp, r.contrasts, r.figures.get(cmp.metric.name), f"{s}-{cmp.metric.name}"
                )
            )
        if r.tlx is None:
            parts.append("<p class='note'>No NASA-TLX files were found.</p>")
        parts.append(f"<h2 id='{s}-trajectories'>Trajectories and learning</h2>")
        for caption in (
            "tip paths per mode",
            "learning curve: completion time",
            "authority over time",
        ):
            if caption in r.figures:
                parts.append(_figure(r.figures[caption], caption))
    parts.append("<h2 id='problems'>Problems and missing data</h2>")
    if data.problems:
        parts.append(
            _table(pd.DataFrame([p.__dict__ for p in data.problems])[["kind", "path", "message"]])
        )
    else:
        parts.append("<p>None: every planned trial has its files.</p>")
    parts.append(banner)
    parts.append("</body></html>")
    return "\n".join(parts)


def _figure(src: str, caption: str) -> str:
    return (
        f"<figure><img src='{_e(src)}' alt='{_e(caption)}'>"
        f"<figcaption>{_e(caption)}</figcaption></figure>"
    )
