"""benchmarks/rerun_episodes.py --out: a run written again with some episodes rerun, readable as a run."""

import argparse
import importlib.util
from pathlib import Path

import pytest

from evaluation.report import load_results
from evaluation.sweep import SweepOptions, run_suites

TOY = "tests.evaluation.toy_runner:ToyRunner"
SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "rerun_episodes.py"


def rerun_module():
    spec = importlib.util.spec_from_file_location("rerun_episodes", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_out_replaces_only_the_rerun_episodes_and_recomputes_the_cells(tmp_path) -> None:
    rerun = rerun_module()
    run_suites("table1", tmp_path / "source", SweepOptions(seeds=1, episodes=4, runner=TOY, max_levels=2, quiet=True))
    source = load_results(tmp_path / "source")
    chosen = rerun.selected(source, ["DoReMi"], "Pick", None, 0)
    assert chosen and all(e["variant"] == "DoReMi" and e["setting"].startswith("Pick") for e in chosen)
    after = [{**e["result"], "success": not e["result"]["success"]} for e in chosen]  # every outcome flipped
    args = argparse.Namespace(
        results=str(tmp_path / "source"), variant="DoReMi", setting="Pick", object=None, out=tmp_path / "again"
    )
    rerun.write_rerun(source, chosen, after, args, wall_s=1.5)

    again = load_results(tmp_path / "again")
    assert (tmp_path / "again" / "table.md").exists()
    assert again["rerun"]["episodes"] == len(chosen) and again["rerun"]["source"] == str(tmp_path / "source")
    assert len(again["episodes"]) == len(source["episodes"])
    flipped = 0
    for old, new in zip(source["episodes"], again["episodes"], strict=True):
        rerun_one = old["variant"] == "DoReMi" and old["setting"].startswith("Pick")
        assert new["result"]["success"] == (not old["result"]["success"] if rerun_one else old["result"]["success"])
        flipped += rerun_one
    assert flipped == len(chosen)
    cells = {(c["setting"], c["level"], c["variant"]): c["success_pct"]["mean"] for c in source["cells"]}
    for c in again["cells"]:
        before = cells[(c["setting"], c["level"], c["variant"])]
        if c["variant"] == "DoReMi" and c["setting"].startswith("Pick"):
            assert c["success_pct"]["mean"] == 100 - before
        else:
            assert c["success_pct"]["mean"] == before


def merge_module():
    spec = importlib.util.spec_from_file_location("merge_reruns", SCRIPT.parent / "merge_reruns.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_reruns_made_side_by_side_merge_into_one_run(tmp_path) -> None:
    rerun, merging = rerun_module(), merge_module()
    run_suites("table1", tmp_path / "source", SweepOptions(seeds=1, episodes=4, runner=TOY, max_levels=2, quiet=True))
    source = load_results(tmp_path / "source")
    for variant in ("DoReMi", "IM"):  # two reruns of one source, as two cores would make them
        chosen = rerun.selected(source, [variant], "Pick", None, 0)
        after = [{**e["result"], "success": not e["result"]["success"]} for e in chosen]
        args = argparse.Namespace(
            results=str(tmp_path / "source"), variant=variant, setting="Pick", object=None, out=tmp_path / variant
        )
        rerun.write_rerun(source, chosen, after, args, wall_s=2.0)
    reruns = [(str(tmp_path / v), load_results(tmp_path / v)) for v in ("DoReMi", "IM")]
    records, meta = merging.merge(source, str(tmp_path / "source" / "results.json"), reruns)
    flipped = 0
    for old, new in zip(source["episodes"], records, strict=True):
        rerun_one = old["variant"] in ("DoReMi", "IM") and old["setting"].startswith("Pick")
        assert new.result["success"] == (not old["result"]["success"] if rerun_one else old["result"]["success"])
        flipped += rerun_one
    assert flipped == meta["rerun"]["episodes"] > 0 and meta["rerun"]["wall_s"] == 4.0
    assert [m["variants"] for m in meta["rerun"]["merged"]] == ["DoReMi", "IM"]
    with pytest.raises(ValueError, match="also reran"):
        merging.merge(source, str(tmp_path / "source"), reruns + reruns[:1])
    with pytest.raises(ValueError, match="not from"):
        merging.merge(load_results(tmp_path / "IM"), str(tmp_path / "IM"), reruns[:1])
