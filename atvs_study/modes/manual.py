"""`manual` — direct control (thesis §2.2.1): the operator's references go straight to the
PIDs. With the sticks at rest every joint's reference is zero, so the velocity loops hold
the pose. The stick layout (joint or boom-tip control, §5.2.2) is the ``control`` parameter.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from atvs_study.modes.base import COMMON, Automation, Blend, CraneJoints
from atvs_study.modes.params import ModeSpec, ParamValue
from atvs_study.modes.stick_layout import OperatorRef
from sims.base import Observation

SPEC = ModeSpec(
    name="manual",
    summary="direct control (§2.2.1): the sticks drive the joints, no automation",
    params=COMMON,
)


class Manual:
    def __init__(self, machine: CraneJoints, params: Mapping[str, ParamValue]) -> None:
        self.machine = machine

    def arbitrate(self, op: OperatorRef, obs: Observation, auto: Automation) -> Blend:
        qd = self.machine.limit(op.qd)
        return Blend(qd_ref=qd, operator_ref=op.qd, automation_ref=np.zeros_like(qd), authority=1.0)
