"""Acceptance of the room scene: the scripted expert completes the tasks (paper 5.2.1, Table 2).

move_box in at least 19 of 20 seeds and prepare_food with 3 foods in at least 18 of 20 (no
disturbances); obstacle avoidance with obstacles appearing (d = 0.6) when the expert monitors
"no obstacle in the front" every 0.2 s against ground truth, and collisions when it does not.
"""

import pytest

from services.sim.runner import run_episode
from tests.sim.room.conftest import expert_for, room_session

SEEDS = range(20)


def _episode(task: str, seed: int, *, monitor: bool = True, **kw):
    session = room_session(task, seed, **kw)
    return run_episode(session, expert_for(session), monitor=monitor)


@pytest.mark.slow
def test_move_box_succeeds_in_at_least_19_of_20_seeds():
    records = [_episode("move_box", seed) for seed in SEEDS]
    assert sum(r.success for r in records) >= 19, [(s, r.skills[-1]) for s, r in zip(SEEDS, records) if not r.success]
    times = sorted(r.sim_time_s for r in records if r.success)
    assert times[len(times) // 2] < 45.0  # of the order of the paper's ~32 s (Table 2)


@pytest.mark.slow
def test_prepare_food_with_three_foods_succeeds_in_at_least_18_of_20_seeds():
    foods = {"foods": ["apple", "banana", "lemon"]}
    records = [_episode("prepare_food", seed, params=foods) for seed in SEEDS]
    assert sum(r.success for r in records) >= 18, [(s, r.skills[-3:]) for s, r in zip(SEEDS, records) if not r.success]
    assert all(r.violations == 0 for r in records)  # noise-free: no constraint ever fails (Table 6, p = 0)


@pytest.mark.slow
def test_obstacle_avoidance_recovers_with_monitoring_and_collides_without():
    seeds = range(10)
    monitored = [_episode("obstacle_avoidance", s, obstacle_density=0.6) for s in seeds]
    open_loop = [_episode("obstacle_avoidance", s, monitor=False, obstacle_density=0.6) for s in seeds]
    had_obstacles = [any(e.kind == "obstacle_appeared" for e in r.events) for r in open_loop]
    assert sum(had_obstacles) >= 3
    assert all(r.success for r in monitored)
    assert all(not any(e.kind == "collision" for e in r.events) for r in monitored)
    for r, obstacles in zip(open_loop, had_obstacles):
        assert r.success != obstacles  # an obstacle in the way of a blind go-forward is always hit


@pytest.mark.slow
def test_move_box_recovers_from_drops_when_monitored():
    records = [_episode("move_box", seed, drop_p=0.1) for seed in range(6)]
    dropped = [r for r in records if any(e.kind == "drop" for e in r.events)]
    assert dropped, "p = 0.1/s over ~10 s of carrying should drop at least once in 6 episodes"
    assert all(r.success for r in records)
    recovered = [r for r in dropped if sum(s["skill"].startswith("Pick up") for s in r.skills) >= 2]
    assert recovered  # a box that fell on the way was walked back to and picked up again


@pytest.mark.slow
def test_five_unseen_foods_on_random_backgrounds_fit_the_90_s_limit():
    foods = {"foods": ["fish", "carrot", "pear", "pumpkin", "corn"], "unseen": True}
    records = [_episode("prepare_food", seed, params=foods) for seed in range(3)]
    assert all(r.success for r in records), [r.skills[-3:] for r in records if not r.success]
    assert max(r.sim_time_s for r in records) < 90.0


def test_an_episode_whose_expert_retries_a_skill_that_fails_at_once_ends():
    """A food dropped under a table cannot be reached: 'Go to' it fails without sim time passing, and
    the expert proposes it again; the episode ends there (it used to spin forever at one instant)."""
    from schemas.tasks import Disturbances, TaskSpec
    from services.sim.runner import open_session

    spec = TaskSpec(
        scene="room",
        task="prepare_food",
        seed=100002,
        disturbances=Disturbances(drop_p=0.2, pick_failure_p=0.1, obstacle_density=0.3),
    )
    record = run_episode(open_session(spec), monitor=False, end_on_collision=False)
    last = record.skills[-1]
    assert last["state"] == "failed" and "cannot lift it out" in last["reason"]
    assert record.sim_time_s < 90.0 and not record.success
