"""In-process scripted episodes with a per-tick hook: frames labelled by the checker, as data collection does."""

from schemas.tasks import TaskSpec
from services.sim.render import FrameRenderer
from services.sim.runner import open_session, run_expert


def test_expert_episode_with_labelled_frames_every_tick():
    session = open_session(TaskSpec(task="pick_place", params={"block": "red"}, seed=2, disturbances={"drop_p": 1.0}))
    renderer = FrameRenderer()
    labelled = []

    def on_tick(s, step):
        rgb, t = renderer.render_rgb(s, "front", 64, 64)
        truth = s.check(["The robot is holding red block"]).results[0].satisfied
        labelled.append((t, rgb.shape, truth, [e.kind for e in step.events]))

    try:
        log = run_expert(session, on_tick=on_tick, time_limit_s=30.0)
    finally:
        renderer.forget(session.id)
    assert log.success
    assert len(labelled) == round(log.sim_time_s / 0.2)
    assert all(shape == (64, 64, 3) for _, shape, _, _ in labelled)
    assert {True, False} <= {truth for _, _, truth, _ in labelled}
    # A drop shows in the labels: the tick that reports a 'drop' event answers False.
    dropped = [truth for _, _, truth, kinds in labelled if "drop" in kinds]
    assert dropped and not any(dropped)
    assert log.skills[-1][0] == "Place the red block in the fixture" and log.skills[-1][1] == "succeeded"
