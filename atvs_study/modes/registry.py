"""The registered shared-control modes: name → declared parameters, needs and a factory.

Adding a mode is one module with a ``SPEC`` and a class with ``arbitrate``, plus one
`Entry` here. What differs between modes outside their ``arbitrate`` is declared on the
entry, never decided by the mode's name elsewhere:

``operator_role``  the part the person at the sticks plays (`OperatorRole`: drive the
                   crane; share it with the automation, both acting on the same motion;
                   or supervise the automation and intervene)
``operator_input`` what the operator's stick does to the motion while the automation
                   drives a leg (`InputLaw`: adds a velocity; holds an offset from the
                   automation's path; re-plans the path) — a sharing operator's idea of
                   its own part in the motion it sees
``drives``         the task runs legs the automation drives (`manual` only watches)
``automate_grip``  the automation also closes/opens the claws (`autonomous` only); the
                   operator then leaves the grapple alone
``auto_start``     the cycle starts without the start button (`guidance`, whose way
                   points must exist while the operator drives)
``stall_arrives``  a leg whose tip stops near its end counts as arrived — blocked by the
                   load touching down; not in `guidance`, where a still tip only means
                   the operator paused
``turns_load``     the automation turns the held log with the rotator along a leg, so the
                   leg may be planned for the log at that yaw (`TaskConfig.yaw_commanded`);
                   not in `guidance`, whose operator works the rotator: a way point route
                   planned for a log turned as nobody turns it ran low between the
                   stakes, the operator carried the log above it at its own height, and
                   cue and hand held each other up (one dry-run trial 28.6 → 132.7 s)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from atvs_study.modes import autonomous, blending, guidance, manual, replanning, trajectory
from atvs_study.modes.base import CraneJoints, Mode
from atvs_study.modes.params import ModeSpec, ParamValue
from atvs_study.modes.stick_layout import StickLayout
from atvs_study.operators.brief import InputLaw, OperatorRole
from sims.base import Scene

Factory = Callable[[CraneJoints, Mapping[str, ParamValue], StickLayout, Scene], Mode]


@dataclass(frozen=True, kw_only=True)
class Entry:
    """One registered mode (see the module docstring for the fields)."""

    spec: ModeSpec
    factory: Factory
    operator_role: OperatorRole
    operator_input: InputLaw = InputLaw.VELOCITY
    drives: bool = True
    automate_grip: bool = False
    auto_start: bool = False
    stall_arrives: bool = True
    turns_load: bool = True


_MODES: dict[str, Entry] = {
    "manual": Entry(
        spec=manual.SPEC,
        factory=lambda m, p, lay, sc: manual.Manual(m, p),
        operator_role=OperatorRole.DRIVE,
        drives=False,
    ),
    "blending": Entry(
        spec=blending.SPEC,
        factory=lambda m, p, lay, sc: blending.Blending(m, p),
        operator_role=OperatorRole.SHARE,
    ),
    "trajectory": Entry(
        spec=trajectory.SPEC,
        factory=lambda m, p, lay, sc: trajectory.Trajectory(m, p),
        operator_role=OperatorRole.SHARE,
        operator_input=InputLaw.OFFSET,
    ),
    "replanning": Entry(
        spec=replanning.SPEC,
        factory=lambda m, p, lay, sc: replanning.Replanning(m, p),
        operator_role=OperatorRole.SHARE,
        operator_input=InputLaw.REPLAN,
    ),
    "guidance": Entry(
        spec=guidance.SPEC,
        factory=lambda m, p, lay, sc: guidance.Guidance(m, p, lay, sc),
        operator_role=OperatorRole.DRIVE,
        auto_start=True,
        stall_arrives=False,
        turns_load=False,
    ),
    "autonomous": Entry(
        spec=autonomous.SPEC,
        factory=lambda m, p, lay, sc: autonomous.Autonomous(m, p),
        operator_role=OperatorRole.SUPERVISE,
        automate_grip=True,
    ),
}


def mode_names() -> tuple[str, ...]:
    """Registered mode names, in the order of the thesis's levels of automation."""
    return tuple(_MODES)


def entry(name: str) -> Entry:
    try:
        return _MODES[name]
    except KeyError:
        raise KeyError(f"unknown mode {name!r}; registered: {', '.join(_MODES)}") from None


def mode_spec(name: str) -> ModeSpec:
    """The parameters a mode takes, with defaults, units and docs."""
    return entry(name).spec


def resolve(name: str, params: Mapping[str, ParamValue] | None) -> dict[str, ParamValue]:
    """``params`` checked against mode ``name``'s declared parameters, defaults filled in
    (unknown names raise KeyError naming the known ones, bad values ValueError)."""
    spec = entry(name).spec
    try:
        return spec.resolve(params or {})
    except KeyError as err:
        known = ", ".join(p.name for p in spec.params)
        raise KeyError(f"mode {name!r} has no parameter {err.args[0]!r}; known: {known}") from None
