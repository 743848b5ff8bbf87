"""Within-participant comparison of shared-control modes, metric by metric.

Each metric is compared by the model of its kind (``analysis.models``; one sentence of
each is in the report): a mixed model for continuous metrics, time to event with the
time limit as censoring for completion time, GEE for success and counts. That model
alone answers each declared contrast; the Wilcoxon signed-rank test on participant means
is shown beside it as a robustness column, never as a second verdict.

Which contrasts are confirmatory is declared in the protocol (``analysis.plan``): Holm's
correction runs over the primary family (every contrast of every primary metric) across
metrics (``contrast_table``); everything else is labelled exploratory.

Effect sizes per pair: the model's estimate in the metric's unit with its CI, Cohen's
d_z of participant means with a bootstrap 95 % CI (seeded, so a report is reproducible),
and the matched-pairs rank-biserial correlation (Kerby 2014, "The simple difference
formula", Comprehensive Psychology 3:11.IT.3.1).

A test the data cannot support (too few participants, one mode, no variation) is not
run; the comparison carries a note saying why instead of a meaningless p.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats as sps

from analysis.catalogue import ALL_METRICS, Metric
from analysis.models import MODE, ORDER, REPETITION, SUBJECT, ModelFit, cox_contrasts, fit_model
from analysis.plan import AnalysisPlan

# A random intercept needs several participants to be estimated at all; with fewer
# than 3 the between-participant variance is a guess.
MIN_PARTICIPANTS = 3
# With n pairs the smallest two-sided exact Wilcoxon p is 2/2**n: 0.0625 at n = 5, so
# fewer than 6 pairs can never reach 0.05.
MIN_PAIRS_WILCOXON = 6
BOOTSTRAP_RESAMPLES = 1999
ALPHA = 0.05

# Outcomes that are results of the task (kept); an aborted trial is an exclusion.
TASK_OUTCOMES = ("success", "timeout", "failed")


@dataclass
class Comparison:
    """Everything computed for one metric. ``fit`` is ``None`` when no test was run."""

    metric: Metric
    modes: list[str]
    pairs: list[tuple[str, str]]
    n_participants: int
    n_trials: int
    n_excluded: int
    n_missing: int
    descriptives: pd.DataFrame
    data: pd.DataFrame  # the long table the model read (``analysis_values``, modes kept)
    fit: ModelFit | None = None
    robustness: pd.DataFrame | None = None
    cox: pd.DataFrame | None = None
    by_group: pd.DataFrame | None = None
    no_success: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def holm(pvalues: Sequence[float], alpha: float = ALPHA) -> np.ndarray:
    """Holm (1979) step-down adjusted p-values, NaNs passed through.

    The k-th smallest of m p-values times (m − k + 1), made non-decreasing, at most 1;
    ``alpha`` does not enter adjusted p-values (kept so callers name their level).
    Written out rather than statsmodels' ``multipletests``, which gives the same values
    but runs a full garbage collection on every call (90 ms with a report's data
    loaded, 40 % of ``--check-error-rates``).
    """
    del alpha
    p = np.asarray(pvalues, dtype=float)
    out = np.full(p.shape, np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    if ok.size:
        order = ok[np.argsort(p[ok], kind="stable")]
        stepped = p[order] * np.arange(ok.size, 0, -1)
        out[order] = np.minimum(np.maximum.accumulate(stepped), 1.0)
    return out


# --- non-parametric route --------------------------------------------------------------


def friedman(wide: pd.DataFrame) -> dict[str, float]:
    """Friedman test over the columns (modes) of a participants × modes table."""
    res = sps.friedmanchisquare(*(wide[c].to_numpy(dtype=float) for c in wide.columns))
    return {"chi2": float(res.statistic), "df": float(wide.shape[1] - 1), "p": float(res.pvalue)}


def rank_biserial(diff: np.ndarray) -> float:
    """Matched-pairs rank-biserial correlation (T+ − T−) / (T+ + T−), zeros dropped.

    Kerby (2014), "The simple difference formula: an approach to teaching nonparametric
    correlation", Comprehensive Psychology 3:11.IT.3.1.
    """
    d = diff[np.isfinite(diff) & (diff != 0)]
    if d.size == 0:
        return float("nan")
    ranks = sps.rankdata(np.abs(d))
    plus, minus = ranks[d > 0].sum(), ranks[d < 0].sum()
    return float((plus - minus) / (plus + minus))


def bootstrap_ci(
    values: np.ndarray, statistic: Any, seed: int, level: float = 0.95
) -> tuple[float, float]:
    """BCa bootstrap CI of ``statistic`` of one sample (percentile if BCa degenerates)."""
    v = values[np.isfinite(values)]
    if v.size < 3 or np.ptp(v) == 0:
        return float("nan"), float("nan")
    for method in ("BCa", "percentile"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = sps.bootstrap(
                (v,),
                statistic,
                n_resamples=BOOTSTRAP_RESAMPLES,
                confidence_level=level,
                method=method,
                rng=np.random.default_rng(seed),
            )
        low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
        if np.isfinite(low) and np.isfinite(high):
            return low, high
    return float("nan"), float("nan")


def cohen_dz(diff: np.ndarray, axis: int = -1) -> Any:
    """Cohen's d_z: mean paired difference over its standard deviation (ddof 1)."""
    return np.mean(diff, axis=axis) / np.std(diff, axis=axis, ddof=1)


