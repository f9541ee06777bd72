"""``doremi planner eval``: the fine-tuned planner against the expert on held-out data.

Each held-out episode's states are planned in order through the ``hf`` backend as it serves them
(the per-episode KV cache grows as the episode does), one CPU thread. Reported: step agreement,
constraint-set agreement (the same set of phrases), both also for the states right after a
misalignment; grounding accuracy on held-out phrasings with the probability the grounding gave,
per family and as ``POST /v1/ground`` answers (the model right and the paraphrase rules reading the
same goal: a goal read two ways is refused); latency percentiles of the planning and grounding calls.
"""

import statistics
import time
from collections import defaultdict
from pathlib import Path

from language.goals import GoalError, check_grounding
from language.scenes import scene_vocabulary
from schemas.planner import PlanRequest
from schemas.tasks import SCENE_OF_TASK
from services.planner.learned import dataset
from services.planner.paraphrase import ground_by_rules


def _percentile(samples: list[float], q: float) -> float:
    ordered = sorted(samples)
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))] if ordered else float("nan")


def _latency(samples: list[float]) -> dict:
    return {
        "p50_s": round(statistics.median(samples), 4) if samples else None,
        "p95_s": round(_percentile(samples, 0.95), 4) if samples else None,
        "max_s": round(max(samples), 4) if samples else None,
    }


def select_states(rows: list[dict], limit: int) -> list[dict]:
    """Whole episodes, taken from the families in turn, until ``limit`` states (0: every state)."""
    episodes: dict[str, list[dict]] = defaultdict(list)
    for row in rows:
        episodes[row["episode"]].append(row)
    by_family: dict[str, list[list[dict]]] = defaultdict(list)
    for name in sorted(episodes, key=lambda e: (e.split(":")[0], int(e.split(":")[1]))):
        by_family[name.split(":")[0]].append(episodes[name])
    out: list[dict] = []
    queues = [by_family[f] for f in dataset.FAMILIES]
    while any(queues) and (not limit or len(out) < limit):
        for queue in queues:
            if queue and (not limit or len(out) < limit):
                out += queue.pop(0)
    return out


def _agreement(hits: list[bool]) -> float | None:
    return round(sum(hits) / len(hits), 4) if hits else None


def read_by_rules(row: dict) -> str:
    """The canonical instruction the paraphrase rules read a grounding row's instruction as, in its
    task's scene and through the shared checks (``refused: <reason>`` when they refuse it)."""
    vocabulary = scene_vocabulary(SCENE_OF_TASK[row["family"]])
    try:
        return check_grounding(row["instruction"], ground_by_rules(row["instruction"], vocabulary), vocabulary)
    except GoalError as exc:
        return f"refused: {exc}"


def evaluate(args) -> dict:
    import torch

    from services.planner.backends.hf import HFPlanner
    from services.planner.config import PlannerSettings

    torch.set_num_threads(1)
    adapter = str(args.adapter) if args.adapter else "auto"
    planner = HFPlanner(PlannerSettings(backend="hf", hf_adapter=adapter, hf_ground_adapter=args.ground_adapter))
    states = select_states(dataset.load(args.data, "plan", args.split), args.limit_states)
    step_hits, set_hits, after_step, after_set, latency = [], [], [], [], []
    per_family: dict[str, list[bool]] = defaultdict(list)
    mistakes = []
    for row in states:
        request = PlanRequest.model_validate(row["request"])
        start = time.perf_counter()
        answer = planner._plan_sync(request)
        latency.append(time.perf_counter() - start)
        step_ok = answer.step == row["step"]
        set_ok = set(answer.constraints) == set(row["constraints"])
        step_hits.append(step_ok)
        set_hits.append(set_ok)
        per_family[row["family"]].append(step_ok and set_ok)
        if row["after"] is not None:
            after_step.append(step_ok)
            after_set.append(set_ok)
        if not (step_ok and set_ok) and len(mistakes) < 20:
            mistakes.append(
                {
                    "episode": row["episode"],
                    "history": len(request.history),
                    "expected": [row["step"], row["constraints"]],
                    "got": [answer.step, answer.constraints],
                }
            )
    grounding = dataset.load(args.data, "ground", args.split)
    if args.limit_grounding:
        grounding = grounding[: args.limit_grounding]
    ground_hits, served_hits, ground_latency, confidence = [], [], [], []
    ground_family: dict[str, list[bool]] = defaultdict(list)
    for row in grounding:
        start = time.perf_counter()
        goal, probability = planner.ground_instruction(row["instruction"], row["candidates"])
        ground_latency.append(time.perf_counter() - start)
        ground_hits.append(goal == row["canonical"])
        served_hits.append(ground_hits[-1] and read_by_rules(row) == goal)
        ground_family[row["family"]].append(ground_hits[-1])
        confidence.append(probability)
    return {
        "split": args.split,
        "model": planner.model_id,
        "grounding_model": planner.ground_model_id,
        "dataset_sha256": _manifest_sha(args.data),
        "states": len(states),
        "states_after_misalignment": len(after_step),
        "step_agreement": _agreement(step_hits),
        "constraint_set_agreement": _agreement(set_hits),
        "after_misalignment": {
            "step_agreement": _agreement(after_step),
            "constraint_set_agreement": _agreement(after_set),
        },
        "both_by_family": {f: _agreement(h) for f, h in sorted(per_family.items())},
        "planning_latency": _latency(latency),
        "grounding": {
            "instructions": len(grounding),
            "accuracy": _agreement(ground_hits),
            "by_family": {f: _agreement(h) for f, h in sorted(ground_family.items())},
            "served": _agreement(served_hits),
            "median_probability": round(statistics.median(confidence), 4) if confidence else None,
            "latency": _latency(ground_latency),
        },
        "mistakes": mistakes,
    }


def _manifest_sha(folder: Path) -> str | None:
    import json

    path = folder / "manifest.json"
    return json.loads(path.read_text())["sha256"] if path.is_file() else None


def summary(metrics: dict) -> str:
    lat, g = metrics["planning_latency"], metrics["grounding"]
    after = metrics["after_misalignment"]
    return "\n".join(
        [
            f"{metrics['model']} on {metrics['split']}: {metrics['states']} states "
            f"({metrics['states_after_misalignment']} right after a misalignment)",
            f"step agreement {metrics['step_agreement']:.2%}  constraint-set agreement "
            f"{metrics['constraint_set_agreement']:.2%}",
            f"after a misalignment: step {after['step_agreement']}  constraint set {after['constraint_set_agreement']}",
            f"grounding: {g['accuracy']} of {g['instructions']} phrasings (median p {g['median_probability']}); "
            f"served (the rules read the same) {g['served']}",
            f"planning latency p50 {lat['p50_s']} s  p95 {lat['p95_s']} s; grounding p50 {g['latency']['p50_s']} s",
        ]
    )
