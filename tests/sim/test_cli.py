"""``doremi sim demo``: the expert through the HTTP API of an in-process sim service."""

import json

from tests.sim.conftest import parse_cli


def test_demo_prints_the_episode_as_json(capsys, monkeypatch, tmp_path):
    monkeypatch.delenv("DOREMI_SIM_URL", raising=False)
    args = parse_cli(
        [
            "sim",
            "demo",
            "--task",
            "pick_place",
            "--seed",
            "2",
            "--blocks",
            "red",
            "--json",
            "--snapshot-at",
            "1.0",
            "--snapshot-dir",
            str(tmp_path),
        ]
    )
    assert args.func(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["success"] is True and result["instruction"] == "Pick the red block and place it in the fixture"
    assert result["sim_time_s"] > 1.0 and result["wall_time_s"] > 0 and result["realtime_factor"] > 0
    assert result["frames"] == round(result["sim_time_s"] / 0.2)
    assert [e["kind"] for e in result["events"] if e["kind"] in ("grasped", "released")] == ["grasped", "released"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tabletop_front.png", "tabletop_wrist.png"]


def test_demo_with_disturbances_and_a_bad_colour(capsys, monkeypatch):
    monkeypatch.delenv("DOREMI_SIM_URL", raising=False)
    args = parse_cli(["sim", "demo", "--task", "stack_in_order", "--blocks", "red,plaid", "--json"])
    assert args.func(args) == 2
    assert "plaid" in capsys.readouterr().out
    args = parse_cli(
        [
            "sim",
            "demo",
            "--task",
            "stack_in_order",
            "--seed",
            "1",
            "--blocks",
            "blue,red",
            "--drop-p",
            "0.2",
            "--place-noise-cm",
            "1",
        ]
    )
    assert args.func(args) == 0
    assert "Stack blocks in the order of blue and red" in capsys.readouterr().out
