"""`SharedControl`: the task manager plus one shared-control mode, the loop's Arbiter.

Per control period, in this order (the thesis's task-manager update, §5.1.3)::

    buttons   rising edge of ``start``: start the cycle, or resume after an interrupt;
              rising edge of ``interrupt``: the automation lets go (events ``interrupt``,
              ``resume``)
    task      task.update(obs, t): state machine and progress (``task_state`` events)
    layout    the sticks → operator joint references and tip velocity
    mode      mode.arbitrate(operator, obs, automation) → references + telemetry
    events    ``takeover`` / ``handback`` when the operator's authority share crosses
              0.6 upward / 0.4 downward while the automation is driving (hysteresis, so
              a share hovering at one half does not flood the log)

and one `atvs_study.command.Command` out, with the operator's and the automation's
references, the blend, the authority share, the guidance force, the path with its
closest and carrot points, and the events.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from atvs_study.command import Command, Event
from atvs_study.control.tip import TipKinematics, make_kinematics
from atvs_study.control.trajectory import clamp
from atvs_study.goal import TaskGoal
from atvs_study.modes.base import AUTOMATION, Automation, CraneJoints, Mode
from atvs_study.modes.params import ParamValue
from atvs_study.modes.registry import entry, resolve
from atvs_study.modes.stick_layout import StickLayout
from atvs_study.operators.base import BUTTONS, OperatorInput
from atvs_study.operators.brief import ModeBrief
from atvs_study.tasks.cycle import TaskConfig, WorkCycle
from sims import jit
from sims.base import Observation, System

_START = BUTTONS.index("start")
_INTERRUPT = BUTTONS.index("interrupt")
TAKEOVER_ABOVE = 0.6
HANDBACK_BELOW = 0.4


class SharedControl:
    """Implements the loop's ``Arbiter``: ``command(inp, obs, t) -> Command``.

    Its constructor takes nine keyword-only parameters on purpose: the collaborators and
    registry flags `make_arbiter` assembles, passed by name, so the one builder of a
    SharedControl shows its whole composition in one call.
    """

    # Nine keyword-only parameters on purpose: the arbiter is composed here from the mode,
    # the machine's joints, the stick layout, the work cycle and the registry's flags, so a
    # reader sees the whole composition in one call (see the class docstring).
    def __init__(
        self,
        *,
        mode_name: str,
        mode: Mode,
        machine: CraneJoints,
        layout: StickLayout,
        task: WorkCycle,
        params: Mapping[str, ParamValue],
        drives: bool,
        auto_start: bool,
        seed: int = 0,
    ) -> None:
        self.mode_name = mode_name
        self.mode = mode
        self.machine = machine
        self.layout = layout
        self.task = task
        self.params = dict(params)
        self.drives = drives
        self.auto_start = auto_start
        self.seed = seed
        # the two buttons the task manager acts on, held last period (their rising edges)
        self._held = (False, False)  # interrupt, start
        self._t_prev: float | None = None
        self._operator_has = True
        self._was_running = False
        self.last: Command | None = None

    @property
    def done(self) -> bool:
        """The automated task has finished: the goal's logs are placed (`atvs_study.delivery`)."""
        return self.task.done

    @property
    def state(self) -> str:
        return f"{self.mode_name}:{self.task.state if self.drives else 'manual'}"

    def command(self, inp: OperatorInput, obs: Observation, t: float) -> Command:
        dt = 0.0 if self._t_prev is None else max(t - self._t_prev, 0.0)
        first = self._t_prev is None
        self._t_prev = t
        events: list[Event] = []
        # rising edges of the two buttons read here, in plain bools (a boolean array's
        # edge took three numpy calls a period)
        held = (bool(inp.buttons[_INTERRUPT]), bool(inp.buttons[_START]))
        interrupt = held[0] and not self._held[0]
        start = held[1] and not self._held[1]
        self._held = held
        if self.drives:
            if first and self.auto_start:
                events += self.task.start(obs, t)
            if interrupt:
                events += self.task.stop(obs, t)
            elif start:
                events += self.task.start(obs, t)
        events += self.task.update(obs, t)
        op = self.layout.refs(inp, obs)
        running = self.drives and self.task.running
        leg = self.task.leg if running else None
        extra = self.task.automation_extra(obs) if self.drives else np.zeros(self.machine.n)
        auto = Automation(task=self.task, running=running, leg=leg, extra=extra, t=t, dt=dt)
        blend = self.mode.arbitrate(op, obs, auto)
        events += self._authority_events(blend.authority, running, t)
        leg = self.task.leg if running else None  # the mode may have re-planned it
        cmd = Command(
            qd_ref=blend.qd_ref,
            operator_ref=blend.operator_ref,
            automation_ref=blend.automation_ref,
            authority=clamp(float(blend.authority), 0.0, 1.0),
            guidance=blend.guidance,
            state=self.state,
            path=None if leg is None else leg.path.copy(),
            closest=blend.closest,
            carrot=blend.carrot,
            events=tuple(events),
        )
        self.last = cmd
        return cmd

    def _authority_events(self, authority: float, running: bool, t: float) -> list[Event]:
        out: list[Event] = []
        if not running:
            self._operator_has, self._was_running = True, False
            return out
        if not self._was_running:  # a leg began: start from who has it now, no event
            self._operator_has = authority >= 0.5
            self._was_running = True
            return out
        if not self._operator_has and authority >= TAKEOVER_ABOVE:
            self._operator_has = True
            out.append(Event(t=t, kind="takeover", value=authority))
        elif self._operator_has and authority <= HANDBACK_BELOW:
            self._operator_has = False
            out.append(Event(t=t, kind="handback", value=authority))
        return out