def wilcoxon_pairs(
    wide: pd.DataFrame, seed: int, *, pairs: Sequence[tuple[str, str]] | None = None
) -> pd.DataFrame:
    """Wilcoxon signed-rank test of pairs of columns (default: every pair), on the rows
    that have both, with effect sizes and Holm within the pairs."""
    rows = []
    for a, b in pairs if pairs is not None else itertools.combinations(wide.columns, 2):
        both = wide[[a, b]].dropna()
        diff = (both[b] - both[a]).to_numpy(dtype=float)
        row: dict[str, Any] = {"a": a, "b": b, "n": int(diff.size)}
        row["mean_diff"] = float(diff.mean())
        row["mean_low"], row["mean_high"] = bootstrap_ci(diff, np.mean, seed)
        row["dz"] = float(cohen_dz(diff)) if diff.size > 1 and np.std(diff) > 0 else float("nan")
        row["dz_low"], row["dz_high"] = bootstrap_ci(diff, cohen_dz, seed)
        row["rank_biserial"] = rank_biserial(diff)
        if diff.size < MIN_PAIRS_WILCOXON or np.all(diff == 0):
            row["W"], row["p"] = float("nan"), float("nan")
        else:
            res = sps.wilcoxon(both[b].to_numpy(dtype=float), both[a].to_numpy(dtype=float))
            row["W"], row["p"] = float(res.statistic), float(res.pvalue)
        rows.append(row)
    out = pd.DataFrame(rows, columns=["a", "b", "n", "mean_diff", "mean_low", "mean_high", "dz",
                                      "dz_low", "dz_high", "rank_biserial", "W", "p"])  # fmt: skip
    out["p_holm"] = holm(out["p"])
    return out


# --- one metric ------------------------------------------------------------------------


def analysis_values(table: pd.DataFrame, metric: Metric) -> pd.DataFrame:
    """The long table a metric's model reads: design columns and ``y`` (for ``time``
    also ``time``/``event``), kept rows only, rows without a value dropped."""
    data = pd.DataFrame(
        {
            SUBJECT: table[SUBJECT].astype(str).to_numpy(),
            MODE: table[MODE].astype(str).to_numpy(),
            ORDER: pd.to_numeric(table[ORDER]).to_numpy(dtype=float),
            REPETITION: pd.to_numeric(table[REPETITION]).to_numpy(dtype=float)
            if REPETITION in table
            else np.ones(len(table)),
        }
    )
    if metric.kind == "time":
        done = (table["outcome"] == "success").to_numpy()
        limit = pd.to_numeric(table["time_limit"]).to_numpy(dtype=float)
        limit = np.where(
            np.isfinite(limit), limit, pd.to_numeric(table["duration"]).to_numpy(float)
        )
        observed = table[metric.name].to_numpy(dtype=float)
        # not done within the limit (time-out or failure): censored at the limit
        data["y"] = np.where(done, np.minimum(observed, limit), limit)
        data["time"], data["event"], data["limit"] = data["y"], done.astype(float), limit
        valid = table["outcome"].isin(TASK_OUTCOMES).to_numpy() & np.isfinite(data["y"].to_numpy())
    else:
        data["y"] = table[metric.name].to_numpy(dtype=float)
        valid = np.isfinite(data["y"].to_numpy())
    return data.loc[valid].reset_index(drop=True)


