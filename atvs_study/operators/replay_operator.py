"""Feeds logged operator input back, one recorded control step per call (re-simulation).

The samples table (docs/data-layout.md) holds the operator's axes as ``ax_<axis>`` and
buttons as ``btn_<button>`` for every control step. Re-simulating a trial means running
the same system, mode, scenario and seed with this operator in place of the person.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from atvs_study.operators.base import AXES, BUTTONS, Operator, OperatorInput
from sims.base import Observation


class ReplayExhausted(RuntimeError):
    """The loop asked for more steps than the log holds."""


class ReplayOperator(Operator):
    """Returns row ``k`` of the logged input on the ``k``-th call.

    Each call checks that the loop's time matches the logged time of that row within
    ``tolerance`` (default: half a control period), so a replay that drifts off the log
    (another control rate, a skipped step) fails loudly instead of feeding wrong input.
    """

    def __init__(self, samples: pd.DataFrame, *, tolerance: float | None = None) -> None:
        missing = [f"ax_{a}" for a in AXES if f"ax_{a}" not in samples.columns]
        missing += [f"btn_{b}" for b in BUTTONS if f"btn_{b}" not in samples.columns]
        if missing:
            raise KeyError(f"samples table lacks input columns: {', '.join(missing)}")
        self.axes = samples[[f"ax_{a}" for a in AXES]].to_numpy(dtype=float, copy=True)
        self.buttons = samples[[f"btn_{b}" for b in BUTTONS]].to_numpy(dtype=bool, copy=True)
        self.times = samples["t"].to_numpy(dtype=float, copy=True)
        if tolerance is None:
            period = float(np.median(np.diff(self.times))) if len(self.times) > 1 else 0.01
            tolerance = 0.5 * period
        self.tolerance = tolerance
        self.index = 0

    def __len__(self) -> int:
        return len(self.times)

    @property
    def exhausted(self) -> bool:
        return self.index >= len(self.times)

    def act(self, view: Observation, guidance: np.ndarray, t: float) -> OperatorInput:
        k = self.index
        if k >= len(self.times):
            raise ReplayExhausted(f"the log has {len(self.times)} steps; step {k} was asked for")
        if abs(self.times[k] - t) > self.tolerance:
            raise ValueError(
                f"replay out of step: row {k} was logged at t={self.times[k]:.6f} s, "
                f"the loop is at t={t:.6f} s"
            )
        self.index += 1
        return OperatorInput(self.axes[k].copy(), self.buttons[k].copy())
