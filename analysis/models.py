"""One model per kind of metric, each giving mode contrasts with small-sample inference.

All take a long table with columns ``participant``, ``mode``, ``order_position``,
``repetition`` and ``y`` (one row per trial or questionnaire) and return a `ModelFit`:
contrasts ``b − a`` on the model's scale, stated in the metric's unit (a difference) or
as a ratio (odds, rate, hazard), with t-based CIs and p-values.

Why these choices (each measured by simulating studies with no effect,
``tests/analysis/test_error_rates.py``):

* Repeated trials of one participant in one mode are not independent: people differ in
  how a mode suits them. The mixed model therefore has a participant × mode random
  intercept beside the participant one, and its contrasts use the *between-cell* degrees
  of freedom (cells − participants − cell-level fixed effects; the containment method):
  the information about a mode effect comes from cells, not trials.
* GEE sandwich covariances are biased low with a dozen clusters; the Mancl–DeRouen
  bias-reduced covariance with t(participants − 1) references holds the error rate.
* A mode with no success (or no event) in any trial separates the logistic (log-linear)
  model: its contrasts then fall back to the paired difference of participant
  proportions (means), and a note says so.
"""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
import statsmodels.api as sm
import statsmodels.formula.api as smf
from scipy import stats as sps
from statsmodels.duration.hazard_regression import PHReg
from statsmodels.tools.sm_exceptions import ConvergenceWarning

from analysis.catalogue import MODEL_SENTENCES, Kind

SUBJECT, MODE, ORDER, REPETITION = "participant", "mode", "order_position", "repetition"
CONTRAST_COLUMNS = ("a", "b", "effect", "estimate", "ci_low", "ci_high", "se", "df", "t", "p")
ESTIMATE_COLUMNS = ("mode", "estimate", "ci_low", "ci_high")


@dataclass
class ModelFit:
    """Contrasts (``CONTRAST_COLUMNS``), per-mode estimates, notes and variance parts."""

    model: str
    contrasts: pd.DataFrame
    mode_estimates: pd.DataFrame
    notes: list[str] = field(default_factory=list)
    variances: dict[str, float] = field(default_factory=dict)
    baseline: dict[str, float] = field(default_factory=dict)  # intercept and covariate slopes


def covariates(data: pd.DataFrame) -> list[str]:
    """The design's nuisance terms that vary in these data: order position (carry-over,
    fatigue) and repetition within a mode (learning). A term fixed by the mode (every
    participant in the same order) is confounded with it and left out."""
    return [
        c
        for c in (ORDER, REPETITION)
        if c in data and data[c].nunique() > 1 and (data.groupby(MODE)[c].nunique() > 1).any()
    ]


def _mode_term(mode: str, reference: str) -> str:
    return f"C({MODE}, Treatment(reference={reference!r}))[T.{mode}]"


def _formula(reference: str, covs: Sequence[str]) -> str:
    return f"y ~ C({MODE}, Treatment(reference={reference!r}))" + "".join(f" + {c}" for c in covs)


def _contrast_vector(names: Sequence[str], a: str, b: str, reference: str) -> np.ndarray:
    row = np.zeros(len(names))
    for mode, sign in ((b, 1.0), (a, -1.0)):
        if mode != reference:
            row[list(names).index(_mode_term(mode, reference))] += sign
    return row


def _t_rows(
    pairs: Sequence[tuple[str, str]],
    est: np.ndarray,
    se: np.ndarray,
    df: float,
    alpha: float,
    effect: str,
    exp: bool = False,
) -> pd.DataFrame:
    """Contrast rows from estimates and SEs with a t(df) reference; ``exp`` for ratios.

    Seven parameters: the rows' parts, as every model produces them; a dataclass would
    only rename them."""
    with np.errstate(invalid="ignore", divide="ignore"):
        t = est / se
    p = 2 * sps.t.sf(np.abs(t), df)
    q = sps.t.ppf(1 - alpha / 2, df)
    low, high = est - q * se, est + q * se
    if exp:
        est, low, high = np.exp(est), np.exp(low), np.exp(high)
    rows = [
        dict(
            a=a,
            b=b,
            effect=effect,
            estimate=float(est[i]),
            ci_low=float(low[i]),
            ci_high=float(high[i]),
            se=float(se[i]),
            df=float(df),
            t=float(t[i]),
            p=float(p[i]),
        )
        for i, (a, b) in enumerate(pairs)
    ]
    return pd.DataFrame(rows, columns=list(CONTRAST_COLUMNS))


