"""The sweep machinery (suites → jobs → parallel runner → results.json, table, plots) on a toy engine."""

import json
import statistics

import pytest

from evaluation.aggregate import EpisodeRecord, summarize
from evaluation.report import load_results, markdown_table, records_of
from evaluation.runner import RayUnavailable, load_factory, run_jobs
from evaluation.suites import SUITES, episode_seed, get_suite, jobs
from evaluation.sweep import SweepOptions, run_suites
from tests.evaluation.toy_runner import FAILING_SEED, toy_outcome

TOY = "tests.evaluation.toy_runner:ToyRunner"


def test_suites_match_the_paper_tables() -> None:
    t1 = SUITES["table1"]
    assert [v.policy for v in t1.variants] == ["saycan", "repeat", "inner_monologue", "doremi", "im_oracle"]
    assert [lv.label for lv in t1.settings[0].levels] == ["p=0", "p=0.2", "p=0.3"]
    assert [lv.disturbances.place_noise_cm for lv in t1.settings[2].levels] == [0, 1, 2, 3]
    assert all(lv.disturbances.drop_p == 0.1 for lv in t1.settings[2].levels)
    t2 = SUITES["table2"]
    assert [v.policy for v in t2.variants] == ["saycan", "inner_monologue", "periodic", "doremi", "im_oracle"]
    assert all(lv.disturbances.pick_failure_p == 0.1 for lv in t2.settings[2].levels)
    assert [v.options["detector_period_s"] for v in SUITES["table7"].variants] == [0.2, 0.4, 0.6, 1.0, 1.5]
    assert [v.options.get("ensemble_k") for v in SUITES["table8"].variants] == [None, 1, 2]
    assert len(SUITES["table9"].settings) == 4


def test_the_unseen_suite_runs_unseen_stacks_with_the_detector_and_with_the_ground_truth() -> None:
    from language.scenes import UNSEEN_BLOCK_COLOURS

    suite = get_suite("unseen")
    all_jobs = list(jobs(suite, seeds=1, episodes=2))
    assert len(all_jobs) == 3 * 2 * 2
    for job in all_jobs:
        assert job.task.task == "stack_in_order" and job.task.params.unseen
        assert set(job.task.params.blocks) <= set(UNSEEN_BLOCK_COLOURS)
        assert (job.task.disturbances.drop_p, job.task.disturbances.place_noise_cm) == (0.1, 2.0)
    detector = {job.variant: job.task.detector for job in all_jobs}
    assert detector == {"DoReMi": "service", "DoReMi (ground truth)": "oracle"}
    assert {tuple(j.task.params.blocks) for j in all_jobs if j.level == "teal, maroon, gold"} == {
        ("teal", "maroon", "gold")
    }


def test_jobs_share_seeds_across_variants() -> None:
    suite = get_suite("table1")
    all_jobs = list(jobs(suite, seeds=2, episodes=3, max_levels=1))
    assert len(all_jobs) == 3 * 1 * 5 * 2 * 3
    by_variant: dict[str, list[int]] = {}
    for job in all_jobs:
        by_variant.setdefault((job.setting, job.variant), []).append(job.task.seed)
    assert len({tuple(seeds) for seeds in by_variant.values()}) == 1
    assert episode_seed(0, 1, 2) == 10_002
    assert all(job.task.clock == "fast" for job in all_jobs)


def test_bad_suite_and_sizes() -> None:
    with pytest.raises(ValueError, match="unknown suite 'table3'"):
        get_suite("table3")
    with pytest.raises(ValueError, match="seeds and episodes"):
        list(jobs(get_suite("table1"), seeds=0, episodes=1))


def test_pool_matches_inline_and_keeps_job_order() -> None:
    job_list = list(jobs(get_suite("table1"), seeds=2, episodes=2, max_levels=2))[:12]
    inline = run_jobs(job_list, workers=1, factory=TOY)
    pooled = run_jobs(job_list, workers=2, factory=TOY)
    assert inline == pooled
    assert [r.seed for r in inline] == [j.task.seed for j in job_list]


