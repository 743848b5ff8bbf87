"""NASA-TLX: the state machine turns event sequences into the six raw values."""

import pytest

from atvs_study.ui.tlx import KEYS, QuestionnaireAborted, TlxForm, ask_tlx, run_form


def answers(events: list[str]) -> dict[str, int]:
    form = run_form(TlxForm(), events)
    assert form.done
    return form.result()


def test_each_scale_set_by_arrows() -> None:
    # mental 55+5=60, physical 45, temporal 100 (clamped), performance 0 (clamped),
    # effort 55, frustration 45.
    seq = (
        ["right", "right"]
        + ["down", "left"]
        + ["down"]
        + ["right"] * 15
        + ["down"]
        + ["left"] * 15
        + ["down", "right"]
        + ["down", "left"]
        + ["confirm"]
    )
    assert answers(seq) == {
        "mental": 60,
        "physical": 45,
        "temporal": 100,
        "performance": 0,
        "effort": 55,
        "frustration": 45,
    }
    assert tuple(answers(seq)) == KEYS


def test_confirm_with_unmarked_scale_jumps_there() -> None:
    form = run_form(TlxForm(), ["right", "down", "down", "right", "confirm"])
    assert not form.done and form.selected == 1 and "Physical demand" in form.hint
    run_form(form, ["left", "down", "down", "right", "down", "right", "confirm"])
    assert not form.done and form.selected == 5  # frustration still unmarked
    run_form(form, ["left", "confirm"])
    assert form.done
    assert form.result() == {
        "mental": 55,
        "physical": 45,
        "temporal": 55,
        "performance": 55,
        "effort": 55,
        "frustration": 45,
    }


def test_selection_clamps_and_unknown_events_are_ignored() -> None:
    form = run_form(TlxForm(), ["up", "up", "pause", "right"])
    assert form.selected == 0 and form.values[0] == 55
    run_form(form, ["down"] * 10)
    assert form.selected == 5
    with pytest.raises(RuntimeError):
        form.result()
    with pytest.raises(QuestionnaireAborted):
        form.handle("quit")


class TextDisplay:
    """A display without graphics: gets the form as text through ``message``."""

    def __init__(self) -> None:
        self.bodies: list[str] = []

    def message(self, title: str, body: str) -> None:
        self.bodies.append(body)


def test_ask_tlx_polls_until_done() -> None:
    script = [
        [],
        ["right"],
        [],
        ["down", "right", "down", "right", "down", "right"],
        ["down", "right", "down", "right"],
        ["confirm"],
    ]
    disp = TextDisplay()
    values = ask_tlx(disp, lambda: script.pop(0), sleep=lambda s: None)
    assert values == dict.fromkeys(KEYS, 55)
    assert "▶ Mental demand: —" in disp.bodies[0]
    assert len(disp.bodies) == 5  # first screen + one per poll that brought events