def _quadratic_se(L: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Standard errors of the rows of ``L``·β (zero where rounding makes a variance < 0)."""
    return np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", L, cov, L), 0.0))


def _fit_notes(
    caught: list[warnings.WarningMessage],
    what: str,
    boundary: bool = False,
    converged: bool | None = None,
) -> list[str]:
    """One note for a model's warnings, in words, never the pasted messages."""
    text = " ".join(str(w.message) for w in caught)
    notes = []
    if "boundary" in text or "singular" in text.lower() or boundary:
        notes.append(
            f"{what}: a variance component is estimated at zero (on the boundary); the "
            "estimates stand, the tests keep their between-cell degrees of freedom"
        )
    if converged is None:
        converged = not any(issubclass(w.category, ConvergenceWarning) for w in caught)
    if not converged:
        notes.append(f"{what}: the optimiser reported a convergence problem; read with care")
    return notes


# --- continuous: linear mixed model ----------------------------------------------------


# Design matrices of recent mixed models by design: a simulated study differs from the
# data only in ``y``, and parsing the variance-component formula per participant costs
# 40 % of a fit. A memo of a pure function, so no state a result depends on.
_DESIGNS: dict[tuple[str, str, str, str], Any] = {}


def _mixed_model(data: pd.DataFrame, formula: str, group: str, vc: dict[str, str] | None) -> Any:
    response = formula.split("~", 1)[0].strip()
    design = pd.util.hash_pandas_object(data.drop(columns=[response]), index=False)
    key = (
        formula,
        group,
        repr(sorted((vc or {}).items())),
        hashlib.sha1(design.to_numpy()).hexdigest(),
    )
    template = _DESIGNS.get(key)
    if template is None:
        template = smf.mixedlm(formula, data, groups=data[group], re_formula="1", vc_formula=vc)
        if len(_DESIGNS) >= 16:
            _DESIGNS.pop(next(iter(_DESIGNS)))
        _DESIGNS[key] = template
    return sm.MixedLM(
        data[response].to_numpy(dtype=float),
        pd.DataFrame(template.exog, columns=template.exog_names),
        groups=template.groups,
        exog_re=template.exog_re,
        exog_vc=template.exog_vc,
    )


def fit_mixed(
    data: pd.DataFrame, formula: str, group: str, *, vc: dict[str, str] | None = None
) -> tuple[Any, list[warnings.WarningMessage]]:
    """REML fit of a linear mixed model with a random intercept per ``group`` (and the
    variance components ``vc``), to a tight tolerance; returns the result and warnings.

    BFGS to a gradient norm of 1e-8 matches an exact REML fit (lme4) to ~3e-7 in the
    standard errors, where statsmodels' default stopping rule gives ~1e-6. Near a
    boundary (a variance close to zero, common with a dozen participants) the gradient
    methods stall short of the maximum; Powell's derivative-free search then finds it
    (a higher restricted likelihood on pilot data), and the better fit is kept.
    """
    model = _mixed_model(data, formula, group, vc)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = model.fit(reml=True, method=["bfgs"], gtol=1e-8)
    if any(issubclass(w.category, ConvergenceWarning) for w in caught):
        with warnings.catch_warnings(record=True) as again:
            warnings.simplefilter("always")
            powell = model.fit(reml=True, method=["powell"])
        if powell.converged and (not result.converged or powell.llf >= result.llf):
            result, caught = powell, again
    return result, [w for w in caught if "Retrying" not in str(w.message)]


def between_cell_df(data: pd.DataFrame, n_modes: int, covs: Sequence[str]) -> float:
    """Denominator degrees of freedom of a mode contrast (containment method).

    Cells (participant × mode) carry the information about mode effects; from their
    number go one per participant, the mode terms and any covariate that is constant
    within every cell (order position in a blocked design).
    """
    cells = data.groupby([SUBJECT, MODE])
    n_cells = cells.ngroups
    cell_level = sum(1 for c in covs if (cells[c].nunique() <= 1).all())
    return float(max(1, n_cells - data[SUBJECT].nunique() - (n_modes - 1) - cell_level))


def mixed_contrasts(
    data: pd.DataFrame, modes: Sequence[str], pairs: Sequence[tuple[str, str]], alpha: float
) -> ModelFit:
    """Mode contrasts of a continuous metric from the participant × mode mixed model."""
    reference = modes[0]
    covs = covariates(data)
    replicated = bool((data.groupby([SUBJECT, MODE]).size() > 1).any())
    vc = {"cell": f"0 + C({MODE})"} if replicated else None
    notes: list[str] = []
    try:
        result, caught = fit_mixed(data, _formula(reference, covs), SUBJECT, vc=vc)
        k = result.k_fe
        names = list(result.fe_params.index)
        cov = np.asarray(result.cov_params())[:k, :k]
        beta = result.fe_params.to_numpy()
        if not np.all(np.isfinite(np.diag(cov))):
            raise np.linalg.LinAlgError("non-finite standard errors")
    except (np.linalg.LinAlgError, ValueError) as exc:
        fit = cell_means_contrasts(data, modes, pairs, alpha)
        fit.notes.insert(0, f"mixed model not fitted ({exc}); cell-means ANOVA used instead")
        return fit
    parts = [float(np.asarray(result.cov_re).squeeze()), *np.atleast_1d(result.vcomp)]
    boundary = min(parts) < 1e-6 * (max(parts) + result.scale)
    notes += _fit_notes(caught, "mixed model", boundary, bool(result.converged))
    df = between_cell_df(data, len(modes), covs)
    L = np.vstack([_contrast_vector(names, a, b, reference) for a, b in pairs])
    est, se = L @ beta, _quadratic_se(L, cov)
    contrasts = _t_rows(pairs, est, se, df, alpha, "difference")
    # mode means at the average order position and repetition
    means = np.zeros((len(modes), len(names)))
    means[:, 0] = 1.0
    for i, m in enumerate(modes):
        if m != reference:
            means[i, names.index(_mode_term(m, reference))] = 1.0
        for c in covs:
            means[i, names.index(c)] = float(data[c].mean())
    m_est, m_se = means @ beta, _quadratic_se(means, cov)
    q = sps.t.ppf(1 - alpha / 2, df)
    estimates = pd.DataFrame(
        {
            "mode": list(modes),
            "estimate": m_est,
            "ci_low": m_est - q * m_se,
            "ci_high": m_est + q * m_se,
        }
    )
    variances = {
        "participant": float(np.asarray(result.cov_re).squeeze()),
        "participant_x_mode": float(result.vcomp[0]) if replicated else float("nan"),
        "residual": float(result.scale),
    }
    baseline = {n: float(b) for n, b in zip(names, beta, strict=True) if n in ("Intercept", *covs)}
    return ModelFit(MODEL_SENTENCES["continuous"], contrasts, estimates, notes, variances, baseline)


def cell_means_contrasts(
    data: pd.DataFrame, modes: Sequence[str], pairs: Sequence[tuple[str, str]], alpha: float
) -> ModelFit:
    """Two-way ANOVA on participant × mode cell means (participant as a fixed block):
    the fallback when the mixed model cannot be fitted, exact for balanced designs."""
    reference = modes[0]
    cells = data.groupby([SUBJECT, MODE], as_index=False)[["y", *covariates(data)]].mean()
    covs = [c for c in covariates(cells) if c != REPETITION]
    formula = _formula(reference, covs) + f" + C({SUBJECT})"
    result = smf.ols(formula, cells).fit()
    names = list(result.params.index)
    L = np.vstack([_contrast_vector(names, a, b, reference) for a, b in pairs])
    cov = np.asarray(result.cov_params())
    est, se = L @ result.params.to_numpy(), _quadratic_se(L, cov)
    contrasts = _t_rows(pairs, est, se, float(result.df_resid), alpha, "difference")
    return ModelFit(
        "Two-way ANOVA on participant × mode cell means.",
        contrasts,
        _cell_mean_estimates(data, modes, alpha),
    )


def _cell_mean_estimates(data: pd.DataFrame, modes: Sequence[str], alpha: float) -> pd.DataFrame:
    """Per mode: the mean over participants of their cell means, with a t CI."""
    cells = data.groupby([MODE, SUBJECT])["y"].mean()
    rows = []
    for m in modes:
        v = cells.loc[m].to_numpy(dtype=float) if m in cells.index.get_level_values(0) else []
        n = len(v)
        mean = float(np.mean(v)) if n else float("nan")
        half = (
            float(sps.t.ppf(1 - alpha / 2, n - 1) * np.std(v, ddof=1) / np.sqrt(n))
            if n > 1
            else float("nan")
        )
        rows.append({"mode": m, "estimate": mean, "ci_low": mean - half, "ci_high": mean + half})
    return pd.DataFrame(rows, columns=list(ESTIMATE_COLUMNS))


def paired_difference_rows(
    data: pd.DataFrame, pairs: Sequence[tuple[str, str]], alpha: float, effect: str
) -> pd.DataFrame:
    """Paired t on participant cell means per pair (the fallback under separation)."""
    wide = data.groupby([SUBJECT, MODE])["y"].mean().unstack(MODE)
    frames = []
    for a, b in pairs:
        d = (
            (wide[b] - wide[a]).dropna().to_numpy(dtype=float)
            if {a, b} <= set(wide)
            else np.array([])
        )
        n = d.size
        se = np.array([np.std(d, ddof=1) / np.sqrt(n) if n > 1 else np.nan])
        frames.append(
            _t_rows(
                [(a, b)], np.array([d.mean() if n else np.nan]), se, max(n - 1, 1), alpha, effect
            )
        )
    return pd.concat(frames, ignore_index=True)


# --- binary and count: GEE -------------------------------------------------------------


def gee_contrasts(
    data: pd.DataFrame,
    modes: Sequence[str],
    pairs: Sequence[tuple[str, str]],
    alpha: float,
    kind: Kind,
) -> ModelFit:
    """Logistic (``binary``) or Poisson (``count``) GEE with participant clusters."""
    family = sm.families.Binomial() if kind == "binary" else sm.families.Poisson()
    effect = "odds ratio" if kind == "binary" else "rate ratio"
    fallback = "difference in proportion" if kind == "binary" else "difference in mean count"
    notes: list[str] = []
    low, high = data.groupby(MODE)["y"].min(), data.groupby(MODE)["y"].max()
    # all 0 or all 1 (binary), all 0 (count): the mode's log-odds or log-rate is infinite
    degenerate = [m for m in modes if high[m] == 0 or (kind == "binary" and low[m] == high[m])]
    contrasts = paired_difference_rows(data, pairs, alpha, fallback)
    if degenerate:
        what = "the same outcome in every trial" if kind == "binary" else "no event in any trial"
        notes.append(
            f"{', '.join(degenerate)}: {what}; the {effect} is not estimable, so contrasts "
            f"with it are the paired {fallback} of participant means"
        )
    fitted = [m for m in modes if m not in degenerate]
    fit_pairs = [i for i, (a, b) in enumerate(pairs) if a in fitted and b in fitted]
    if fit_pairs:
        sub = data.loc[data[MODE].isin(fitted)].reset_index(drop=True)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                model = smf.gee(
                    _formula(fitted[0], covariates(sub)),
                    SUBJECT,
                    sub,
                    family=family,
                    cov_struct=sm.cov_struct.Exchangeable(),
                )
                result = model.fit(cov_type="bias_reduced")
            names = list(result.params.index)
            chosen = [pairs[i] for i in fit_pairs]
            L = np.vstack([_contrast_vector(names, a, b, fitted[0]) for a, b in chosen])
            est = L @ result.params.to_numpy()
            se = _quadratic_se(L, np.asarray(result.cov_params()))
            if not np.all(np.isfinite(se)) or not np.all(se > 0):
                raise ValueError("non-finite standard errors")
            df = max(sub[SUBJECT].nunique() - 1, 1)
            rows = _t_rows(chosen, est, se, df, alpha, effect, exp=True)
            contrasts.iloc[fit_pairs] = rows.to_numpy()
            notes += _fit_notes(caught, "GEE")
        except (np.linalg.LinAlgError, ValueError) as exc:
            notes.append(f"GEE not fitted ({exc}); paired {fallback} of participant means instead")
    estimates = _cell_mean_estimates(data, modes, alpha)
    bounds = (0.0, 1.0) if kind == "binary" else (0.0, np.inf)  # a share, a count
    estimates[["ci_low", "ci_high"]] = estimates[["ci_low", "ci_high"]].clip(*bounds)
    return ModelFit(MODEL_SENTENCES[kind], contrasts, estimates, notes)


# --- completion time: time to event ----------------------------------------------------


def cox_contrasts(
    data: pd.DataFrame, modes: Sequence[str], pairs: Sequence[tuple[str, str]], alpha: float
) -> tuple[pd.DataFrame, list[str]]:
    """Hazard ratios of completing (b vs a) from a Cox model stratified by participant
    with cluster-robust covariance; ``data`` has ``time`` and ``event`` (1 = done)."""
    reference = modes[0]
    events = data.groupby(MODE)["event"].sum()
    never = [m for m in modes if events.get(m, 0) == 0]
    X = pd.get_dummies(data[MODE]).reindex(columns=list(modes), fill_value=False)
    X = X.drop(columns=[reference, *[m for m in never if m != reference]]).astype(float)
    for c in covariates(data):
        X[c] = data[c].to_numpy(dtype=float)
    notes = []
    if never:
        notes.append(
            f"Cox model: {', '.join(never)} never completed; "
            "hazard ratios with it are not estimable"
        )
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            model = PHReg(
                data["time"].to_numpy(dtype=float),
                X.to_numpy(),
                status=data["event"].to_numpy(dtype=float),
                strata=data[SUBJECT].astype(str).to_numpy(),
            )
            result = model.fit(groups=data[SUBJECT].astype(str).to_numpy())
        notes += _fit_notes(caught, "Cox model")
        beta, cov = np.asarray(result.params), np.asarray(result.cov_params())
    except (np.linalg.LinAlgError, ValueError) as exc:
        return pd.DataFrame(columns=["a", "b", "hr", "hr_low", "hr_high", "p"]), [
            f"Cox model not fitted: {exc}"
        ]
    cols = list(X.columns)
    rows = []
    z = sps.norm.ppf(1 - alpha / 2)
    for a, b in pairs:
        if a in never or b in never:
            rows.append(dict(a=a, b=b, hr=np.nan, hr_low=np.nan, hr_high=np.nan, p=np.nan))
            continue
        v = np.zeros(len(cols))
        for mode, sign in ((b, 1.0), (a, -1.0)):
            if mode != reference:
                v[cols.index(mode)] += sign
        est, se = float(v @ beta), float(np.sqrt(v @ cov @ v))
        p = float(2 * sps.norm.sf(abs(est / se))) if se > 0 else np.nan
        low, high = np.exp(est - z * se), np.exp(est + z * se)
        rows.append(dict(a=a, b=b, hr=np.exp(est), hr_low=low, hr_high=high, p=p))
    return pd.DataFrame(rows), notes


def fit_model(
    kind: Kind,
    data: pd.DataFrame,
    modes: Sequence[str],
    pairs: Sequence[tuple[str, str]],
    alpha: float,
) -> ModelFit:
    """The primary model of a metric of ``kind`` (time: ``y`` is the restricted time)."""
    if kind in ("binary", "count"):
        return gee_contrasts(data, modes, pairs, alpha, kind)
    fit = mixed_contrasts(data, modes, pairs, alpha)
    if kind == "time":
        fit.model = MODEL_SENTENCES["time"]
    return fit