def modes_and_pairs(
    data: pd.DataFrame, modes: Sequence[str] | None, plan: AnalysisPlan
) -> tuple[list[str], list[tuple[str, str]]]:
    """The modes with data (the reference first) and the plan's contrasts among them;
    every pair when the reference has no data."""
    present = set(data[MODE])
    modes = [m for m in (modes if modes is not None else dict.fromkeys(data[MODE])) if m in present]
    if plan.reference not in modes:
        return modes, list(itertools.combinations(modes, 2))
    modes = [plan.reference, *(m for m in modes if m != plan.reference)]
    return modes, plan.pairs(modes)


def compare_modes(
    table: pd.DataFrame,
    metric: str | Metric,
    *,
    modes: Sequence[str] | None = None,
    plan: AnalysisPlan | None = None,
    seed: int = 0,
) -> Comparison:
    """Compare the modes on ``metric`` within participants.

    ``table`` has one row per observation (trial, or TLX block) with columns
    ``participant``, ``mode``, ``order_position``, the metric, optionally
    ``repetition`` and ``excluded`` (non-empty string = left out) and, for completion
    time, ``outcome``, ``time_limit`` and ``duration``. ``modes`` fixes the order; the
    plan's reference mode goes first.
    """
    if isinstance(metric, str):  # a column not in the catalogue is compared as continuous
        metric = ALL_METRICS.get(metric) or Metric(metric, "", 0, "continuous", metric)
    plan = plan or AnalysisPlan()
    excluded = table["excluded"].fillna("") != "" if "excluded" in table else None
    kept = table.loc[~excluded] if excluded is not None else table
    data = analysis_values(kept, metric)
    modes, pairs = modes_and_pairs(data, modes, plan)
    data = data.loc[data[MODE].isin(modes)].reset_index(drop=True)

    cmp = Comparison(
        metric=metric,
        modes=list(modes),
        pairs=pairs,
        n_participants=int(data[SUBJECT].nunique()),
        n_trials=len(data),
        n_excluded=int(excluded.sum()) if excluded is not None else 0,
        n_missing=len(kept) - len(data),
        descriptives=_descriptives(data, kept, modes, metric),
        data=data,
    )
    _describe_outcomes(cmp, data, kept)
    if len(modes) < 2:
        cmp.notes.append("fewer than two modes have data: nothing to compare")
        return cmp
    if plan.reference not in modes:
        cmp.notes.append(f"the reference mode {plan.reference} has no data: all pairs compared")
    if data["y"].nunique() < 2:
        cmp.notes.append(f"{metric.name} has the same value in every trial: no test")
        return cmp
    if cmp.n_participants < MIN_PARTICIPANTS:
        cmp.notes.append(
            f"model not fitted: {cmp.n_participants} participant(s), "
            f"needs at least {MIN_PARTICIPANTS}"
        )
    else:
        cmp.fit = fit_model(metric.kind, data, modes, pairs, plan.alpha)
        cmp.notes.extend(cmp.fit.notes)
        if metric.kind == "time":
            cmp.cox, notes = cox_contrasts(data, modes, pairs, plan.alpha)
            cmp.notes.extend(notes)
    wide = data.groupby([SUBJECT, MODE])["y"].mean().unstack(MODE).reindex(columns=modes)
    cmp.robustness = wilcoxon_pairs(wide, seed, pairs=pairs)
    return cmp


