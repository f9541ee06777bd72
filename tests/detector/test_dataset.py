"""Dataset collection on the real tabletop sim, constraint phrasing, and the CLI end to end."""

import json
from dataclasses import replace

import cv2
import pytest

from collection.detector_frames import CollectConfig, collect
from collection.phrasing import constraint_text
from doremi.cli import main as doremi
from language import Predicate, parse_constraint, question_for
from services.detector.dataset.format import iter_frames, load_frames, read_split


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("collected")
    meta = collect(root, CollectConfig(episodes={"train": 2, "val": 1, "unseen": 1}), ("train", "val", "unseen"))
    return root, meta


@pytest.mark.parametrize(
    "predicate",
    [
        Predicate("holding", ("red block",)),
        Predicate("on", ("red block", "blue block")),
        Predicate("on", ("red block", "table")),
        Predicate("in", ("green block", "fixture")),
        Predicate("near", ("apple",)),
        Predicate("obstacle_ahead", ()),
    ],
)
@pytest.mark.parametrize("negated", [False, True])
def test_every_phrasing_parses_back_to_its_predicate(predicate, negated):
    import random

    p = Predicate(predicate.name, predicate.args, negated)
    texts = {constraint_text(p, random.Random(seed)) for seed in range(20)}
    assert all(parse_constraint(t) == p for t in texts)
    assert len(texts) > 1, "phrasing should vary"


def test_collected_rows_are_balanced_labelled_and_consistent(dataset):
    root, meta = dataset
    rows = read_split(root, "train")
    assert meta["splits"]["train"]["episodes"] == 2 and meta["splits"]["train"]["rows"] == len(rows) > 50
    for _frame, group in iter_frames(rows):
        assert sum(r.answer_yes for r in group) * 2 == len(group), "each frame asks as many 'yes' as 'no' questions"
    for r in rows:
        asked = parse_constraint(r.constraint)
        assert asked.negated == r.negated and str(asked.positive()) == r.predicate
        assert r.question == question_for(asked.positive())
        assert r.satisfied == (r.answer_yes != r.negated)
        assert r.task in ("pick_place", "stack_in_order")
    image = cv2.imread(str(root / rows[0].frame))
    assert image.shape == (224, 224, 3)
    assert meta["config"]["camera"] == "front", (
        "the scene's default camera is recorded: training reads the views from it"
    )
    times = sorted({r.sim_time_s for r in rows if r.episode == rows[0].episode})
    assert all(abs((b - a) - 0.2) < 1e-6 or b - a > 0.2 for a, b in zip(times, times[1:])), "a frame every 0.2 s"
    assert any(r.predicate.startswith("holding") and r.answer_yes for r in rows), "the expert's picks give held blocks"


def test_splits_use_disjoint_seeds(dataset):
    root, meta = dataset
    episodes = {s: {r.episode for r in read_split(root, s)} for s in ("train", "val", "unseen")}
    assert not episodes["train"] & episodes["val"] and not episodes["train"] & episodes["unseen"]
    assert meta["splits"]["unseen"]["seeds"][0] >= 300_000


def test_cli_trains_and_evaluates_collecting_a_missing_split(dataset, tmp_path, capsys):
    root, _ = dataset
    weights = tmp_path / "weights"
    assert (
        doremi(
            [
                "detector",
                "train",
                "--data",
                str(root),
                "--out",
                str(weights),
                "--epochs",
                "1",
                "--image-size",
                "32",
                "--threads",
                "1",
            ]
        )
        == 0
    )
    assert (weights / "compact.safetensors").is_file()
    point = json.loads((weights / "compact.json").read_text())["operating_point"]
    assert point["split"] == "val" and point["at_choice"]["n"] == len(read_split(root, "val")), (
        "train ends by calibrating on val"
    )
    capsys.readouterr()
    assert (
        doremi(
            [
                "detector",
                "eval",
                "--split",
                "test",
                "--data",
                str(root),
                "--model",
                str(weights),
                "--collect-episodes",
                "2",
                "--json",
            ]
        )
        == 0
    )
    report = json.loads(capsys.readouterr().out)
    assert (root / "test.jsonl").is_file(), "the missing test split is collected first"
    assert report["split"] == "test" and report["n"] == len(read_split(root, "test"))
    assert report["TP"] + report["TN"] + report["FP"] + report["FN"] == report["n"]
    assert set(report) >= {"TPR", "TNR", "PPV", "NPV", "per_task"}
    assert report["violation_confidence"] == point["violation_confidence"], (
        "eval scores at the weights' operating point"
    )
    assert (
        doremi(
            [
                "detector",
                "eval",
                "--split",
                "test",
                "--data",
                str(root),
                "--model",
                str(weights),
                "--json",
                "--violation-confidence",
                "0.5",
            ]
        )
        == 0
    )
    assert json.loads(capsys.readouterr().out)["violation_confidence"] == 0.5
    assert doremi(["detector", "calibrate", "--model", str(weights), "--data", str(root), "--target-tnr", "0.9"]) == 0
    assert "min(TPR - 0.98, TNR - 0.9)" in json.loads(capsys.readouterr().out)["rule"]
    assert "TNR - 0.9)" in json.loads((weights / "compact.json").read_text())["operating_point"]["rule"], "saved"


