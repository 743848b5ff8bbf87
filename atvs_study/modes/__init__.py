"""Shared-control modes (thesis ch. 6, §7.1.1, §7.2): manual, blending, trajectory,
replanning, guidance, autonomous — each one object with one method, chosen by name.

Public API used by the runner (the only names other packages import from here):

    mode_names() -> tuple[str, ...]
    mode_spec(name) -> ModeSpec                       parameters with defaults and units
    make_arbiter(system, mode, params, *, goal, seed=0) -> SharedControl
        SharedControl.command(inp, obs, t) -> Command  (the loop's Arbiter protocol)
        SharedControl.done -> bool                      the automated task has finished
        SharedControl.state -> str                      mode/task state for HUD and log

    brief_for(system, mode, params) -> ModeBrief       what a simulated operator is told:
        the role the registry declares, who works the grapple, and a stick `StickLayout`
        whose ``axes_for`` / ``input_for`` give the stick input that would produce
        given joint or tip velocities
"""

from atvs_study.modes.registry import mode_names, mode_spec
from atvs_study.modes.shared import SharedControl, brief_for, make_arbiter
from atvs_study.modes.stick_layout import OperatorRef, StickLayout

__all__ = [
    "OperatorRef",
    "SharedControl",
    "StickLayout",
    "brief_for",
    "make_arbiter",
    "mode_names",
    "mode_spec",
]
