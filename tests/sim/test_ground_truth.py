"""Ground truth: the layout, predicates, the constraint checker, instructions, determinism."""

import math
import threading

import numpy as np
import pytest

from language import Predicate
from schemas.tasks import TaskSpec
from services.sim.errors import SceneError
from services.sim.objects.colors import COLORS, SEEN_COLORS, UNSEEN_COLORS
from services.sim.predicates import ConstraintCheckError
from services.sim.scenes.tabletop import MIN_BLOCK_GAP, MIN_FIXTURE_GAP, TabletopScene
from services.sim.tasks.tabletop import parse_instruction, stack_instruction
from tests.sim.conftest import STACK_SKILLS, make_session, run_skill


def test_layout_has_no_overlaps_and_stays_clear_of_the_fixture():
    for seed in range(30):
        scene = TabletopScene(TaskSpec(task="stack_in_order", seed=seed))
        xy = [scene.object_pos(n)[:2] for n in scene.block_names]
        for i in range(len(xy)):
            assert math.dist(xy[i], scene.fixture_xy) >= MIN_FIXTURE_GAP - 1e-3
            for j in range(i):
                assert math.dist(xy[i], xy[j]) >= MIN_BLOCK_GAP - 1e-3
        assert all(scene.evaluate(Predicate("on", (n, "table"))) for n in scene.block_names)


def test_seed_draws_the_task_and_the_colours():
    a = TabletopScene(TaskSpec(task="stack_in_order", seed=11))
    b = TabletopScene(TaskSpec(task="stack_in_order", seed=11))
    c = TabletopScene(TaskSpec(task="stack_in_order", seed=12))
    assert a.instruction == b.instruction and a.block_names == b.block_names
    assert len(a.task_def.colors) == 3 and set(a.task_def.colors) <= set(SEEN_COLORS)
    assert (a.block_names, a.fixture_xy) != (c.block_names, c.fixture_xy)


def test_every_listed_colour_is_available():
    for color in ("red", "green", "blue", "yellow", "purple", "orange", "brown", "cyan", "gray", "pink"):
        assert color in SEEN_COLORS
    assert not set(SEEN_COLORS) & set(UNSEEN_COLORS)
    scene = TabletopScene(
        TaskSpec(task="stack_in_order", params={"blocks": ["lime", "navy", "red"], "unseen": True}, seed=0)
    )
    assert scene.block_names[:3] == ["lime block", "navy block", "red block"]


def test_unseen_draws_random_backgrounds():
    seen = TabletopScene(TaskSpec(task="pick_place", seed=4))
    unseen = TabletopScene(TaskSpec(task="pick_place", seed=4, params={"unseen": True}))
    table = seen.model.geom("table").id
    assert not np.allclose(seen.model.geom_rgba[table], unseen.model.geom_rgba[table])
    assert set(c for c in unseen.task_def.colors) <= set(COLORS)


def test_instruction_to_params_and_back():
    assert parse_instruction("stack_in_order", "Stack blocks in the order of blue, red, and green") == [
        "blue",
        "red",
        "green",
    ]
    assert parse_instruction("stack_in_order", "stack the blocks in the order of brown and red.") == ["brown", "red"]
    assert parse_instruction("pick_place", "Pick the red block and place it in the fixture") == ["red"]
    assert parse_instruction("pick_place", "Put the cyan block in the fixture") == ["cyan"]
    assert stack_instruction(["blue", "red", "green"]) == "Stack blocks in the order of blue, red, and green"
    scene = TabletopScene(TaskSpec(task="stack_in_order", params={"blocks": ["blue", "red", "green"]}))
    assert scene.instruction == "Stack blocks in the order of blue, red, and green"
    scene = TabletopScene(
        TaskSpec(task="stack_in_order", instruction="Stack blocks in the order of pink, gray, and cyan")
    )
    assert scene.task_def.colors == ("pink", "gray", "cyan")


@pytest.mark.parametrize(
    ("spec", "field"),
    [
        ({"task": "stack_in_order", "instruction": "Build a tower"}, "instruction"),
        ({"task": "stack_in_order", "params": {"blocks": ["red", "chartreuse"]}}, "params.blocks"),
        ({"task": "stack_in_order", "params": {"blocks": ["red", "red"]}}, "params.blocks"),
        (
            {
                "task": "pick_place",
                "instruction": "Pick the red block and place it in the fixture",
                "params": {"block": "blue"},
            },
            "instruction",
        ),
    ],
)
def test_bad_task_parameters_name_the_field(spec, field):
    with pytest.raises(SceneError) as err:
        TabletopScene(TaskSpec(**spec))
    assert err.value.field == field


def test_checker_maps_the_papers_constraint_texts(stack_session):
    s = stack_session
    run_skill(s, "Pick the red block")
    results = s.check(
        [
            "The robot is holding red block",
            "the red block is on the blue block",
            "The robot is holding red block, the green block is on the table",
            "red block on blue block",
            "The robot is not holding green block",
        ]
    ).results
    assert [r.satisfied for r in results] == [True, False, True, False, True]
    assert results[0].predicates == ["holding(red block)"]
    assert results[2].predicates == ["holding(red block)", "on(green block, table)"]
    assert results[4].predicates == ["not holding(green block)"]
    run_skill(s, "Place the red block on the blue block")
    results = s.check(
        [
            "the red block is on the blue block",
            "red block on blue block",
            "The robot is holding red block",
            "the blue block is on the table",
            "the red block is on the table",
        ]
    ).results
    assert [r.satisfied for r in results] == [True, True, False, True, False]


