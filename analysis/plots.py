"""PNG figures for the report (matplotlib, Agg backend: no display needed).

Each function draws one figure from the tidy tables and writes it to the path given.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before pyplot: the report is made headless

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

DPI = 100
GRID = np.linspace(0.0, 1.0, 51)  # normalised trial time for curves over time


def _kept(table: pd.DataFrame) -> pd.DataFrame:
    return table.loc[table["excluded"].fillna("") == ""]


def _colours(modes: Sequence[str]) -> dict[str, tuple[float, ...]]:
    cmap = plt.get_cmap("tab10")
    return {m: cmap(i % 10) for i, m in enumerate(modes)}


def _save(fig: plt.Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def metric_by_mode(
    table: pd.DataFrame, metric: str, modes: Sequence[str], unit: str, path: Path
) -> Path:
    """Box plot of participant means per mode, the means as points, a line per participant."""
    means = (_kept(table).groupby(["participant", "mode"])[metric].mean().unstack("mode")).reindex(
        columns=list(modes)
    )
    fig, ax = plt.subplots(figsize=(1.6 + 1.3 * len(modes), 3.6))
    x = np.arange(len(modes))
    columns = [means[m].dropna().to_numpy() for m in modes]
    if any(len(c) for c in columns):
        ax.boxplot(
            [c if len(c) else [np.nan] for c in columns],
            positions=x,
            widths=0.5,
            showfliers=False,
        )
    rng = np.random.default_rng(0)  # fixed jitter: the same data draws the same picture
    jitter = rng.uniform(-0.08, 0.08, size=len(means))
    for k, (_, row) in enumerate(means.iterrows()):
        values = row.to_numpy(dtype=float)
        ax.plot(x + jitter[k], values, color="0.6", lw=0.8, zorder=1)
        ax.scatter(x + jitter[k], values, s=14, color="C0", zorder=2)
    ax.set_xticks(x, list(modes))
    ax.set_ylabel(f"{metric} [{unit}]")
    ax.set_title(f"{metric}: participant means per mode", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def tip_paths(
    table: pd.DataFrame, traces: dict[str, pd.DataFrame], modes: Sequence[str], path: Path
) -> Path:
    """Tip paths of every kept trial, one column per mode, same axes.

    The side view (x, z) always; a top view (x, y) too when the tip moves sideways at
    all (the forwarder's slewing crane). The planar loader has y = 0 throughout.
    """
    kept = _kept(table)
    shown = [traces[t] for t in kept["trial_id"] if t in traces]
    spread = [np.ptp(tr["tip_y"].to_numpy(dtype=float)) for tr in shown if "tip_y" in tr]
    views = [("tip_x", "tip_z")] + ([("tip_x", "tip_y")] if max(spread, default=0) > 1e-6 else [])
    fig, axes = plt.subplots(
        len(views),
        len(modes),
        figsize=(3.2 * len(modes), 3.2 * len(views)),
        sharex=True,
        sharey="row",
        squeeze=False,
    )
    colours = _colours(modes)
    for row, (xc, yc) in enumerate(views):
        for ax, mode in zip(axes[row], modes, strict=True):
            for tid in kept.loc[kept["mode"] == mode, "trial_id"]:
                tr = traces.get(tid)
                if tr is not None and {xc, yc} <= set(tr.columns):
                    ax.plot(tr[xc], tr[yc], color=colours[mode], alpha=0.35, lw=0.8)
            if row == 0:
                ax.set_title(mode, fontsize=10)
            if row == len(views) - 1:
                ax.set_xlabel("tip x [m]")
        axes[row][0].set_ylabel(f"{'side' if yc == 'tip_z' else 'top'}: {yc.replace('_', ' ')} [m]")
    fig.tight_layout()
    return _save(fig, path)


def learning_curve(
    table: pd.DataFrame, metric: str, modes: Sequence[str], unit: str, path: Path
) -> Path:
    """Metric over the trial index: each trial a dot, the mean per index and mode a line."""
    kept = _kept(table)
    colours = _colours(modes)
    fig, ax = plt.subplots(figsize=(6.0, 3.4))
    for mode in modes:
        sub = kept.loc[kept["mode"] == mode]
        ax.scatter(sub["index"], sub[metric], s=10, alpha=0.4, color=colours[mode])
        mean = sub.groupby("index")[metric].mean()
        ax.plot(mean.index, mean.to_numpy(), color=colours[mode], label=mode)
    ax.set_xlabel("trial index (run order)")
    ax.set_ylabel(f"{metric} [{unit}]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def authority_over_time(
    table: pd.DataFrame, traces: dict[str, pd.DataFrame], modes: Sequence[str], path: Path
) -> Path:
    """Operator authority over normalised trial time: mean and ±1 SD band per mode."""
    kept = _kept(table)
    colours = _colours(modes)
    fig, ax = plt.subplots(figsize=(6.0, 3.4))
    for mode in modes:
        curves = []
        for tid in kept.loc[kept["mode"] == mode, "trial_id"]:
            tr = traces.get(tid)
            if tr is None or "authority" not in tr.columns or len(tr) < 2:
                continue
            t = tr["t"].to_numpy(dtype=float)
            span = t[-1] - t[0]
            if span <= 0:
                continue
            curves.append(np.interp(GRID, (t - t[0]) / span, tr["authority"].to_numpy(float)))
        if not curves:
            continue
        c = np.vstack(curves)
        mean, sd = c.mean(axis=0), c.std(axis=0)
        ax.plot(GRID, mean, color=colours[mode], label=f"{mode} (n={len(curves)})")
        ax.fill_between(GRID, mean - sd, mean + sd, color=colours[mode], alpha=0.15)
    ax.set_xlabel("normalised trial time")
    ax.set_ylabel("operator authority")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def completion_curves(data: pd.DataFrame, modes: Sequence[str], limit: float, path: Path) -> Path:
    """Kaplan–Meier curves per mode: the share of trials not yet done over time.

    ``data`` is completion time's long table (``time``, ``event``); a trial not done
    within the limit is censored there, so a curve that stays up is a mode that times out.
    """
    from statsmodels.duration.survfunc import SurvfuncRight

    colours = _colours(modes)
    fig, ax = plt.subplots(figsize=(6.0, 3.6))
    for mode in modes:
        sub = data.loc[data["mode"] == mode]
        if sub.empty:
            continue
        sf = SurvfuncRight(sub["time"].to_numpy(float), sub["event"].to_numpy(float))
        t = np.concatenate([[0.0], sf.surv_times, [limit]])
        s = np.concatenate([[1.0], sf.surv_prob, [sf.surv_prob[-1] if len(sf.surv_prob) else 1.0]])
        ax.step(t, s, where="post", color=colours[mode], label=f"{mode} (n={len(sub)})")
    if np.isfinite(limit):
        ax.axvline(limit, color="0.5", ls=":", lw=1)
    ax.set_xlabel("time in trial [s] (dotted: time limit)")
    ax.set_ylabel("share of trials not yet done")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=8)
    ax.set_title("completion time: Kaplan–Meier per mode", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def estimates_by_mode(estimates: pd.DataFrame, metric: str, unit: str, path: Path) -> Path:
    """Per-mode estimate with its 95 % CI (proportions, mean counts) as points and bars."""
    fig, ax = plt.subplots(figsize=(1.6 + 1.3 * len(estimates), 3.4))
    x = np.arange(len(estimates))
    est = estimates["estimate"].to_numpy(float)
    low = est - estimates["ci_low"].to_numpy(float)
    high = estimates["ci_high"].to_numpy(float) - est
    ax.errorbar(x, est, yerr=np.vstack([low, high]), fmt="o", capsize=4, color="C0")
    ax.set_xticks(x, list(estimates["mode"]))
    ax.set_ylabel(f"{metric} [{unit}]")
    ax.set_title(f"{metric}: mean over participants, 95 % CI", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)