@pytest.mark.slow
def test_the_room_scene_joins_by_its_recipe(tmp_path):
    meta = collect(tmp_path, CollectConfig(scene="room", episodes={"train": 1}, time_limit_s=3.0), ("train",))
    rows = read_split(tmp_path, "train")
    assert meta["splits"]["train"]["frames"] > 0 and rows
    assert all(r.scene == "room" and r.task == "obstacle_avoidance" for r in rows)
    for r in rows:
        assert str(parse_constraint(r.constraint).positive()) == r.predicate
    assert cv2.imread(str(tmp_path / rows[0].frame)).shape == (224, 224, 3)


def test_two_view_frames_flow_from_collection_to_a_two_view_model(tmp_path, capsys):
    root, weights = tmp_path / "data", tmp_path / "weights"
    assert (
        doremi(
            [
                "dataset",
                "collect",
                "--out",
                str(root),
                "--camera",
                "front+wrist",
                "--splits",
                "train,val",
                "--episodes",
                "train=1,val=1",
                "--time-limit",
                "3",
            ]
        )
        == 0
    )
    assert cv2.imread(str(root / read_split(root, "train")[0].frame)).shape == (224, 448, 3), (
        "front and wrist side by side"
    )
    assert (
        doremi(
            [
                "detector",
                "train",
                "--data",
                str(root),
                "--out",
                str(weights),
                "--epochs",
                "1",
                "--image-size",
                "32",
                "--threads",
                "1",
            ]
        )
        == 0
    )
    config = json.loads((weights / "compact.json").read_text())
    assert config["views"] == 2 and config["training"]["data"]["config"]["camera"] == "front+wrist"
    capsys.readouterr()
    assert (
        doremi(
            [
                "detector",
                "eval",
                "--split",
                "test",
                "--data",
                str(root),
                "--model",
                str(weights),
                "--collect-episodes",
                "1",
                "--json",
            ]
        )
        == 0
    )
    assert json.loads(capsys.readouterr().out)["n"] == len(read_split(root, "test")) > 0
    assert cv2.imread(str(root / read_split(root, "test")[0].frame)).shape == (224, 448, 3), (
        "a missing split comes in the data's camera"
    )


def test_cli_train_saves_uncalibrated_weights_when_val_cannot_choose_a_point(
    dataset, tmp_path, monkeypatch, caplog, capsys
):
    import services.detector.training.calibrate as calibration
    import services.detector.training.train_compact as training

    def no_violations(*args, **kwargs):
        raise ValueError("an operating point needs both satisfied and violated constraints in the split")

    monkeypatch.setattr(training, "train", lambda *args, **kwargs: {"best_epoch": 1})
    monkeypatch.setattr(calibration, "calibrate", no_violations)
    root, _ = dataset
    with caplog.at_level("WARNING", logger="doremi.detector"):
        assert doremi(["detector", "train", "--data", str(root), "--out", str(tmp_path / "w"), "--threads", "1"]) == 0
    assert json.loads(capsys.readouterr().out)["operating_point"] is None
    assert any("uncalibrated (the service will use 0.5)" in r.getMessage() for r in caplog.records)


def test_collection_is_deterministic_and_eval_refuses_a_split_that_differs_from_its_checksums(tmp_path, capsys):
    from services.detector.dataset.checksums import SplitMismatch, read_checksums, split_checksum, verify_split

    config = CollectConfig(episodes={"train": 2, "test": 1}, time_limit_s=2.0, randomised_train_fraction=1.0)
    first, second = tmp_path / "first", tmp_path / "second"
    collect(first, config, ("train", "test"))
    collect(second, config, ("train", "test"))
    assert read_checksums(first) == read_checksums(second), "the same seeds give the same frames, byte for byte"
    assert read_checksums(first)["test"] == split_checksum(first, "test") and verify_split(first, "test")
    assert verify_split(first, "val") is False, "a split without recorded checksums is not claimed verified"

    frame = sorted((first / "frames" / "test").iterdir())[0]
    image = cv2.imread(str(frame))
    image[0, 0] = 255 - image[0, 0]
    cv2.imwrite(str(frame), image)
    with pytest.raises(SplitMismatch, match="frames_sha256"):
        verify_split(first, "test")
    with pytest.raises(SystemExit, match="not the one checksums.json records"):
        doremi(["detector", "eval", "--split", "test", "--data", str(first)])


def test_randomised_training_episodes_change_only_the_rendering(tmp_path):
    plain, randomised = tmp_path / "plain", tmp_path / "randomised"
    for root, fraction in ((plain, 0.0), (randomised, 1.0)):
        collect(
            root, CollectConfig(episodes={"train": 1}, time_limit_s=2.0, randomised_train_fraction=fraction), ("train",)
        )
    rows = [[(r.frame, r.predicate, r.answer_yes) for r in read_split(root, "train")] for root in (plain, randomised)]
    assert rows[0] == rows[1], "the same episode and labels: only rendering fields of the model change"
    frame = rows[0][0][0]
    a, b = (cv2.imread(str(root / frame)).astype(int) for root in (plain, randomised))
    assert abs(a - b).mean() > 10, "background, light and camera differ"


