"""Error rates shown, not claimed: the primary tests run on simulated studies of the
data's own design, once with no mode effect and once with the effects observed.

For a metric compared by the mixed model (continuous metrics and completion time) the
studies are drawn from the fitted model (parametric bootstrap, as simr does for lme4):
the same participants, modes, order positions and repetitions, the fitted covariate
effects and the fitted participant, participant × mode and residual variances;
completion times are held inside ``[0, time limit]`` as the censoring does. For success
and counts (GEE has no generative model) the no-effect studies permute the mode labels
of each participant's cells, which is exact under no effect whatever the dependence
within a participant; their power is not simulated.

Every simulated study is analysed by ``analysis.models.fit_model``, the code that
analyses the real data, and Holm runs over the metric's own contrasts.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np
import pandas as pd

from analysis.catalogue import Metric
from analysis.models import MODE, SUBJECT, ModelFit, fit_model
from analysis.plan import AnalysisPlan
from analysis.stats import holm
from analysis.workers import SERIAL, Workers

DEFAULT_SIMULATIONS = 200


@dataclass(frozen=True)
class ErrorRates:
    """Rejection rates of one metric's primary tests over ``n`` simulated studies."""

    metric: str
    n: int
    contrasts: int
    method: str
    false_positive: float  # mean over contrasts of the unadjusted rejection rate, no effect
    familywise: float  # any Holm-adjusted rejection among the metric's contrasts, no effect
    power: dict[str, float]  # per contrast "b − a": Holm-adjusted rejection at the observed effect

    def interval(self, rate: float, trials: int) -> tuple[float, float]:
        """Monte-Carlo 95 % interval of a rate over ``trials`` (Wilson)."""
        from statsmodels.stats.proportion import proportion_confint

        low, high = proportion_confint(round(rate * trials), trials, method="wilson")
        return float(low), float(high)

    def false_positive_interval(self) -> tuple[float, float]:
        """Over all contrasts of all studies (contrasts of one study are correlated, so
        the interval is somewhat too narrow)."""
        return self.interval(self.false_positive, self.n * self.contrasts)


def primary_pvalues(
    kind: str,
    data: pd.DataFrame,
    modes: Sequence[str],
    pairs: Sequence[tuple[str, str]],
    alpha: float,
) -> np.ndarray:
    """One simulated study analysed as ``atvs analyze`` would: its contrasts' p-values."""
    return fit_model(kind, data, modes, pairs, alpha).contrasts["p"].to_numpy(float)


def gaussian_draw(
    data: pd.DataFrame, fit: ModelFit, effects: dict[str, float], rng: np.random.Generator
) -> np.ndarray:
    """One study's ``y`` from the fitted mixed model, with the mode effects given."""
    v = fit.variances
    subjects = data[SUBJECT].to_numpy()
    cells = (data[SUBJECT] + "\x1f" + data[MODE]).to_numpy()
    _, s_idx = np.unique(subjects, return_inverse=True)
    _, c_idx = np.unique(cells, return_inverse=True)
    sd = {k: np.sqrt(max(v.get(k, 0.0), 0.0)) if np.isfinite(v.get(k, np.nan)) else 0.0 for k in v}
    y = (
        data["fitted_fixed"].to_numpy()
        + data[MODE].map(effects).fillna(0.0).to_numpy()
        + rng.normal(0.0, sd["participant"], s_idx.max() + 1)[s_idx]
        + rng.normal(0.0, sd["participant_x_mode"], c_idx.max() + 1)[c_idx]
        + rng.normal(0.0, sd["residual"], len(data))
    )
    if "limit" in data:
        y = np.clip(y, 0.0, data["limit"].to_numpy())
    return y


def fixed_part(data: pd.DataFrame, fit: ModelFit) -> np.ndarray:
    """The fitted intercept and covariate effects (order, repetition), no mode effect."""
    out = np.full(len(data), fit.baseline["Intercept"])
    for name, slope in fit.baseline.items():
        if name != "Intercept":
            out += slope * data[name].to_numpy(dtype=float)
    return out


