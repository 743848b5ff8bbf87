"""The simulated operator's hand over one control period, compiled (`hand_step`).

Between two looks the operator's hand is all that runs (`SimulatedOperator.act`): the
neuromuscular lag toward the current submovement's plan with its tremor, the compliant
hand pushed off by the rendered guidance force, and the stick's 16-bit reading. In
numpy that was about fourteen calls on six numbers every period, more than half of the
operator's cost on the periods it does not look; here it is one kernel, with each
element's arithmetic in the order the numpy calls did it, so the readings are the same
floats. The tremor's draws stay outside, from the operator's own generator.
"""

from __future__ import annotations

import numpy as np

from atvs_study.operators.base import AXIS_COUNTS
from sims.jit import IN_1D, IN_2D, kernel

_COUNTS = float(AXIS_COUNTS)


@kernel(f"void({IN_1D}, f8, {IN_1D}, {IN_1D}, f8, {IN_2D}, f8, i8[::1], f8[::1], f8[::1])")
def hand_step(z, tremor, plan, hand, alpha, guidance, stiffness, guide_axes, new, reading):
    """Into ``new`` the hand after the period and into ``reading`` the stick's reading,
    from the standard normal draws ``z``, the ``plan`` it moves toward over the lag
    factor ``alpha`` (1 − e^(−dt/T_N)), and the ``guidance`` force (2, 2) that moves the
    stick off the hand by force/``stiffness`` on ``guide_axes`` (its rows' x, y in order).
    Written into arrays the caller made: a kernel that returns new arrays pays numba's
    boxing of each (about half of this one's call).

    Per element as the numpy it replaced: drive = ((z·tremor + 1)·plan − hand)·alpha,
    hand + drive; the stick's reading as `axis_reading` (np.rint of position·32768,
    clipped to the counts, over 32768; NaN passes the clip as np.clip lets it)."""
    n = z.shape[0]
    for k in range(n):
        drive = z[k] * tremor
        drive = drive + 1.0
        drive = drive * plan[k]
        drive = drive - hand[k]
        drive = drive * alpha
        new[k] = hand[k] + drive
    stick = new.copy()
    for j in range(guide_axes.shape[0]):
        a = guide_axes[j]
        stick[a] = stick[a] + guidance[j // 2, j % 2] / stiffness
    lo, hi = -_COUNTS, _COUNTS - 1.0
    for k in range(n):
        c = np.rint(stick[k] * _COUNTS)
        c = c if (c > lo or c != c) else lo
        c = c if (c < hi or c != c) else hi
        reading[k] = c / _COUNTS
