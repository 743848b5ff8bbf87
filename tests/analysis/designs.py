"""Simulated study designs with known variance components, for the error-rate tests.

A study of ``participants`` × ``modes`` × ``trials`` in a rotated (Latin) order, with a
participant, a participant × mode and a trial variance component; optionally unbalanced
(one participant missing a mode, every third cell with two fewer trials).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

MODES = ("manual", "blending", "trajectory", "replanning", "guidance", "autonomous")


@dataclass(frozen=True)
class Variances:
    """Shares of the total variance (they sum to 1, so an effect of 0.8 is d = 0.8 in
    the sense of Westfall, Kenny & Judd 2014: difference over the root of the summed
    variance components)."""

    participant: float = 0.5
    participant_x_mode: float = 0.1
    trial: float = 0.4


def design(participants: int = 12, trials: int = 4, *, unbalanced: bool = False) -> pd.DataFrame:
    """The rows of a study: participant, mode, order position, repetition."""
    rows = []
    k = len(MODES)
    for p in range(participants):
        for pos in range(k):
            m = (p + pos) % k
            if unbalanced and p == 0 and m == 3:
                continue  # this participant never did that mode
            n = trials - 2 if unbalanced and (p + m) % 3 == 0 else trials
            rows += [
                dict(participant=f"P{p + 1:02d}", mode=MODES[m], order_position=pos + 1,
                     repetition=r + 1)
                for r in range(n)
            ]  # fmt: skip
    return pd.DataFrame(rows)


def draw(
    rows: pd.DataFrame,
    rng: np.random.Generator,
    v: Variances = Variances(),
    effects: dict[str, float] | None = None,
    order_slope: float = 0.05,
) -> pd.DataFrame:
    """One study's ``y`` for ``rows``: mode effects (default none), a small order
    effect, and the three random parts."""
    subjects = {s: rng.normal(0, np.sqrt(v.participant)) for s in rows["participant"].unique()}
    cells = {
        c: rng.normal(0, np.sqrt(v.participant_x_mode))
        for c in dict.fromkeys(zip(rows["participant"], rows["mode"], strict=True))
    }
    y = (
        rows["participant"].map(subjects).to_numpy()
        + np.array([cells[c] for c in zip(rows["participant"], rows["mode"], strict=True)])
        + rng.normal(0, np.sqrt(v.trial), len(rows))
        + order_slope * rows["order_position"].to_numpy()
        + rows["mode"].map(effects or {}).fillna(0.0).to_numpy()
    )
    return rows.assign(y=y)