def _permuted(data: pd.DataFrame, rng: np.random.Generator) -> pd.DataFrame:
    """The mode labels of each participant's cells shuffled (trials stay together)."""
    labels = data[MODE].to_numpy().copy()
    for _, rows in data.groupby(SUBJECT).indices.items():
        modes = pd.unique(labels[rows])
        shuffled = dict(zip(modes, rng.permutation(modes), strict=True))
        labels[rows] = [shuffled[m] for m in labels[rows]]
    return data.assign(**{MODE: labels})


def simulate_error_rates(
    data: pd.DataFrame,
    metric: Metric,
    modes: Sequence[str],
    pairs: Sequence[tuple[str, str]],
    plan: AnalysisPlan,
    fit: ModelFit,
    *,
    n: int = DEFAULT_SIMULATIONS,
    seed: int = 0,
    progress: bool = False,
    workers: Workers = SERIAL,
) -> ErrorRates:
    """False-positive rate and power of one metric's primary tests (see module doc).

    Ten parameters on purpose: the metric's table, its model and its contrasts are what
    one check needs (all from ``analysis.stats.compare_modes``), the rest are options.

    ``data`` is the metric's long table (``analysis.stats.analysis_values``) and ``fit``
    the model fitted to it. Every study is drawn first, in one sequence from the seeded
    generator, and then analysed in ``workers`` (a pool the caller keeps, `atvs
    analyze`'s for the whole report), so the rates do not depend on its size.
    """
    rng = np.random.default_rng([seed, *metric.name.encode()])
    gaussian = metric.kind in ("continuous", "time") and "Intercept" in fit.baseline
    if gaussian:
        data = data.assign(fitted_fixed=fixed_part(data, fit))
        reference = fit.mode_estimates.set_index("mode")["estimate"]
        effects = {m: float(reference[m] - reference[modes[0]]) for m in modes}
    studies = []  # the no-effect study, then (gaussian) the one at the observed effects
    for _ in range(n):
        studies.append(
            data.assign(y=gaussian_draw(data, fit, {}, rng)) if gaussian else _permuted(data, rng)
        )
        if gaussian:
            studies.append(data.assign(y=gaussian_draw(data, fit, effects, rng)))
    analyse = partial(primary_pvalues, metric.kind, modes=modes, pairs=pairs, alpha=plan.alpha)
    label = f"error rates {metric.name}" if progress else None
    pvalues = _map(analyse, studies, workers, label)
    nulls = pvalues[:: 2 if gaussian else 1]
    alts = pvalues[1::2] if gaussian else []
    null_hits = [p < plan.alpha for p in nulls]
    family_hits = [bool(np.nanmin(holm(p, plan.alpha), initial=1.0) < plan.alpha) for p in nulls]
    power_hits = [holm(p, plan.alpha) < plan.alpha for p in alts]
    power = (
        {
            f"{b} − {a}": float(r)
            for (a, b), r in zip(pairs, np.mean(power_hits, axis=0), strict=True)
        }
        if power_hits
        else {}
    )
    return ErrorRates(
        metric=metric.name,
        n=n,
        contrasts=len(pairs),
        method="parametric bootstrap of the fitted mixed model"
        if gaussian
        else "within-participant permutation of mode labels (no effect only)",
        false_positive=float(np.mean(null_hits)),
        familywise=float(np.mean(family_hits)),
        power=power,
    )


def _map(
    analyse: Callable[[pd.DataFrame], np.ndarray],
    studies: list[pd.DataFrame],
    workers: Workers,
    label: str | None,
) -> list[np.ndarray]:
    """``analyse`` of every study in order, in ``workers``, with a progress bar when
    ``label`` is given."""
    bar = None
    if label:
        from tqdm import tqdm

        bar = tqdm(total=len(studies), desc=label, unit="fit", leave=False)
    out = []
    for p in workers.map(analyse, studies):
        out.append(p)
        if bar:
            bar.update()
    if bar:
        bar.close()
    return out
