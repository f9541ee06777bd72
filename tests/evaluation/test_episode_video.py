"""The episode video recorder on a synthetic event stream, in the order the engine emits it."""

import numpy as np
from PIL import Image

from orchestrator.films.recorder import EpisodeVideoRecorder


def frame(value: int) -> np.ndarray:
    return np.full((64, 64, 3), value, np.uint8)


def test_verdicts_skills_and_constraints_follow_the_events(tmp_path) -> None:
    rec = EpisodeVideoRecorder()
    rec.on_event("plan", 0.0, {"step": "pick red block"})
    rec.on_event("step_started", 0.0, {"step": 1, "skill": "pick red block", "constraints": []})
    rec.on_event("step_ended", 1.4, {"step": 1, "skill": "pick red block", "outcome": "succeeded"})
    rec.on_frame(frame(10), 1.4)  # a success check: no tick follows
    rec.on_event(
        "step_started",
        1.4,
        {"step": 2, "skill": "place red block in fixture", "constraints": ["robot is holding red block"]},
    )
    rec.on_frame(frame(20), 1.6)
    rec.on_event(
        "detector_tick",
        1.6,
        {
            "step": 2,
            "tick": 1,
            "answers": [{"constraint": "robot is holding red block", "satisfied": True, "truth": True}],
        },
    )
    rec.on_frame(frame(30), 1.8)
    rec.on_event(
        "detector_tick",
        1.8,
        {
            "step": 2,
            "tick": 2,
            "answers": [{"constraint": "robot is holding red block", "satisfied": False, "truth": False}],
        },
    )
    rec.on_event("step_ended", 1.8, {"step": 2, "skill": "place red block in fixture", "outcome": "aborted"})
    rec.on_frame(frame(40), 2.0)  # no tick at 2.0: the latest tick's verdict carries on
    frames = rec.frames
    assert [f.verdict for f in frames] == [None, "satisfied", "violation", "violation"]
    assert [f.verdict_time_s for f in frames] == [None, 1.6, 1.8, 1.8]
    assert frames[0].skill is None
    assert frames[1].skill == "place red block in fixture"
    assert frames[2].violated == frames[3].violated == ("robot is holding red block",)
    assert frames[3].skill is None
    path = rec.write(tmp_path / "episode.gif")
    assert Image.open(path).n_frames == 3  # 0.6 s of sim time at 5 fps
    assert rec.encode("mp4")[4:8] == b"ftyp"


def test_tick_for_another_instant_colours_only_the_frames_after_it() -> None:
    rec = EpisodeVideoRecorder()
    rec.on_frame(frame(1), 0.2)
    rec.on_event("detector_tick", 0.4, {"answers": [{"constraint": "a", "satisfied": False}]})
    rec.on_frame(frame(2), 0.6)
    assert [f.verdict for f in rec.frames] == [None, "violation"]


def test_a_second_tick_at_one_instant_keeps_the_frame_of_the_first() -> None:
    rec = EpisodeVideoRecorder()
    rec.on_frame(frame(1), 0.2)
    rec.on_event("detector_tick", 0.2, {"answers": [{"constraint": "a", "satisfied": True}]})
    rec.on_event("detector_tick", 0.2, {"answers": [{"constraint": "b", "satisfied": False}]})
    assert rec.frames[0].verdict == "satisfied" and rec.frames[0].constraints == ("a",)
    assert rec.verdict == "violation"  # what the next frame will carry


def test_frame_cap() -> None:
    rec = EpisodeVideoRecorder(max_frames=2)
    for i in range(4):
        rec.on_frame(frame(i), i * 0.2)
    assert len(rec.frames) == 2 and rec.dropped == 2
