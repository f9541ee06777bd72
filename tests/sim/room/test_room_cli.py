"""``doremi sim demo --task {obstacle_avoidance,move_box,prepare_food}``: the room expert over HTTP."""

import json

from tests.sim.conftest import parse_cli


def test_room_demo_prints_the_episode_as_json_and_saves_both_cameras(capsys, monkeypatch, tmp_path):
    monkeypatch.delenv("DOREMI_SIM_URL", raising=False)
    args = parse_cli(
        [
            "sim",
            "demo",
            "--task",
            "move_box",
            "--seed",
            "1",
            "--box",
            "blue",
            "--json",
            "--snapshot-at",
            "2.0",
            "--snapshot-dir",
            str(tmp_path),
        ]
    )
    assert args.func(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["success"] is True and result["instruction"] == "Move the blue box from place A to place B"
    assert result["camera"] == "first_person" and result["frames"] >= result["sim_time_s"] / 0.2 - len(result["skills"])
    assert [s["skill"] for s in result["skills"]] == [
        "Go to blue box",
        "Pick up blue box",
        "Go to place B",
        "Put blue box on place B",
    ]
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "room_move_box_first_person.png",
        "room_move_box_third_person.png",
    ]


def test_room_demo_obstacles_open_loop_collide_and_bad_foods_are_refused(capsys, monkeypatch):
    monkeypatch.delenv("DOREMI_SIM_URL", raising=False)
    args = parse_cli(
        [
            "sim",
            "demo",
            "--task",
            "obstacle_avoidance",
            "--seed",
            "0",
            "--finish-distance-m",
            "9",
            "--obstacle-density",
            "1",
            "--no-monitor",
            "--json",
        ]
    )
    assert args.func(args) == 1
    result = json.loads(capsys.readouterr().out)
    assert result["instruction"] == "Reach the finish line which is 9m in front of you"
    assert "collision" in [e["kind"] for e in result["events"]]
    args = parse_cli(["sim", "demo", "--task", "prepare_food", "--foods", "apple,sushi"])
    assert args.func(args) == 2
    assert "sushi" in capsys.readouterr().out
