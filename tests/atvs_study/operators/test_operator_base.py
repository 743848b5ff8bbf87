"""The `Operator` protocol's declared capabilities: defaults for an operator without
devices, the devices' own values, the ``trial.json`` label, and the session's
collaborators injected through parameters (no environment variables)."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np

from atvs_study.operators.base import NullOperator, Operator, OperatorInput, operator_label
from atvs_study.operators.keyboard import KeyboardOperator
from atvs_study.run_context import SessionCollaborators

PACKAGE = Path(__file__).resolve().parents[3] / "atvs_study"


class Sticks(Operator):
    def act(self, view, guidance, t) -> OperatorInput:
        return OperatorInput.neutral()


def test_an_operator_without_devices_gets_the_declared_defaults():
    op = Sticks()
    assert op.connected is True
    assert op.feedback_kinds == () and op.menu_events() == []
    assert op.stop_feedback() is None and op.disconnect() is None
    assert (op.label, op.description) == ("", "")


def test_the_label_is_the_label_else_the_first_word_of_the_description_else_the_class():
    assert operator_label(NullOperator()) == "NullOperator"
    keyboard = KeyboardOperator(pressed=lambda key: False)
    assert operator_label(keyboard) == "keyboard"
    assert keyboard.connected is True and keyboard.menu_events() == []
    labelled = Sticks()
    labelled.label = "simulated:expert"
    assert operator_label(labelled) == "simulated:expert"


def test_every_operator_of_the_package_declares_itself_an_operator():
    from atvs_study.operators.joystick import JoystickOperator
    from atvs_study.operators.replay_operator import ReplayOperator
    from atvs_study.operators.scripted import ScriptedOperator
    from atvs_study.operators.simulated import SimulatedOperator

    for cls in (JoystickOperator, KeyboardOperator, ReplayOperator, ScriptedOperator):
        assert Operator in cls.__mro__, cls  # subclassed: the defaults are inherited
    assert Operator in SimulatedOperator.__mro__
    joystick = JoystickOperator()  # not connected: no devices yet
    assert joystick.connected is False and joystick.feedback_kinds == ("none",)


def test_collaborators_default_to_a_headless_dry_run():
    kit = SessionCollaborators(operator_factory=lambda ctx: NullOperator())
    assert kit.waits_for_people is False and kit.rerun is True
    assert kit.questionnaire is None and kit.menu_events is None
    assert kit.clock.lag(1.0) == 0.0
    assert np.array_equal(kit.operator_factory(None).act(None, None, 0.0).axes, np.zeros(6))


def test_no_module_of_the_package_reads_the_environment_to_inject_collaborators():
    # the one environment variable the package touches picks MuJoCo's GL backend (cli),
    # the bench and the video renderer set SDL's for their own offscreen window, and the
    # bench puts the checkout it measures first on a child interpreter's PYTHONPATH
    # (bench/trees.py); nothing is injected through one
    readers = []
    for path in PACKAGE.rglob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and node.attr in ("environ", "getenv"):
                readers.append(path.relative_to(PACKAGE).as_posix())
    assert sorted(set(readers)) == [
        "bench/interactive.py",
        "bench/trees.py",
        "cli.py",
        "video.py",
    ]
    assert not any("ATVS_RUN_HOOKS" in p.read_text() for p in PACKAGE.rglob("*.py"))