def _describe_outcomes(cmp: Comparison, data: pd.DataFrame, kept: pd.DataFrame) -> None:
    """Modes without a success, values missing, and the skill-group split, on ``cmp``."""
    if cmp.metric.kind in ("time", "binary"):
        success = (
            kept.loc[kept[MODE].isin(cmp.modes)]
            .groupby(MODE)["outcome"]
            .apply(lambda o: bool((o == "success").any()))
        )
        cmp.no_success = [m for m in cmp.modes if not success.get(m, False)]
        if cmp.no_success:
            cmp.notes.append(f"no successful trial in {', '.join(cmp.no_success)}")
    if cmp.n_missing:
        cmp.notes.append(f"{cmp.n_missing} kept trial(s) have no value for {cmp.metric.name}")
    if "operator" in kept:
        cmp.by_group = _by_group(data, kept, cmp.modes)


def _descriptives(
    data: pd.DataFrame, kept: pd.DataFrame, modes: Sequence[str], metric: Metric
) -> pd.DataFrame:
    g = data.groupby(MODE)["y"]
    out = pd.DataFrame(
        {
            "participants": data.groupby(MODE)[SUBJECT].nunique(),
            "trials": g.size(),
            "mean": g.mean(),
            "sd": g.std(ddof=1),
            "median": g.median(),
        }
    )
    if metric.kind == "time":
        outcomes = kept.groupby(MODE)["outcome"]
        out = out.rename(columns={"mean": "restricted_mean"})
        out["completed"] = outcomes.apply(lambda o: int((o == "success").sum()))
        out["timeouts"] = outcomes.apply(lambda o: int((o == "timeout").sum()))
        out["failed"] = outcomes.apply(lambda o: int((o == "failed").sum()))
        out["median"] = data.groupby(MODE).apply(_km_median, include_groups=False)
    return out.reindex(list(modes)).rename_axis(MODE).reset_index()


def _km_median(group: pd.DataFrame) -> float:
    """Kaplan–Meier median completion time (NaN when fewer than half were done)."""
    times = np.sort(group.loc[group["event"] == 1, "time"].to_numpy(dtype=float))
    need = int(np.ceil(len(group) / 2))
    # censoring happens only at the limit, after every event: the KM median is the
    # empirical one of all trials, undefined when fewer than half completed
    return float(times[need - 1]) if len(times) >= need else float("nan")


def skill_group(operator: object) -> str:
    """The group of a participant: the simulated operator's skill label, else ''."""
    text = str(operator or "")
    return text.split(":", 1)[1] if text.startswith("simulated:") else ""


def _by_group(data: pd.DataFrame, kept: pd.DataFrame, modes: Sequence[str]) -> pd.DataFrame | None:
    groups = kept.groupby(SUBJECT)["operator"].first().map(skill_group)
    if groups.nunique() < 2:
        return None
    cells = data.assign(group=data[SUBJECT].map(groups)).groupby(["group", MODE])
    means = cells["y"].mean().unstack(MODE).reindex(columns=list(modes))
    means.insert(0, "participants", cells[SUBJECT].nunique().groupby("group").max())
    return means.rename_axis("group").reset_index()


# --- the study: families and verdicts ----------------------------------------------------

CONTRAST_TABLE_COLUMNS = (
    "metric", "kind", "unit", "family", "a", "b", "effect", "estimate", "ci_low", "ci_high",
    "df", "p", "p_holm", "verdict", "rank_p", "rank_biserial", "dz", "dz_low", "dz_high",
    "cox_hr", "cox_p", "note",
)  # fmt: skip