def stick_layout(
    system: System, resolved: Mapping[str, ParamValue], kin: TipKinematics | None = None
) -> StickLayout:
    """The stick layout a mode's ``resolved`` parameters give on ``system`` (``kin``: the
    tip kinematics when the caller has them already)."""
    return StickLayout(
        system.spec,
        make_kinematics(system) if kin is None else kin,
        control=str(resolved.get("control", "joint")),
        tip_speed=float(resolved.get("tip_speed", 0.0)),
        deadband=float(resolved.get("deadband", 0.05)),
        joint_axes=str(resolved.get("joint_axes", "")),
    )


def brief_for(
    system: System, mode: str, params: Mapping[str, ParamValue] | None = None
) -> ModeBrief:
    """What a simulated operator is told about ``mode`` with ``params`` on ``system``: the
    part the registry declares for it, and a stick layout of its own (the same one the
    arbiter builds, so the operator's idea of the sticks is the mode's)."""
    e = entry(mode)
    resolved = resolve(mode, params)
    return ModeBrief(
        role=e.operator_role,
        sticks=stick_layout(system, resolved),
        works_grapple=not e.automate_grip,
        chains_legs=bool(resolved.get("chain", True)),
        input_law=e.operator_input,
    )


# a mode without the automation's parameters (manual) runs the default cycle, read from
# the parameter's one home rather than written again here
_DEFAULT_CYCLE = next(int(p.default) for p in AUTOMATION if p.name == "cycle_version")


def _cycle_version(config: TaskConfig, version: int) -> TaskConfig:
    """``config`` as the work cycle ran with ``cycle_version = version`` (`modes.base`).
    Before 11 every grapple was timed and planned as if it hung free to swing
    (`TaskConfig.rotator_hold`: the loader's too, which its rotator holds). Before 10 a
    leg ramped its acceleration over one swing period and the held log's radius was
    stacked under the claws' reach (`TaskConfig.one_period`, `held_depth`).
    Before 9 the swing of a log lowered into place was damped about plumb, not the
    angle the load rests at (`TaskConfig.swing_rest`); before 8 the automation grabbing
    by itself fetched the nearest log however crowded (`TaskConfig.clear_grip`); before
    7 that swing was left to itself
    (`TaskConfig.swing_damp`); before 6 a held log was planned as the disc of half its
    length, the rotator turned it to the place's yaw at once and the place kept the end
    margin alone (`TaskConfig.oriented`); before 5 the planner took the lowest height
    profile, valleys and all
    (`TaskConfig.bridge`); before 4 the timing braked for a slower stretch ahead as if
    from zero acceleration and without the stop at the end in view
    (`TaskConfig.end_aware`); before 3 the timed speed is commanded as the generator has
    it now, whatever the actuators' lag (`TaskConfig.lag_lead`); before 2 (before issue
    24) every leg lifts off vertically, an automated grab holds ``hold_time``, and a
    timed leg is at rest only once its generator is."""
    if version < 11:
        config = replace(config, rotator_hold=False)
    if version < 10:
        config = replace(config, held_depth=False, one_period=False)
    if version < 9:
        config = replace(config, swing_rest=False)
    if version < 8:
        config = replace(config, clear_grip=False)
    if version < 7:
        config = replace(config, swing_damp=False)
    if version < 6:
        config = replace(config, oriented=False)
    if version < 5:
        config = replace(config, bridge=False)
    if version < 4:
        config = replace(config, end_aware=False)
    if version < 3:
        config = replace(config, lag_lead=False)
    if version < 2:
        config = replace(config, lift_off="always", grab_hold=config.hold_time, tip_rest=False)
    return config


def make_arbiter(
    system: System,
    mode: str,
    params: Mapping[str, ParamValue] | None = None,
    *,
    goal: TaskGoal,
    seed: int = 0,
) -> SharedControl:
    """Build the arbiter for one trial: ``mode`` with ``params`` (validated against the
    mode's declared parameters; unknown names raise KeyError, bad values ValueError)."""
    jit.load()  # the trial plans from its first period: numba is loaded now, not then
    e = entry(mode)
    resolved = resolve(mode, params)
    kin = make_kinematics(system)
    machine = CraneJoints(system.spec, kin)
    layout = stick_layout(system, resolved, kin)
    # the tip speed the layout settled on (the machine's when the protocol left it at 0)
    resolved = {**resolved, "tip_speed": layout.tip_speed}
    scene = system.scene()
    defaults = TaskConfig()
    config = TaskConfig(
        clearance=float(resolved.get("clearance", defaults.clearance)),
        planner_style=str(resolved.get("planner", defaults.planner_style)),
        arrive_tol=float(resolved.get("arrive_tol", defaults.arrive_tol)),
        pick_offset=float(resolved.get("pick_offset", defaults.pick_offset)),
        chain=bool(resolved.get("chain", defaults.chain)),
        automate_grip=e.automate_grip,
        stall_arrives=e.stall_arrives,
        yaw_commanded=e.turns_load,
        tip_speed=float(resolved.get("speed", defaults.tip_speed)),
        tip_accel=float(resolved.get("accel", defaults.tip_accel)),
    )
    config = _cycle_version(config, int(resolved.get("cycle_version", _DEFAULT_CYCLE)))
    task = WorkCycle(system.spec, scene, goal, config, kin)
    return SharedControl(
        mode_name=mode,
        mode=e.factory(machine, resolved, layout, scene),
        machine=machine,
        layout=layout,
        task=task,
        params=resolved,
        drives=e.drives,
        auto_start=e.auto_start,
        seed=seed,
    )