def test_crashed_episode_is_recorded_as_failure() -> None:
    job = next(iter(jobs(get_suite("table1"), seeds=1, episodes=1, base_seed=FAILING_SEED)))
    (record,) = run_jobs([job], factory=TOY)
    assert record.result is None
    assert "sim session lost" in record.error
    assert not record.success


def test_ray_path_fails_clearly_without_ray() -> None:
    try:
        import ray  # noqa: F401
    except ImportError:
        with pytest.raises(RayUnavailable, match="needs Ray"):
            run_jobs([], factory=TOY, ray_address="ray://head:10001")
    else:
        pytest.skip("ray is installed here")


def test_bad_factory_spec() -> None:
    with pytest.raises(ValueError, match="module:callable"):
        load_factory("evaluation.engine")


def test_aggregates_are_mean_and_std_over_seeds() -> None:
    suite = get_suite("table1")
    job_list = [
        j for j in jobs(suite, seeds=3, episodes=4) if j.level == "p=0.2" and j.setting == suite.settings[0].name
    ]
    records = run_jobs(job_list, factory=TOY)
    cells = {c.variant: c for c in summarize(records)}
    for variant, cell in cells.items():
        per_seed = []
        times = []
        for seed_index in range(3):
            group = [j for j in job_list if j.variant == variant and j.seed_index == seed_index]
            outcomes = [toy_outcome(j.task) for j in group]
            per_seed.append(100 * sum(ok for ok, _ in outcomes) / len(outcomes))
            if ok_times := [t for ok, t in outcomes if ok]:
                times.append(statistics.fmean(ok_times))
        assert cell.success_pct.mean == pytest.approx(statistics.fmean(per_seed))
        assert cell.success_pct.std == pytest.approx(statistics.pstdev(per_seed))
        assert cell.exec_time_s.mean == pytest.approx(statistics.fmean(times))
        assert cell.episodes == 12
    assert cells["DoReMi"].confusion.tn == 12
    assert cells["DoReMi"].true_violations == 12
    assert cells["DoReMi"].steps_per_episode == 2


