"""``doremi plan``: one planning call through the in-process planner service."""

import argparse
import json

from services.planner.cli import register
from tests.planner.conftest import D3_INSTRUCTION


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(argv)
    args.planner_url = None
    return args.func(args)


def test_plan_with_a_history_file_prints_the_re_plan_as_json(tmp_path, capsys, d3_history):
    history = tmp_path / "history.json"
    history.write_text(json.dumps([e.model_dump() for e in d3_history]))
    assert (
        run(
            ["plan", "--instruction", D3_INSTRUCTION, "--history-file", str(history), "--backend", "symbolic", "--json"]
        )
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert data["step"] == "Pick the red block"
    assert data["constraints"] == ["The robot is holding red block"]
    assert data["backend"] == "symbolic"


def test_full_plan_prints_every_step(capsys):
    assert (
        run(["plan", "--instruction", "Move the red box from place A to place B", "--full", "--backend", "symbolic"])
        == 0
    )
    out = capsys.readouterr().out
    assert "(1) Go to red box" in out and "Put red box on place B" in out and "Done" in out


def test_unknown_instruction_exits_2_with_the_reason(capsys):
    assert run(["plan", "--instruction", "Juggle the spoons"]) == 2
    assert "instruction not grounded" in (out := capsys.readouterr().out) and "names no task" in out


def test_a_refused_request_exits_1_with_the_problem(capsys):
    assert (
        run(["plan", "--instruction", D3_INSTRUCTION, "--skill", "Pick the blue block", "--backend", "symbolic"]) == 1
    )
    assert "422" in capsys.readouterr().out


def test_a_paraphrase_is_grounded_before_it_is_planned(capsys):
    please = "Stack the blocks so that blue is at the bottom, then red, then green on top, please"
    assert run(["plan", "--instruction", please, "--full", "--backend", "symbolic"]) == 0
    out = capsys.readouterr().out
    assert "goal: Stack blocks in the order of blue, red, and green" in out
    assert "please" not in out.split("\n", 1)[1], "no 'Pick the please block'"
    assert "(1) Pick the red block" in out and "Place the green block on the red block" in out


def test_a_colour_the_scene_lacks_exits_2_with_the_reason(capsys):
    assert run(["plan", "--instruction", "Stack blocks in the order of violet, red, and green"]) == 2
    out = capsys.readouterr().out
    assert "tabletop: the tabletop scene has no violet block" in out


def test_the_openai_flags_reach_the_in_process_planner(capsys):
    import respx
    from httpx import Response

    reply = {"choices": [{"message": {"role": "assistant", "content": "1. Pick the red block."}}]}
    with respx.mock(assert_all_mocked=False, assert_all_called=False) as router:
        chat = router.post("http://flags.test/v1/chat/completions").mock(return_value=Response(200, json=reply))
        argv = [
            "plan",
            "--instruction",
            D3_INSTRUCTION,
            "--backend",
            "openai",
            "--openai-base-url",
            "http://flags.test/v1",
        ]
        assert run([*argv, "--openai-model", "flag-model", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["step"] == "Pick the red block" and data["model"] == "flag-model"
    assert json.loads(chat.calls[0].request.content)["model"] == "flag-model"