def contrast_table(comparisons: Sequence[Comparison], plan: AnalysisPlan) -> pd.DataFrame:
    """Every contrast of every metric, one row each, with its family and verdict.

    Holm runs over the rows of the primary family together; exploratory rows keep their
    unadjusted p and say so.
    """
    rows = []
    for cmp in comparisons:
        fit = cmp.fit.contrasts.set_index(["a", "b"]) if cmp.fit is not None else None
        rob = cmp.robustness.set_index(["a", "b"]) if cmp.robustness is not None else None
        cox = cmp.cox.set_index(["a", "b"]) if cmp.cox is not None and len(cmp.cox) else None
        for a, b in cmp.pairs:
            row: dict[str, Any] = dict.fromkeys(CONTRAST_TABLE_COLUMNS, np.nan)
            row.update(
                metric=cmp.metric.name,
                kind=cmp.metric.kind,
                unit=cmp.metric.unit,
                family="primary" if cmp.metric.name in plan.primary else "exploratory",
                a=a,
                b=b,
                effect="",
                note="; ".join(f"{m}: no successful trial" for m in cmp.no_success if m in (a, b)),
            )
            if fit is not None and (a, b) in fit.index:
                row.update(
                    {
                        k: fit.loc[(a, b), k]
                        for k in ("effect", "estimate", "ci_low", "ci_high", "df", "p")
                    }
                )
            if rob is not None and (a, b) in rob.index:
                r = rob.loc[(a, b)]
                row.update(
                    rank_p=r["p"],
                    rank_biserial=r["rank_biserial"],
                    dz=r["dz"],
                    dz_low=r["dz_low"],
                    dz_high=r["dz_high"],
                )
            if cox is not None and (a, b) in cox.index:
                row.update(cox_hr=cox.loc[(a, b), "hr"], cox_p=cox.loc[(a, b), "p"])
            rows.append(row)
    out = pd.DataFrame(rows, columns=list(CONTRAST_TABLE_COLUMNS))
    if out.empty:
        return out
    primary = (out["family"] == "primary").to_numpy()
    out.loc[primary, "p_holm"] = holm(out.loc[primary, "p"].to_numpy(dtype=float), plan.alpha)
    out["verdict"] = [verdict(r, plan.alpha) for r in out.itertuples(index=False)]
    return out


def verdict(row: Any, alpha: float) -> str:
    """Which mode is better, in words, from the primary model's contrast."""
    direction = ALL_METRICS[row.metric].direction if row.metric in ALL_METRICS else 0
    primary = row.family == "primary"
    p = row.p_holm if primary else row.p
    if not np.isfinite(p):
        return "not tested"
    ratio = row.effect in ("odds ratio", "rate ratio")
    shift = np.log(row.estimate) if ratio else row.estimate
    if p >= alpha:
        return "no reliable difference" + ("" if primary else " (exploratory)")
    if direction == 0:
        words = f"{row.b} {'higher' if shift > 0 else 'lower'} than {row.a}"
    else:
        better = shift * direction > 0
        words = f"{row.b} {'better' if better else 'worse'} than {row.a}"
    return words + ("" if primary else " (exploratory, unadjusted)")


# --- design ----------------------------------------------------------------------------


def order_balance(table: pd.DataFrame) -> pd.DataFrame:
    """Participants who had each mode at each order position (modes × positions).

    A complete counterbalancing (e.g. a Latin square with a multiple of k participants)
    has every cell equal.
    """
    kept = table.loc[~table["practice"].fillna(False).astype(bool)]
    counts = kept.groupby([MODE, ORDER])[SUBJECT].nunique().unstack(ORDER, fill_value=0)
    return counts.sort_index(axis=1)


def is_balanced(balance: pd.DataFrame) -> bool:
    """Whether every mode sits at every order position equally often."""
    values = balance.to_numpy()
    return values.size > 0 and bool((values == values.flat[0]).all())


def summary_row(cmp: Comparison) -> dict[str, Any]:
    """One line of the overview table of the report."""
    return {
        "metric": cmp.metric.name,
        "kind": cmp.metric.kind,
        "participants": cmp.n_participants,
        "observations": cmp.n_trials,
        "excluded": cmp.n_excluded,
        "missing": cmp.n_missing,
        "modes without success": ", ".join(cmp.no_success),
        "model": "fitted" if cmp.fit is not None else "not fitted",
    }