def test_eval_writes_results_table_and_plots(tmp_path) -> None:
    options = SweepOptions(seeds=2, episodes=2, workers=1, runner=TOY, command="doremi eval --suite table1", quiet=True)
    assert run_suites("table1", tmp_path, options) == 0
    document = load_results(tmp_path)
    assert document["seeds"] == 2 and document["episodes_per_seed"] == 2
    assert len(document["episodes"]) == (3 + 4 + 4) * 5 * 4
    table = (tmp_path / "table.md").read_text()
    assert "| Pick and place with random drop p | p=0.2 |" in table
    assert "SR % DoReMi" in table and "Time s IM" in table and "Time s SayCan" not in table
    assert "(paper: 4 × 12)" in table
    plots = sorted(p.name for p in (tmp_path / "plots").iterdir())
    assert len(plots) == 3 and all(p.startswith("table1_") and p.endswith(".png") for p in plots)
    assert (tmp_path / "plots" / plots[0]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    checks = document["acceptance"]
    assert checks and all(c["level"] not in ("p=0", "n=0") or "drop" in c["setting"] for c in checks)
    # the toy engine makes DoReMi succeed at least as often and faster than IM: every check passes
    assert all(c["success_ok"] for c in checks)
    assert all(c["time_ok"] for c in checks if c["time_ok"] is not None)
    json.dumps(document)


def test_confusion_table_layout(tmp_path) -> None:
    options = SweepOptions(seeds=1, episodes=2, runner=TOY, max_levels=1, quiet=True)
    run_suites("table9", tmp_path, options)
    table = (tmp_path / "table.md").read_text()
    assert "| TP | TN | FP | FN | TPR | TNR | PPV | NPV |" in table
    records = records_of(load_results(tmp_path / "results.json"))
    assert all(isinstance(r, EpisodeRecord) for r in records)
    assert "N/A" in markdown_table(get_suite("table9"), summarize(records))  # no violation at p=0: TNR undefined


def test_all_suites_layout(tmp_path) -> None:
    options = SweepOptions(seeds=1, episodes=1, runner=TOY, max_levels=1, quiet=True)
    for name in ("table2", "table5", "table6", "table7", "table8"):
        run_suites(name, tmp_path / name, options)
        assert (tmp_path / name / "table.md").read_text().count("\n| ") >= 2


def test_backend_columns_get_their_own_stack(tmp_path) -> None:
    options = SweepOptions(
        seeds=1, episodes=1, runner="tests.evaluation.toy_runner:BackendEchoRunner", max_levels=1, quiet=True
    )
    run_suites("table5", tmp_path, options)
    records = records_of(load_results(tmp_path))
    by_variant = {r.variant: r.result["ended_reason"] for r in records}
    assert by_variant["DoReMi (compact)"] == "detector=compact"
    assert by_variant["DoReMi (tabletop weights)"] == (
        'detector=compact settings={"allow_untrained_scene": true, "scene_models": {}}'
    ), "the tabletop weights answer the room: no room weights, the refusal lifted"
    assert by_variant["DoReMi (blip2)"] == "detector=blip2"
    assert by_variant["DoReMi (oracle)"] == "detector=default"


def test_oracle_mode_reaches_every_task_and_skips_the_detector(tmp_path) -> None:
    options = SweepOptions(
        seeds=1,
        episodes=1,
        runner="tests.evaluation.toy_runner:BackendEchoRunner",
        max_levels=1,
        detector_mode="oracle",
        quiet=True,
    )
    run_suites("table8", tmp_path, options)
    records = records_of(load_results(tmp_path))
    assert all(r.task["detector"] == "oracle" for r in records)
    assert all(r.result["ended_reason"] == "detector=none" for r in records)
    with pytest.raises(ValueError, match="compares detector backends"):
        run_suites("table5", tmp_path / "t5", options)


@pytest.mark.parametrize("name", ["table1", "table2"])
def test_paper_numbers_cover_every_row_and_column(name: str) -> None:
    from evaluation.paper import paper_cells

    suite = get_suite(name)
    paper = paper_cells(name)
    rows = {(s.name, lv.label) for s in suite.settings for lv in s.levels}
    assert rows == set(paper)
    for row in paper.values():
        assert {v.name for v in suite.variants} <= set(row)
        assert all("success" in row[v.name] for v in suite.variants)


def test_report_shows_ours_beside_the_paper(tmp_path) -> None:
    run_suites("table1", tmp_path, SweepOptions(seeds=1, episodes=1, runner=TOY, max_levels=1, quiet=True))
    table = (tmp_path / "table.md").read_text()
    assert "Beside the paper's numbers" in table
    assert "| Pick and place with random drop p | p=0 | 100 / 100 |" in table  # no spread, no ±
    assert "/ 2.7 |" in table


def test_report_names_the_detector_models_and_warnings_its_episodes_got(tmp_path) -> None:
    from evaluation.report import markdown_report

    run_suites("table1", tmp_path, SweepOptions(seeds=1, episodes=1, runner=TOY, max_levels=1, quiet=True))
    document = load_results(tmp_path)
    assert "Detector warnings" not in markdown_report(get_suite("table1"), document)
    warning = "model m was trained on tabletop frames only; its answers on room frames are untested"
    for row in document["episodes"][:2]:
        row["result"]["detector_warnings"] = [warning]
        row["result"]["detector_models"] = ["compact/doremi-compact-tabletop-v3 at violation confidence 0.87"]
    report = markdown_report(get_suite("table1"), document)
    assert report.count(warning) == 1 and "Detector warnings" in report
    assert report.count("Detector: `compact/doremi-compact-tabletop-v3 at violation confidence 0.87`") == 1