def test_the_committed_evaluation_splits_match_their_checksums():
    from services.detector.dataset.checksums import COMMITTED_SPLITS, read_checksums, verify_split

    root = COMMITTED_SPLITS / "tabletop"
    assert set(read_checksums(root)) == {"val", "test", "unseen"}
    assert all(verify_split(root, split) for split in ("val", "test", "unseen"))


def test_a_split_collected_again_keeps_none_of_the_last_collections_frames(tmp_path):
    collect(tmp_path, CollectConfig(episodes={"test": 2}, time_limit_s=1.0), ("test",))
    collect(tmp_path, CollectConfig(episodes={"test": 1}, time_limit_s=1.0), ("test",))
    on_disk = {str(p.relative_to(tmp_path)) for p in (tmp_path / "frames" / "test").glob("*.jpg")}
    assert on_disk == {r.frame for r in read_split(tmp_path, "test")}, "only the frames the labels name"


def test_train_adds_the_train_splits_of_further_folders_and_refuses_one_of_another_scene(
    dataset, tmp_path, monkeypatch, capsys
):
    import shutil

    import services.detector.training.calibrate as calibration
    import services.detector.training.train_compact as training

    root, _ = dataset
    more = tmp_path / "more"
    shutil.copytree(root, more)
    rows = training.split_rows(root, "train", [more])
    assert len(rows) == 2 * len(read_split(root, "train"))
    assert len(load_frames(root, rows)) == 2 * len(load_frames(root, read_split(root, "train"))), "each folder's frames"
    seen = {}
    monkeypatch.setattr(
        training, "train", lambda *args, **kwargs: seen.update(kwargs, config=args[2]) or {"best_epoch": 1}
    )
    monkeypatch.setattr(calibration, "calibrate", lambda *args, **kwargs: {"violation_confidence": 0.5})
    args = ["detector", "train", "--data", str(root), "--out", str(tmp_path / "w"), "--threads", "1"]
    assert doremi([*args, "--more-data", str(more)]) == 0
    assert seen["more_data"] == [more]
    assert seen["config"].training["more_data"][str(more)]["splits"]["train"]["episodes"] == 2, "recorded"
    capsys.readouterr()
    meta = json.loads((more / "meta.json").read_text())
    meta["config"]["scene"] = "room"
    (more / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(SystemExit, match="differs from .* in scene"):
        doremi([*args, "--more-data", str(more)])


def test_placing_only_labels_the_frames_of_the_running_places_alone(tmp_path):
    config = CollectConfig(episodes={"train": 1}, time_limit_s=8.0)
    collect(tmp_path / "all", config, ("train",))
    collect(tmp_path / "placing", replace(config, placing_only=True), ("train",))
    every = read_split(tmp_path / "all", "train")
    placing = read_split(tmp_path / "placing", "train")
    assert placing, "a pick-place episode places within 8 s"
    frames = {r.frame for r in placing}
    assert frames < {r.frame for r in every}, "the same episode's frames, fewer of them"
    assert any(r.predicate.startswith("holding") and r.answer_yes for r in placing), "the block held over its target"
    times = sorted({r.sim_time_s for r in placing})
    assert times[-1] - times[0] < 0.5 * (max(r.sim_time_s for r in every) - min(r.sim_time_s for r in every))
    meta = json.loads((tmp_path / "placing" / "meta.json").read_text())
    assert meta["config"]["placing_only"] is True


def test_train_chooses_the_epoch_also_on_the_val_splits_of_further_folders(dataset, tmp_path, monkeypatch, capsys):
    import shutil

    import services.detector.training.calibrate as calibration
    import services.detector.training.train_compact as training

    root, _ = dataset
    more = tmp_path / "more"
    shutil.copytree(root, more)
    rows = training.split_rows(root, "val", [more])
    assert len(rows) == 2 * len(read_split(root, "val")) and rows[0] == read_split(root, "val")[0], "--data's first"
    seen, calibrated_on = {}, []
    monkeypatch.setattr(
        training, "train", lambda *args, **kwargs: seen.update(kwargs, config=args[2]) or {"best_epoch": 1}
    )
    monkeypatch.setattr(
        calibration, "calibrate", lambda *args, **kwargs: calibrated_on.append(args[1]) or {"violation_confidence": 0.5}
    )
    args = ["detector", "train", "--data", str(root), "--out", str(tmp_path / "w"), "--threads", "1"]
    assert doremi([*args, "--more-val", str(more)]) == 0
    assert seen["more_val"] == [more] and seen["more_data"] == []
    assert seen["config"].training["more_val"][str(more)]["splits"]["val"]["episodes"] == 1, "recorded"
    assert calibrated_on == [root], "the operating point is chosen on --data's val alone"
    capsys.readouterr()
    (more / "val.jsonl").unlink()
    with pytest.raises(SystemExit, match="--more-val: no val split"):
        doremi([*args, "--more-val", str(more)])
