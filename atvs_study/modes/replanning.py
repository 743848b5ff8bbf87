"""`replanning` — interaction with the motion planner (thesis §6.2.3, third test of §7.1.1).

The operator does not add velocity; the operator's input changes the plan, and the
automation tracks the plan (follow-the-carrot, as in `trajectory`). The input is split
at the tip's progress point into its component along the path and across it:

* across the path: a way point is predicted, ``p* = tip + v_across·horizon``, and the
  planner regenerates the leg from the tip through ``p*`` to the leg's end, within the
  same control period (`atvs bench`, section automation, measures a re-plan against
  the period). This also covers the thesis's "predicted start point": the new path
  starts at the tip, runs to ``p*`` and on from there. The way point lies beside the
  tip, a kink the new path starts with, which a path re-planned every period (an
  operator holding a sideways push) slows for every period. A way point that leads the
  tip (carried on at its velocity, or at its speed along the path) removes the kink
  but feeds each re-plan's detour into the next one's way point: co-driving simulated
  operators, who push all the time, sent the forwarder's tip metres away from the log
  and every replanning trial of a dry run timed out (issue 24, left open).
  Where the tip or the way point is walled in — the carried load within the obstacles'
  margins, as when it is lowered between the forwarder's stakes or into the loader's
  store between its poles — input across the path does not re-plan (from
  ``replan_version`` 2); along the path it still sets the progress speed (below). The
  planner leaves and reaches a walled-in point only straight up and down, through the
  top of its portal (`atvs_study.control.planner`): from a walled-in tip every path
  starts with that climb whatever the push, and a walled-in way point is taken at its
  portal's top, above the tip, so the path climbs to it and folds back down. Either way
  the re-plan runs the tip back up along its own descent, away from the leg's end both
  the operator and the automation are going to, and a co-driver's push down, toward
  the end, reads as braking along it: a dry run's tip rose 1.3 m in 12 s and stood
  still for 3 s pressed down at the stakes' top (issue 15). A way point within the
  margins is not a point the path can pass through, and the climb the planner puts in
  its place is nothing the operator asked for, so the push is read only along the path;
  once tip and way point are clear, a push re-plans as anywhere else (the rules tried
  and dropped: docs/operator-model.md).
* along the path: it scales the progress speed, ``k' = k·(1 + along_gain·v_along /
  tip_speed)`` clipped to [−1, max_scale]·k — pushing forward hurries the automation,
  pulling back slows it, stops it, and backs it up along the path. The thesis's version
  ignored both: an along-path input planned the same path again, and a start point
  behind the grapple had no effect because its tracker never looks backwards. Here the
  tracker's closest-point search follows its own progress (so a new path that doubles
  back through ``p*`` is followed in order) and a negative progress speed moves the
  carrot behind the tip.

``variant`` chooses between that and the thesis's own version:

``variant = "extended"``  the above (the default: it removes the limitations §7.1.1
                          reports, so the operator can hurry, slow and stop the machine
                          along its path, and recorded trials keep their behaviour).
``variant = "thesis"``    §6.2.3 as tested in §7.1.1: along-path input has no effect — in
                          the thesis a point predicted on the path planned the same path
                          again, and one behind the grapple was never looked back at — so
                          the progress speed stays the cruise speed whatever the operator
                          does along the path; only input across it changes the plan
                          (through ``p*`` as above).

With no leg running the operator drives directly, as in `manual`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from atvs_study.control.trajectory import tangent_at, vnorm
from atvs_study.modes.base import (
    AUTOMATION,
    COMMON,
    TRACKING,
    Automation,
    Blend,
    CraneJoints,
    authority_share,
    tracker,
)
from atvs_study.modes.params import ModeSpec, ParamSpec, ParamValue
from atvs_study.modes.stick_layout import OperatorRef
from sims.base import Observation

SPEC = ModeSpec(
    name="replanning",
    summary="operator input re-plans the path through a predicted way point and sets "
    "progress speed (§6.2.3)",
    params=COMMON
    + AUTOMATION
    + TRACKING
    + (
        ParamSpec(
            name="horizon",
            default=1.0,
            unit="s",
            minimum=0.05,
            maximum=10.0,
            doc="prediction horizon: the way point is tip + across-path input × horizon",
        ),
        ParamSpec(
            name="along_gain",
            default=2.0,
            minimum=0.0,
            maximum=10.0,
            doc="progress speed change per unit along-path deflection (2: full back = reverse)",
        ),
        ParamSpec(
            name="max_scale",
            default=1.5,
            minimum=1.0,
            maximum=4.0,
            doc="largest progress speed as a multiple of the cruise speed",
        ),
        ParamSpec(
            name="variant",
            default="extended",
            choices=("extended", "thesis"),
            doc='"thesis": along-path input has no effect (§6.2.3/§7.1.1); "extended": '
            "it sets the progress speed",
        ),
        ParamSpec(
            name="replan_version",
            default=2,
            minimum=1,
            maximum=2,
            recorded=1,
            doc="2: where the tip or the way point is walled in (the load within the "
            "obstacles' margins, lowered between the stakes) input across the path does not "
            "re-plan, along it it still sets the progress speed; 1: it re-plans, up and out "
            "through the top of the margins (before issue 15)",
        ),
        ParamSpec(
            name="replan_threshold",
            default=0.05,
            unit="m/s",
            minimum=0.0,
            maximum=1.0,
            doc="across-path input below this does not re-plan",
        ),
    ),
)


class Replanning:
    def __init__(self, machine: CraneJoints, params: Mapping[str, ParamValue]) -> None:
        self.machine = machine
        self.params = params
        self.horizon = float(params["horizon"])
        self.along_gain = float(params["along_gain"])
        self.max_scale = float(params["max_scale"])
        self.threshold = float(params["replan_threshold"])
        self.tip_speed = float(params["tip_speed"])
        self.thesis = params["variant"] == "thesis"
        # replan_version 2: no re-plan where the tip or the way point is walled in (module
        # docstring)
        self.hold_walled_in = int(params["replan_version"]) >= 2
        self.last_via: np.ndarray | None = None
        self.direction = 1.0

    def arbitrate(self, op: OperatorRef, obs: Observation, auto: Automation) -> Blend:
        m = self.machine
        if not auto.running or auto.leg is None:
            qd = m.limit(op.qd)
            return Blend(qd_ref=qd, operator_ref=op.qd, automation_ref=np.zeros(m.n), authority=1.0)
        leg = auto.leg
        t_hat = tangent_at(leg.path, leg.s, cum=leg.cum)
        v = op.v_tip
        along = float(v @ t_hat)
        across = v - along * t_hat
        if vnorm(across) > self.threshold:
            via = obs.tip + across * self.horizon
            task = auto.task
            if not (self.hold_walled_in and (task.walled_in(obs.tip) or task.walled_in(via))):
                self.last_via = via
                task.replan(obs, auto.t, via=via)
                leg = task.leg or leg
        if not self.thesis:
            # np.clip(·, −1, max_scale) on one number (bounds ≠ 0: min/max give the same)
            self.direction = min(
                max(1.0 + self.along_gain * along / self.tip_speed, -1.0), self.max_scale
            )
        c = tracker(m, leg, obs, self.params, direction=self.direction)
        auto_ref = m.ik(obs, c.velocity) + auto.extra
        auto_ref[m.claw] = 0.0
        qd = auto_ref.copy()
        qd[m.rot] += op.qd[m.rot]
        qd[m.claw] = op.qd[m.claw]
        return Blend(
            qd_ref=m.limit(qd),
            operator_ref=op.qd,
            automation_ref=auto_ref,
            authority=authority_share(m, op.qd, auto_ref),
            closest=c.closest,
            carrot=c.carrot,
        )