def test_in_fixture_ground_truth():
    s = make_session(task="pick_place", params={"block": "red"}, seed=9)
    assert not s.check(["the red block is in the fixture"]).results[0].satisfied
    run_skill(s, "Pick the red block")
    run_skill(s, "Place the red block in the fixture")
    results = s.check(
        ["the red block is in the fixture", "red block on fixture", "the red block is on the table"]
    ).results
    assert [r.satisfied for r in results] == [True, True, False]
    assert s.state().goal_satisfied


@pytest.mark.parametrize(
    ("texts", "index", "words"),
    [
        (["The robot is not holding meat"], 0, "unknown object 'meat'"),
        (["The robot is holding red block", "purple elephants dance"], 1, "expected"),
        (["the red block is in the blue block"], 0, "no container"),
        (["no obstacle in the front"], 0, "no 'obstacle_ahead' predicate"),
        (["  ,  "], 0, "empty"),
    ],
)
def test_checker_says_what_it_cannot_parse(stack_session, texts, index, words):
    with pytest.raises(ConstraintCheckError) as err:
        stack_session.check(texts)
    assert err.value.index == index and words in err.value.reason


def test_admissible_constraints_all_check(stack_session):
    texts = stack_session.scene.admissible_constraints()
    assert "The robot is holding red block" in texts and "The red block is not on the blue block" in texts
    assert "The red block is in the fixture" in texts
    results = stack_session.check(texts[:32]).results
    assert len(results) == 32


def _episode_fingerprint(seed: int) -> tuple[bytes, list]:
    s = make_session(
        task="stack_in_order",
        params={"blocks": ["blue", "red", "green"]},
        seed=seed,
        disturbances={"drop_p": 0.5, "place_noise_cm": 2.0},
    )
    events = []
    for skill in STACK_SKILLS:
        events += run_skill(s, skill, dt=0.13)[1]
    return s.scene.data.qpos.tobytes() + s.scene.data.qvel.tobytes(), [e.model_dump() for e in events]


def test_same_seed_and_calls_give_bit_identical_state_across_threads():
    first = _episode_fingerprint(21)
    out = {}
    thread = threading.Thread(target=lambda: out.setdefault("run", _episode_fingerprint(21)))
    thread.start()
    thread.join()
    assert out["run"][0] == first[0]
    assert out["run"][1] == first[1]
    assert _episode_fingerprint(22)[0] != first[0]


def test_same_seed_and_calls_give_bit_identical_state_across_processes():
    import hashlib
    import subprocess
    import sys

    code = (
        "import hashlib; from tests.sim.test_ground_truth import _episode_fingerprint; "
        "print(hashlib.sha256(_episode_fingerprint(21)[0]).hexdigest())"
    )
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    other = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120, cwd=root
    )
    assert other.stdout.strip() == hashlib.sha256(_episode_fingerprint(21)[0]).hexdigest()


def test_turning_one_disturbance_on_leaves_the_others_draws_alone():
    from schemas.tasks import Disturbances
    from services.sim.disturbances import DisturbanceStreams

    a = DisturbanceStreams(Disturbances(place_noise_cm=3.0), seed=5)
    b = DisturbanceStreams(Disturbances(place_noise_cm=3.0, drop_p=2.0, pick_failure_p=0.5), seed=5)
    for _ in range(20):
        b.drops_now(0.01, "red block")
        b.pick_fails("red block")
    assert np.array_equal(a.place_offset(), b.place_offset())
    offsets = [np.linalg.norm(a.place_offset()) for _ in range(200)]
    assert max(offsets) <= 0.03 and min(offsets) >= 0.0
    assert not DisturbanceStreams(Disturbances(), seed=5).drops_now(1.0, "red block")


def _ticks_until_drop(streams, obj: str, dt: float = 0.01, limit: int = 100_000) -> int:
    for n in range(1, limit):
        if streams.drops_now(dt, obj):
            return n
    return limit


def test_a_grasp_drops_after_the_same_hold_time_whatever_was_held_before():
    """Paired draws: the k-th grasp of an object draws its own hold time, so two policies on one
    seed drop the red block at the same moment of its grasp although their histories differ."""
    from schemas.tasks import Disturbances
    from services.sim.disturbances import DisturbanceStreams

    config = Disturbances(drop_p=0.3)
    a, b = DisturbanceStreams(config, seed=11), DisturbanceStreams(config, seed=11)
    for _ in range(37):  # a holds the blue block first (it does not drop that soon at p=0.3 on this seed)
        a.drops_now(0.01, "blue block")
    a.drops_now(0.01, None)
    first_a, first_b = _ticks_until_drop(a, "red block"), _ticks_until_drop(b, "red block")
    assert first_a == first_b
    b.drops_now(0.01, None)
    for _ in range(5):  # b idles longer before its second grasp: no draw while nothing is held
        b.drops_now(0.01, None)
    assert _ticks_until_drop(a, "red block") == _ticks_until_drop(b, "red block")
    other_seeds = [_ticks_until_drop(DisturbanceStreams(config, seed=s), "red block") for s in range(12, 16)]
    assert any(t != first_a for t in other_seeds)  # the draw depends on the seed


def test_per_grasp_hold_times_have_the_per_tick_drop_law():
    """Ticks until the drop are geometric with 1 - exp(-p·dt) per tick (5.1), as a per-tick draw is."""
    import math

    from schemas.tasks import Disturbances
    from services.sim.disturbances import DisturbanceStreams

    p, dt = 2.0, 0.01
    ticks = [
        _ticks_until_drop(DisturbanceStreams(Disturbances(drop_p=p), seed=s), "red block", dt) for s in range(2000)
    ]
    expected = 1.0 / (1.0 - math.exp(-p * dt))
    mean = float(np.mean(ticks))
    assert abs(mean - expected) < 4 * expected / math.sqrt(len(ticks))
    survived = np.mean([t > 50 for t in ticks])
    assert abs(survived - math.exp(-p * dt * 50)) < 0.04
