"""The learned planner: its dataset, trie scoring, the per-episode KV cache, drafted decoding and a
trained adapter, on a tiny random causal LM built here (the real loading, LoRA and scoring code)."""

import collections
import itertools
import json

import pytest
import torch

from doremi.cli import build_parser
from language.goals import parse_goal
from schemas.planner import Feedback, HistoryEntry, PlanRequest
from services.planner.backends.hf.constrained import DecodeLimits, PhraseTrie, decode_constraints, decode_drafted
from services.planner.backends.hf.episodes import extend
from services.planner.backends.hf.names import Names
from services.planner.backends.hf.scoring import score_without_cache
from services.planner.backends.hf.short_prompt import Pieces
from services.planner.backends.hf.trie import TokenTrie, greedy, score_trie
from services.planner.config import PlannerSettings
from services.planner.grounding import phrase_conflicts
from services.planner.learned import dataset, phrasings
from services.planner.tasks import vocabulary
from tests.planner.tiny_lm import build_tiny_lm

SMALL = dataset.Sizes(episodes={"train": 3, "val": 2, "test": 3}, grounding={"train": 20, "val": 5, "test": 10})


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    from services.planner.backends.hf.loading import load_model

    folder = build_tiny_lm(tmp_path_factory.mktemp("tiny-lm"))
    model, tokenizer, _ = load_model(PlannerSettings(backend="hf", hf_model=str(folder)))
    return folder, model, tokenizer


@pytest.fixture(scope="module")
def small_data(tmp_path_factory):
    folder = tmp_path_factory.mktemp("data")
    return folder, dataset.build(folder, SMALL)


def test_the_dataset_is_the_same_bytes_every_time(small_data, tmp_path):
    _, manifest = small_data
    assert dataset.build(tmp_path, SMALL) == manifest
    assert len(manifest["sha256"]) == 64


def _held_out(blocks: list[str], boxes: list[str], others: list) -> set:
    return {f"{c} block" for c in blocks} | {f"{c} box" for c in boxes} | set(others)


def _named(row) -> set:
    task = parse_goal(row["request"]["instruction"])
    return set(task.objects) | {task.distance_m}


def test_the_dataset_covers_every_family_and_misalignment_and_holds_out_test_objects_and_phrasings(small_data):
    folder, _ = small_data
    train = dataset.load(folder, "plan", "train")
    val = dataset.load(folder, "plan", "val")
    test = dataset.load(folder, "plan", "test")
    assert {r["family"] for r in train} == set(dataset.FAMILIES)
    kinds = {r["after"] for r in train + test}
    assert {"violation", "detector", "refused", "failed_check"} <= kinds
    test_only = _held_out(
        dataset.HELD_OUT_BLOCKS, dataset.HELD_OUT_BOXES, dataset.HELD_OUT_FOODS + dataset.HELD_OUT_DISTANCES
    )
    val_only = _held_out(dataset.VAL_BLOCKS, dataset.VAL_BOXES, dataset.VAL_FOODS)
    assert all(_named(row) & test_only for row in test)
    assert all(_named(row) & val_only for row in val if row["family"] != "obstacle_avoidance")
    assert not any(_named(row) & (test_only | val_only) for row in train)
    assert not any(_named(row) & val_only for row in test)
    assert not any(_named(row) & test_only for row in val)
    train_texts = {r["instruction"] for r in dataset.load(folder, "ground", "train")}
    for row in dataset.load(folder, "ground", "test"):
        assert row["instruction"] not in train_texts
        assert row["canonical"] in row["candidates"]


def test_training_names_far_more_objects_than_the_scenes_hold(small_data):
    """Copying a name, not memorising a palette: the train split names many colours and foods."""
    folder, _ = small_data
    train = dataset.load(folder, "plan", "train") + [
        {"request": {"instruction": r["canonical"]}} for r in dataset.load(folder, "ground", "train")
    ]
    named = set().union(*map(_named, train))
    blocks = {o for o in named if isinstance(o, str) and o.endswith(" block")}
    assert len(blocks) > 2 * len(dataset.BLOCKS)


def test_goals_and_candidates_take_as_many_objects_as_a_task_does(small_data):
    from language.goals import OBJECT_COUNTS

    folder, _ = small_data
    for split in dataset.SPLITS:
        for row in dataset.load(folder, "ground", split):
            for text in [row["canonical"], *row["candidates"]]:
                task = parse_goal(text)
                low, high = OBJECT_COUNTS.get(task.family, (0, 0))
                assert low <= len(task.objects) <= high, text
    blocks = [f"{c} block" for c in ["red", "green", "blue", "yellow", "pink"]]
    stacks = [g for g in phrasings.candidate_goals({"blocks": blocks}, []) if g[0] == "stack_in_order"]
    assert {len(g[1]) for g in stacks} == {2, 3, 4}
    rng = __import__("random").Random(0)
    assert {len(dataset.draw_goal("stack_in_order", "train", rng)[1]) for _ in range(300)} == {2, 3, 4}


def test_the_state_line_shows_each_tower_bottom_first():
    from services.planner.backends.hf.short_prompt import state_line

    history = [
        HistoryEntry(step="Pick the orange block"),
        HistoryEntry(step="Place the orange block on the yellow block"),
        HistoryEntry(step="Pick the green block"),
        HistoryEntry(step="Place the green block on the orange block"),
        HistoryEntry(step="Pick the red block"),
        HistoryEntry(step="Place the red block in the fixture"),
    ]
    instruction = "Stack blocks in the order of yellow, orange, and green"
    skills, constraints = vocabulary(parse_goal(instruction))
    request = PlanRequest(
        instruction=instruction,
        scene="tabletop",
        admissible_skills=skills,
        admissible_constraints=constraints,
        history=history,
    )
    line = state_line(request)
    assert "tower yellow block, orange block, green block;" in line
    assert "red block in fixture" in line and "on orange block" not in line


def test_canonical_goals_are_the_sims_instructions():
    from services.sim.tasks.room import finish_instruction, food_instruction, move_box_instruction
    from services.sim.tasks.tabletop import pick_place_instruction, stack_instruction

    assert phrasings.canonical(("stack_in_order", ("blue block", "red block"), None)) == stack_instruction(
        ["blue", "red"]
    )
    assert phrasings.canonical(("stack_in_order", ("a block", "b block", "c block"), None)) == stack_instruction(
        ["a", "b", "c"]
    )
    assert phrasings.canonical(("pick_place", ("red block",), None)) == pick_place_instruction("red")
    assert phrasings.canonical(("obstacle_avoidance", (), 12.0)) == finish_instruction(12.0)
    assert phrasings.canonical(("move_box", ("red box",), None)) == move_box_instruction("red")
    assert phrasings.canonical(("prepare_food", ("apple", "lemon", "pear"), None)) == food_instruction(
        ["apple", "lemon", "pear"]
    )


def _candidates(tokenizer, texts):
    return [tokenizer(t, add_special_tokens=False)["input_ids"] for t in texts]


SKILLS = [" Pick the red block,", " Pick the green block,", " Place the red block on the green block,", " Done."]


def test_trie_scores_equal_whole_sequence_scores(tiny):
    _, model, tokenizer = tiny
    prompt = tokenizer("Task: Stack blocks in the order of green and red. (1)", add_special_tokens=False)["input_ids"]
    candidates = _candidates(tokenizer, SKILLS)
    expected = score_without_cache(model, prompt, candidates, tokenizer.pad_token_id)
    got = score_trie(model, extend(model, None, prompt), TokenTrie(candidates), "vocab")
    assert got == pytest.approx(expected, abs=1e-4)


def test_trie_normalised_scores_equal_constrained_decoding_probabilities(tiny):
    _, model, tokenizer = tiny
    prompt = tokenizer("Task: Put the apple on the plate. (1)", add_special_tokens=False)["input_ids"]
    candidates = _candidates(tokenizer, SKILLS + [" Pick the red block, now,"])
    trie = TokenTrie(candidates)
    terminator = tokenizer(" [", add_special_tokens=False)["input_ids"][0]
    got = score_trie(model, extend(model, None, prompt), trie, "trie", terminator=terminator)
    with torch.no_grad():
        for cand, score in zip(candidates, got):
            total = 0.0
            for i in range(len(cand) + 1):
                prefix = cand[:i]
                children = sorted({c[i] for c in candidates if len(c) > i and c[:i] == prefix})
                ends = i > 0 and any(c == prefix for c in candidates)
                allowed = children + ([terminator] if ends and children else [])
                if i == len(cand) and not children:
                    break
                token = cand[i] if i < len(cand) else terminator
                if len(allowed) > 1:
                    logits = model(input_ids=torch.tensor([prompt + prefix])).logits[0, -1]
                    total += float(torch.log_softmax(logits[allowed], dim=-1)[allowed.index(token)])
            assert score == pytest.approx(total, abs=1e-4)
    assert sum(torch.tensor(got).exp()) == pytest.approx(1.0, abs=1e-4)


def test_greedy_trie_decoding_returns_the_most_probable_candidate_when_choices_are_independent(tiny):
    _, model, tokenizer = tiny
    prompt = extend(
        model, None, tokenizer("Instruction: stack red green\nGoal:", add_special_tokens=False)["input_ids"]
    )
    texts = [" Stack blocks in the order of red and green", " Pick the red block and place it in the fixture"]
    candidates = [ids + [tokenizer.eos_token_id] for ids in _candidates(tokenizer, texts)]
    index, probability = greedy(model, prompt, TokenTrie(candidates))
    scores = score_trie(model, prompt, TokenTrie(candidates), "trie")
    assert index == max(range(2), key=scores.__getitem__)
    assert probability == pytest.approx(float(torch.tensor(scores[index]).exp()), rel=1e-4)
    assert prompt.cache.get_seq_length() == prompt.length


def _phrase_trie(pieces, phrases):
    return PhraseTrie(phrases, [pieces.phrase(p) for p in phrases], phrase_conflicts(phrases))


@pytest.mark.parametrize(
    "draft_phrases", [[], ["The robot is holding red block"], ["The red block is on the blue block"]]
)
def test_drafted_decoding_equals_greedy_decoding_whatever_the_draft(tiny, draft_phrases):
    _, model, tokenizer = tiny
    pieces = Pieces(tokenizer)
    _, phrases = vocabulary(parse_goal("Stack blocks in the order of blue, red, and green"))
    trie = _phrase_trie(pieces, phrases)
    limits = DecodeLimits(3, 60)
    prompt_ids = list(pieces.ids("Task: Stack blocks in the order of blue, red, and green.\nState: hand empty\nNext:"))
    lead = pieces.step("Pick the red block") + list(pieces.open)
    reference = decode_constraints(
        model, extend(model, None, prompt_ids + lead), trie, list(pieces.separator), list(pieces.end), limits
    )
    draft = pieces.constraints(draft_phrases)[len(pieces.open) :]
    state = extend(model, None, prompt_ids)
    got, fed = decode_drafted(model, state, lead, trie, list(pieces.separator), list(pieces.end), limits, draft)
    assert got == reference
    assert fed >= len(lead)


def _episode(length: int) -> list[HistoryEntry]:
    steps = ["Pick the red block", "Place the red block on the blue block"]
    out = []
    for i in range(length):
        feedback = [Feedback(kind="violation", text="The robot is not holding red block")] if i % 5 == 3 else []
        out.append(HistoryEntry(step=steps[i % 2], feedback=feedback))
    return out


def _request(history, instruction: str = "Stack blocks in the order of blue, red, and green") -> PlanRequest:
    skills, constraints = vocabulary(parse_goal(instruction))
    return PlanRequest(
        instruction=instruction,
        scene="tabletop",
        admissible_skills=skills,
        admissible_constraints=constraints,
        history=history,
    )


def test_each_call_runs_only_the_newest_history_entry_and_answers_as_without_the_cache(tiny):
    from services.planner.backends.hf.learned import LearnedPlanning

    _, model, tokenizer = tiny
    cached = LearnedPlanning(model, tokenizer, 4, 96)
    history = _episode(20)
    per_call = []
    for n in range(len(history) + 1):
        request = _request(history[:n])
        answer = cached.plan(request)
        fresh = LearnedPlanning(model, tokenizer, 4, 96).plan(request)
        assert answer[:2] == fresh[:2]
        assert [s for s, _ in answer[2]] == [s for s, _ in fresh[2]]
        assert [lp for _, lp in answer[2]] == pytest.approx([lp for _, lp in fresh[2]], abs=1e-3)
        tokens = cached.last

        def read(r: PlanRequest) -> int:  # the history's tokens as the model reads them, names behind slots
            return len(cached.pieces.history(Names.of_request(r).hide_request(r)))

        newest = read(request) - read(_request(history[: n - 1])) if n else None
        assert tokens.history == (newest if n else read(request))
        per_call.append(tokens.total - tokens.history)
    # Work beside the newest entry does not grow with the history (the state line varies a little).
    assert max(per_call[10:]) <= max(per_call[:10]) + 8
    assert len(cached.episodes) == 1


def _train(data, out, model, *extra: str) -> dict:
    """A few steps of ``doremi planner train`` on the tiny model; its training.json."""
    args = build_parser().parse_args(
        ["planner", "train", "--data", str(data), "--out", str(out), "--model", str(model), "--batch", "4"]
        + ["--max-plan", "12", "--max-ground", "8", "--top-layers", "1", "--layers", "2", *extra]
    )
    assert args.func(args) == 0
    return json.loads((out / "training.json").read_text())


def test_a_trained_adapter_plans_and_grounds_through_the_backend(tiny, small_data, tmp_path):
    from services.planner.backends.hf import HFPlanner

    folder, _, _ = tiny
    data, manifest = small_data
    record = _train(data, tmp_path, folder, "--steps", "3")
    assert record["dataset_sha256"] == manifest["sha256"] and record["steps"] == 3
    assert (tmp_path / "adapter_model.safetensors").is_file()
    planner = HFPlanner(PlannerSettings(backend="hf", hf_model=str(folder), hf_adapter=str(tmp_path)))
    assert planner.fine_tuned and planner.model_id.endswith(tmp_path.name)
    request = _request(_episode(3))
    step, constraints, scores = planner.learned.plan(request)
    assert step in request.admissible_skills + ["Done"]
    assert set(constraints) <= set(request.admissible_constraints)
    candidates = ["Stack blocks in the order of blue and red", "Pick the red block and place it in the fixture"]
    goal, probability = planner.ground_instruction("put red in the fixture please", candidates)
    assert goal in candidates and 0.0 < probability <= 1.0


def test_a_run_goes_on_from_an_adapter_trained_on_the_same_layers_only(tiny, small_data, tmp_path):
    from safetensors.torch import load_file

    folder, _, _ = tiny
    data, _ = small_data
    first, more = tmp_path / "first", tmp_path / "more"
    _train(data, first, folder, "--steps", "2")
    record = _train(data, more, folder, "--steps", "2", "--lr", "1e-2", "--from-adapter", str(first))
    assert record["from_adapter"] == str(first) and record["steps"] == 2
    before, after = load_file(first / "adapter_model.safetensors"), load_file(more / "adapter_model.safetensors")
    assert before.keys() == after.keys() and any(not torch.equal(before[k], after[k]) for k in before)
    with pytest.raises(SystemExit, match="trained on layers"):
        _train(data, tmp_path / "other", folder, "--steps", "1", "--layers", "1", "--from-adapter", str(first))


def test_a_grounding_adapter_trains_on_grounding_alone_and_grounds_while_the_planning_adapter_plans(
    tiny, small_data, tmp_path
):
    from services.planner.backends.hf import HFPlanner

    folder, _, _ = tiny
    data, _ = small_data
    plan, ground = tmp_path / "plan", tmp_path / "ground"
    _train(data, plan, folder, "--steps", "2")
    record = _train(data, ground, folder, "--steps", "2", "--lr", "1e-2", "--only", "ground")
    assert record["only"] == "ground" and record["samples"]["plan_episodes"] == 0 and record["samples"]["ground"] == 8
    manifest = json.loads((data / "manifest.json").read_text())
    assert record["data_files"] == {"ground-train.jsonl": manifest["files"]["ground-train.jsonl"]["sha256"]}
    settings = PlannerSettings(backend="hf", hf_model=str(folder), hf_adapter=str(plan))
    alone = HFPlanner(settings)
    both = HFPlanner(settings.model_copy(update={"hf_ground_adapter": str(ground)}))
    assert alone.learned.ground_model is alone.model and both.learned.ground_model is not both.model
    assert both.ground_model_id.endswith("+ground") and both.model_id.endswith("+plan")
    # the token embeddings (and the head tied to them) are held once; the decoder layers differ
    assert both.model.get_input_embeddings().weight is both.learned.ground_model.get_input_embeddings().weight
    planning = dict(both.model.named_parameters())
    grounding = dict(both.learned.ground_model.named_parameters())
    assert planning.keys() == grounding.keys()
    assert any(not torch.equal(planning[k], grounding[k]) for k in planning)
    # planning is the planning adapter's alone, whatever grounds
    assert all(torch.equal(p, dict(alone.model.named_parameters())[k]) for k, p in planning.items())
    candidates = ["Stack blocks in the order of blue and red", "Pick the red block and place it in the fixture"]
    instruction = "put red in the fixture please"
    prompt = both.learned.pieces.ids(f"Instruction: {instruction}\nGoal:")
    with torch.no_grad():
        by_ground = both.learned.ground_model(input_ids=torch.tensor([prompt])).logits
        by_plan = both.model(input_ids=torch.tensor([prompt])).logits
    assert not torch.allclose(by_ground, by_plan)
    goal, probability = both.ground_instruction(instruction, candidates)
    assert goal in candidates and 0.0 < probability <= 1.0


def test_a_grounding_adapter_on_other_layers_or_without_an_adapter_is_refused_naming_the_setting(
    tiny, small_data, tmp_path
):
    from services.planner.backends.hf import HFPlanner
    from services.planner.backends.hf.loading import ModelLoadError

    folder, _, _ = tiny
    data, _ = small_data
    _train(data, tmp_path / "plan", folder, "--steps", "1")
    _train(data, tmp_path / "ground", folder, "--steps", "1", "--only", "ground", "--layers", "1")
    settings = PlannerSettings(backend="hf", hf_model=str(folder), hf_adapter=str(tmp_path / "plan"))
    with pytest.raises(ModelLoadError, match="hf_ground_adapter .* trained on layers"):
        HFPlanner(settings.model_copy(update={"hf_ground_adapter": str(tmp_path / "ground")}))
    with pytest.raises(ModelLoadError, match="hf_ground_adapter .* holds no adapter_config.json"):
        HFPlanner(settings.model_copy(update={"hf_ground_adapter": str(tmp_path)}))


def test_an_adapter_folder_without_an_adapter_is_refused_at_start_naming_the_setting(tiny, tmp_path):
    from services.planner.backends.hf import HFPlanner
    from services.planner.backends.hf.loading import ModelLoadError

    folder, _, _ = tiny
    with pytest.raises(ModelLoadError, match="hf_adapter"):
        HFPlanner(PlannerSettings(backend="hf", hf_model=str(folder), hf_adapter=str(tmp_path)))


def test_auto_uses_the_committed_adapter_only_on_the_model_it_was_trained_on(tiny):
    from services.planner.backends.hf.loading import adapter_folder

    folder, _, _ = tiny
    assert adapter_folder(PlannerSettings(backend="hf", hf_model=str(folder))) is None
    assert adapter_folder(PlannerSettings(backend="hf", hf_adapter="none")) is None


def test_a_packed_episode_has_the_loss_of_its_states_run_one_by_one(tiny, small_data):
    """The history runs once per episode in training; each state's answer must be scored exactly as
    if its prompt (the history as it stood, its state line) ran alone, as the planner runs it."""
    from services.planner.learned.train import answer_loss, batches, examples

    _, model, tokenizer = tiny
    data, _ = small_data
    pieces = Pieces(tokenizer)
    rows = [r for r in examples(pieces, data, "train", 0, 0, seed=0) if r[0] == "plan" and r[1] >= 3][:2]
    assert rows, "the small dataset has episodes of several states"
    states = dataset.load(data, "plan", "train")
    pad = tokenizer.pad_token_id
    with torch.no_grad():
        (ids, labels, segments, count), *_ = list(batches(rows, len(rows), pad))
        packed = float(answer_loss(model, ids, labels, segments))
        examples = set()  # each state once: two episodes may share states (same goal, same history so far)
        for row in states:
            request = PlanRequest.model_validate(row["request"])
            names = Names.of_request(request)
            prompt, answer = pieces.plan_example(
                names.hide_request(request), names.hide(row["step"]), [names.hide(c) for c in row["constraints"]]
            )
            examples.add((tuple(prompt), tuple(answer)))
        total, tokens = 0.0, 0
        for prompt, answer in examples:
            # a state counts once per packed row that holds it, as the packed loss counts it
            for _ in [r for r in rows if _contains(r[2], prompt, answer)]:
                logits = model(input_ids=torch.tensor([prompt + answer])).logits[0, len(prompt) - 1 : -1]
                total += float(torch.nn.functional.cross_entropy(logits.float(), torch.tensor(answer), reduction="sum"))
                tokens += len(answer)
    assert count == sum(r[1] for r in rows) and tokens == int((labels != -100).sum())
    assert packed == pytest.approx(total / tokens, rel=1e-4)


def test_a_long_episode_split_into_rows_keeps_every_state_and_its_loss(tiny, small_data):
    """``--max-row-tokens``: an episode longer than the cap is packed as several rows cut at state
    boundaries, each running the history up to its first state; every state is scored once, and
    exactly as in one row."""
    from services.planner.learned.train import answer_loss, batches, examples

    _, model, tokenizer = tiny
    data, _ = small_data
    pieces = Pieces(tokenizer)
    whole = examples(pieces, data, "train", 0, 0, seed=0, only="plan")
    longest = max((r for r in whole if r[1] >= 4), key=lambda r: len(r[2][0]))
    cap = len(longest[2][0]) // 2
    split = examples(pieces, data, "train", 0, 0, seed=0, only="plan", max_row_tokens=cap)
    parts = [r for r in split if r[3] == longest[3]]
    assert len(parts) >= 2 and sum(r[1] for r in parts) == longest[1]
    assert all(len(r[2][0]) <= cap or r[1] == 1 for r in parts)
    assert sum(r[1] for r in split) == sum(r[1] for r in whole)
    pad = tokenizer.pad_token_id
    with torch.no_grad():
        (ids, labels, segments, _), *_ = list(batches([longest], 1, pad))
        one_row = float(answer_loss(model, ids, labels, segments))
        (ids, labels_split, segments, count), *_ = list(batches(parts, len(parts), pad))
        rows = float(answer_loss(model, ids, labels_split, segments))
    assert count == longest[1] and int((labels_split != -100).sum()) == int((labels != -100).sum())
    assert rows == pytest.approx(one_row, rel=1e-4)


def _contains(packed, prompt, answer) -> bool:
    """Whether a packed row holds this state: its history before a branch, then the branch (state line and answer)."""
    ids, segments, _ = packed
    history = [t for t, s in zip(ids, segments) if s == 0]
    for branch in set(segments) - {0, -1}:
        first = segments.index(branch)
        body = [t for t, s in zip(ids, segments) if s == branch]
        before = [t for t, s in zip(ids[:first], segments[:first]) if s == 0]
        if before + body == list(prompt) + list(answer) and before == history[: len(before)]:
            return True
    return False


def test_the_committed_adapter_serves_the_layers_it_was_trained_on_and_plans_a_first_step():
    """SmolLM2 as packaged with ``hf_adapter=auto``: the kept layers are the training record's, and the
    first step of a task with seen objects is the expert's."""
    from services.planner.backends.hf import HFPlanner
    from services.planner.backends.hf.loading import PACKAGED_ADAPTER

    record = json.loads((PACKAGED_ADAPTER / "training.json").read_text())
    planner = HFPlanner(PlannerSettings(backend="hf"))
    assert planner.fine_tuned and planner.model.config.num_hidden_layers == len(record["layers"])
    instruction = "Pick the red block and place it in the fixture"
    skills, constraints = vocabulary(parse_goal(instruction))
    request = PlanRequest(
        instruction=instruction, scene="tabletop", admissible_skills=skills, admissible_constraints=constraints
    )
    step, active, _ = planner.learned.plan(request)
    assert (step, active) == ("Pick the red block", ["The robot is holding red block"])


@pytest.fixture(scope="module")
def committed():
    """SmolLM2 as packaged with the committed adapter (``hf_adapter=auto``), loaded once."""
    from services.planner.backends.hf import HFPlanner

    return HFPlanner(PlannerSettings(backend="hf"))


def _ground_request(instruction: str, task: str | None):
    from language.scenes import scene_vocabulary
    from schemas.planner import GroundRequest

    room = task in ("move_box", "prepare_food", "obstacle_avoidance")
    words = scene_vocabulary("room" if room else "tabletop")
    return GroundRequest(
        instruction=instruction, scene=words.scene, task=task, objects=list(words.objects), places=list(words.places)
    )


@pytest.mark.parametrize(
    ("instruction", "task", "canonical"),
    [
        ("Stack the blocks so that blue is at the bottom, then red, then green on top.", "stack_in_order",
         "Stack blocks in the order of blue, red, and green"),
        ("Could you place the yellow block into the fixture?", "pick_place",
         "Pick the yellow block and place it in the fixture"),
        ("Walk to the finish line 12 m ahead", "obstacle_avoidance",
         "Reach the finish line which is 12m in front of you"),
    ],
)  # fmt: skip
async def test_the_fine_tuned_model_grounds_and_the_rules_check_it(committed, instruction, task, canonical):
    answer = await committed.ground(_ground_request(instruction, task))
    assert (answer.grounded_by, answer.instruction) == ("model", canonical)


async def test_a_goal_the_model_and_the_rules_read_differently_is_refused_as_read_two_ways(committed, monkeypatch):
    from language.goals import GoalError

    wrong = "Stack blocks in the order of green, red, and blue"
    monkeypatch.setattr(committed, "ground_instruction", lambda instruction, candidates: (wrong, 0.9))
    with pytest.raises(GoalError, match="reads two ways"):
        await committed.ground(_ground_request("Stack blocks in the order of blue, red, and green", None))


async def test_what_the_rules_refuse_never_reaches_the_model(committed, monkeypatch):
    from language.goals import GoalError

    def unexpected(instruction, candidates):
        raise AssertionError("the model was asked to ground an instruction the rules refuse")

    monkeypatch.setattr(committed, "ground_instruction", unexpected)
    for instruction, task, reason in [
        ("Stack blocks in the order of violet, red, and green", "stack_in_order", "has no violet"),
        ("Put the red block and the green block on the blue block", "stack_in_order", "order is ambiguous"),
        ("Move the red box from place A to place B", "stack_in_order", "asks for move_box"),
    ]:
        with pytest.raises(GoalError, match=reason):
            await committed.ground(_ground_request(instruction, task))


def test_the_model_reads_inner_monologues_failed_checks_but_not_its_scene_descriptions_or_yes():
    """Training histories carry violations, detector reports and 'no' answers only; an Inner
    Monologue history reads the same once its scene descriptions and 'yes' answers are left out."""
    from services.planner.backends.hf.short_prompt import prompt_text

    def request(history):
        return _request(history, "Stack blocks in the order of brown, gray, and yellow")

    scene = Feedback(kind="scene", text="The brown block is on the table, The yellow block is on the table")
    im = [
        HistoryEntry(step="Pick the gray block", feedback=[Feedback(kind="success", text="yes"), scene]),
        HistoryEntry(step="Place the gray block on the brown block", feedback=[Feedback(kind="success", text="no")]),
    ]
    plain = [
        HistoryEntry(step="Pick the gray block"),
        HistoryEntry(step="Place the gray block on the brown block", feedback=[Feedback(kind="success", text="no")]),
    ]
    assert prompt_text(request(im)) == prompt_text(request(plain))
    assert "[S: no]" in prompt_text(request(im)) and "free yellow block" in prompt_text(request(im))


def test_a_block_an_inner_monologue_scene_reports_knocked_off_stands_free_on_the_state_line():
    """The history lines leave the scene out, the state line keeps what it reports: Table 1's
    2-3 cm place noise knocks the blue block off the green one while gray is placed on it."""
    from services.planner.backends.hf.short_prompt import prompt_text, state_line

    knocked_off = Feedback(
        kind="scene",
        text="The green block is on the table, The blue block is on the table, The gray block is on the table",
    )
    history = [
        HistoryEntry(step="Pick the blue block"),
        HistoryEntry(step="Place the blue block on the green block"),
        HistoryEntry(step="Pick the gray block"),
        HistoryEntry(step="Place the gray block on the blue block", feedback=[knocked_off]),
    ]
    request = _request(history, "Stack blocks in the order of green, blue, and gray")
    line = state_line(request)
    assert "tower" not in line and "on table" not in line
    assert all(f"free {c} block" in line for c in ("green", "blue", "gray"))
    assert "Scene" not in prompt_text(request) and "is on the table" not in prompt_text(request)


def _room_world(instruction: str, style: str, **rates):
    import random

    from services.planner.learned.world import Disturbances, World

    cut = rates.pop("cut", 0.0)
    return World(parse_goal(instruction), random.Random(0), Disturbances(**rates), style, cut)


def test_periodic_replanning_cuts_steps_off_as_plain_noes_and_describes_the_true_scene_after_each():
    """Table 2's periodic re-planning: a step cut off by the re-plan reads ``[Success: no]``, the
    scene after it says what holds (the pick happened or not), and no monitor reports anything."""
    world = _room_world("Move the red box from place A to place B", "periodic", cut=1.0)
    entries = [world.step(step, []) for step in ["Go to red box"] * 6 + ["Pick up red box"] * 6]
    assert all(feedback[-1].kind == "scene" for feedback in entries)
    said = [[(f.kind, f.text) for f in feedback[:-1]] for feedback in entries]
    # Cut off, or failed with the sim's reason (a pick out of reach).
    assert all(s == [("success", "no")] or (len(s) == 1 and s[0][1].startswith("no, ")) for s in said)
    assert said.count([("success", "no")]) >= 6
    scenes = [feedback[-1].text for feedback in entries]
    assert "The robot is near the red box" in " ".join(scenes)  # some go-tos arrived before the cut
    assert ("The robot is holding red box" in scenes[-1]) == (world.held == "red box")
    assert "The red box is on place A" in scenes[0]


def test_inner_monologue_answers_every_step_and_its_skills_run_open_loop():
    """As in the sim (an IM episode of Table 2's move box, drops 0.04: the box fell on the walk to
    place B, "Go to place B" was answered yes with the scene "near place B" and no "holding", the
    put then ran with nothing held and was answered a bare no): no monitor stops the walk, and no
    policy that reads a scene is told the sim's reason for an unmet precondition."""
    world = _room_world("Put the apple on the plate", "monologue", drop=1.0)
    assert [(f.kind, f.text) for f in world.step("Go to apple", [])][0] == ("success", "yes")
    assert [(f.kind, f.text) for f in world.step("Pick up apple", [])][0] == ("success", "yes")
    walked = world.step("Go to plate", ["The robot is holding apple"])
    assert [(f.kind, f.text) for f in walked[:-1]] == [("success", "yes")]
    assert "holding" not in walked[-1].text and "near the plate" in walked[-1].text
    put = world.step("Put apple on plate", [])
    assert [(f.kind, f.text) for f in put[:-1]] == [("success", "no")]
    assert world.support["apple"] == "floor" and world.held is None


def test_periodic_replanning_hears_of_a_drop_only_from_its_scene():
    world = _room_world("Put the apple on the plate", "periodic", drop=1.0)
    world.step("Go to apple", [])
    world.step("Pick up apple", [])
    walked = world.step("Go to plate", [])
    put = world.step("Put apple on plate", [])
    assert [f.kind for f in walked] == ["scene"] and [f.kind for f in put] == ["scene"]
    assert "holding" not in walked[-1].text and "near the plate" in walked[-1].text


def test_a_dropped_food_may_rest_beyond_the_arms_reach_until_the_robot_walks_to_it_and_the_expert_does():
    """Table 2, prepare food, DoReMi and Inner Monologue: a strawberry dropped on the walk to the
    plate (or pushed by a grasp that missed) lay near the robot but out of the arm's reach; "Pick up
    strawberry" was refused with the sim's reason, and the expert walks to it before picking it."""
    import asyncio
    import random

    from schemas.planner import HistoryEntry, PlanRequest
    from services.planner.backends.symbolic import SymbolicPlanner
    from services.planner.config import PlannerSettings
    from services.planner.learned.world import Disturbances, World
    from services.planner.tasks import vocabulary

    task = parse_goal("Put the strawberry on the plate")
    skills, constraints = vocabulary(task)
    expert = SymbolicPlanner(PlannerSettings(backend="symbolic"))
    outcomes = collections.Counter()
    for seed in range(40):
        world = World(task, random.Random(seed), Disturbances(), "doremi")
        world.step("Go to strawberry", [])
        world.step("Pick up strawberry", [])
        world.rates = Disturbances(drop=1.0)
        dropped = world.step("Go to plate", ["The robot is holding strawberry"])
        world.rates = Disturbances()
        picked = world.step("Pick up strawberry", ["The robot is holding strawberry"])
        assert [f.text for f in dropped] == ["The robot is not holding strawberry"]
        if not picked:
            outcomes["picked"] += 1
            assert world.held == "strawberry"
            continue
        outcomes["refused"] += 1
        assert [(f.kind, f.text) for f in picked] == [
            ("success", "no, the strawberry is out of the arm's reach from here")
        ]
        history = [
            HistoryEntry(step="Go to plate", constraints=[], feedback=dropped),
            HistoryEntry(step="Pick up strawberry", constraints=[], feedback=picked),
        ]
        request = PlanRequest(
            instruction="Put the strawberry on the plate",
            scene="room",
            admissible_skills=skills,
            admissible_constraints=constraints,
            history=history,
        )
        assert asyncio.run(expert.plan(request)).step == "Go to strawberry"
        world.step("Go to strawberry", [])
        assert world.step("Pick up strawberry", []) == [] and world.held == "strawberry"
    assert outcomes["refused"] >= 10 and outcomes["picked"] >= 10


def test_room_episodes_play_every_policys_feedback_and_a_plate_takes_up_to_five_foods():
    import random

    rng = random.Random(0)
    assert {len(dataset.draw_goal("prepare_food", "train", rng)[1]) for _ in range(300)} == {1, 2, 3, 4, 5}
    room = parse_goal("Put the apple on the plate")
    styles = {dataset._check_style(room, rng)[0] for _ in range(300)}
    assert styles == {"doremi", "success", "monologue", "periodic"}
    tabletop = parse_goal("Stack blocks in the order of blue, red, and green")
    assert {dataset._check_style(tabletop, rng)[0] for _ in range(300)} == {"doremi", "success", "monologue"}


def test_inner_monologue_on_the_tabletop_sees_every_block_and_a_misplaced_block_may_knock_the_one_below_off():
    """Table 1's Inner Monologue reads a success answer and the scene after every step; under 3 cm
    place noise a block landing askew on a stack can take the block under it down too, which only
    the scene shows (the sim's episode: gray knocked off green while cyan was placed on it)."""
    import random

    from services.planner.learned.world import Disturbances, World

    goal = parse_goal("Stack blocks in the order of green, gray, and cyan")
    outcomes = set()
    for seed in range(40):
        world = World(goal, random.Random(seed), Disturbances(), "monologue", others=("yellow block",))
        assert [(f.kind, f.text) for f in world.step("Pick the gray block", [])][0] == ("success", "yes")
        world.step("Place the gray block on the green block", [])
        world.rates = Disturbances(place_noise=1.0)
        world.step("Pick the cyan block", [])
        placed = world.step("Place the cyan block on the gray block", [])
        assert [(f.kind, f.text) for f in placed[:-1]] == [("success", "no")]
        scene = placed[-1].text
        assert "The cyan block is on the table" in scene and "The yellow block is on the table" in scene
        knocked = world.support["gray block"] == "table"
        assert ("The gray block is on the green block" in scene) != knocked
        outcomes.add(knocked)
        assert world.step("Place the cyan block on the gray block", [])[0].text == "no"  # nothing held: no reason told
    assert outcomes == {True, False}


def test_a_walk_cut_off_by_the_replan_may_stop_beside_an_object_outside_the_task_as_the_sims_scene_says():
    """Table 2's periodic episodes: "Go to plate [Success: no]" with the scene "near banana", a food
    of the room the task does not name; the training world's scenes name the room's other foods,
    boxes and distractors, drawn from the split's names (``dataset.surroundings``)."""
    import random

    world = _room_world("Put the apple on the plate", "periodic", cut=1.0)
    world.others = ("banana", "hammer")
    nears = {world.step("Go to plate", [])[-1].text for _ in range(60)}
    assert {"The robot is near the banana", "The robot is near the hammer"} <= nears
    rng = random.Random(0)
    goal = ("prepare_food", ("apple", "lemon"), None)
    others = dataset.surroundings(goal, "test", rng)
    foods = [o for o in others if o not in dataset.ROOM_DISTRACTORS]
    assert len(foods) == 4 and not set(foods) & {"apple", "lemon"}
    assert set(foods) <= set(dataset.FOODS + dataset.HELD_OUT_FOODS)
    stack = ("stack_in_order", ("red block", "blue block"), None)
    assert len(dataset.surroundings(stack, "train", rng)) in (1, 2)
    assert dataset.surroundings(("obstacle_avoidance", (), 10.0), "train", rng) == ()


def test_role_word_phrasings_name_each_role_once_in_every_order_and_no_opening_goes_with_one_order():
    """Where a block goes is said by its role word, in every order of mention, and the sentence's
    opening says nothing of the order (training only); the same sentences on every call."""
    colours = ["red", "green", "blue", "pink", "lime", "navy", "gold", "teal"]
    by_lead: dict[str, set] = collections.defaultdict(set)
    for bottom, middle, top in itertools.permutations(colours, 3):
        texts = [t() for t in phrasings._roles(bottom, middle, top)]
        assert texts == [t() for t in phrasings._roles(bottom, middle, top)]
        assert all(sum(t.count(c) for c in (bottom, middle, top)) == 3 for t in texts)
        for text in texts:
            order = tuple(
                sorted(
                    ("bottom", "middle", "top"),
                    key=lambda r: text.index({"bottom": bottom, "middle": middle, "top": top}[r]),
                )
            )
            by_lead[text.split(" ")[0]].add(order)
    assert len(by_lead) >= 8 and all(len(orders) == 6 for orders in by_lead.values())
    assert all("green" not in t() for t in phrasings._roles("red", "", "blue"))


def test_rare_state_families_have_several_times_the_training_episodes_and_val_and_test_one_size(
    small_data,
):
    folder, _ = small_data
    train = {"obstacle_avoidance": 18, "move_box": 9, "prepare_food": 6, "stack_in_order": 6}
    for split, sizes in (("train", train), ("val", {}), ("test", {})):
        firsts = [r for r in dataset.load(folder, "plan", split) if r["request"]["history"] == []]  # one an episode
        episodes = collections.Counter(r["family"] for r in firsts)
        expected = SMALL.episodes[split]
        assert episodes == {f: sizes.get(f, expected) for f in dataset.FAMILIES}, split


def test_renumbered_training_rows_keep_one_numbering_an_episode_and_differ_from_the_mention_order(tiny, small_data):
    """``--renumber 1``: every episode is drawn a numbering of its own, shared by all its states (a
    packed row must extend one history, ``pack_episode`` raises otherwise), so the rows differ from
    the rows numbered by mention while holding the same states and answers' count."""
    from services.planner.learned.train import examples

    _, _, tokenizer = tiny
    data, _ = small_data
    pieces = Pieces(tokenizer)
    by_mention = examples(pieces, data, "train", 0, 0, seed=0)
    renumbered = examples(pieces, data, "train", 0, 0, seed=0, renumber=1.0)
    assert sorted(r[1] for r in renumbered) == sorted(r[1] for r in by_mention)

    def plan_tokens(rows):
        return {r[2][0] for r in rows if r[0] == "plan"}

    assert plan_tokens(renumbered) != plan_tokens(by_mention)
    assert examples(pieces, data, "train", 0, 0, seed=0, renumber=0.0) == by_mention


def test_periodic_replanning_is_told_of_a_walk_an_obstacle_stopped():
    """A blocked walk did not run to its end (the sim stops the robot at the obstacle), so periodic
    re-planning hears of it as a failed step, as Inner Monologue does, and never walks on blind."""
    for style in ("periodic", "monologue"):
        world = _room_world("Reach the finish line which is 12m in front of you", style, obstacle=1.0)
        blocked = world.step("Go forward", [])
        assert [(f.kind, f.text) for f in blocked[:-1]] == [("success", "no")]
        assert not world.walked


def test_doremis_check_at_a_turns_end_can_find_a_turn_back_blocked_and_the_expert_turns_out_again():
    """The sim's step-end check asks the constraint written with a turn; the training world asks it
    too (DoReMi only, only when the turn carries it, only for a turn back towards the finish, once an
    episode), and the expert turns out again after it, as the rules did in Table 2's episode."""
    from services.planner.backends.symbolic.belief import replay
    from services.planner.backends.symbolic.decide import _obstacle_step

    asked = ["no obstacle in the front"]
    world = _room_world("Reach the finish line which is 12m in front of you", "doremi", obstacle=1.0)
    assert world.step("Turn right", [], asked) == []  # a turn away: nothing met
    world.heading = 2
    assert world.step("Turn left", [], []) == []  # a turn without the constraint: nothing is asked
    world.heading = 2
    checked = world.step("Turn left", [], asked)
    assert [(f.kind, f.text) for f in checked] == [("detector", "There is an obstacle in the front")]
    world.heading = 2
    assert world.step("Turn left", [], asked) == []  # once an episode: no turning to and fro
    blocked = [Feedback(kind="violation", text="There is an obstacle in the front")]
    steps = [("Go forward", blocked), ("Turn right", []), ("Go forward", blocked), ("Turn right", [])]
    steps += [("Go forward", []), ("Turn left", checked)]
    history = [HistoryEntry(step=step, feedback=feedback) for step, feedback in steps]
    assert _obstacle_step(replay(history)).direction == "right"  # back at +45 degrees and blocked: out again
    for style in ("monologue", "periodic"):
        other = _room_world("Reach the finish line which is 12m in front of you", style, obstacle=2.0)
        other.heading = 2
        assert [f.kind for f in other.step("Turn left", [], asked)] == (
            ["success", "scene"] if style == "monologue" else ["scene"]
        )


def test_planner_eval_reports_agreement_and_grounding_per_family_and_as_served(tiny, small_data, tmp_path, monkeypatch):
    """``doremi planner eval`` on a trained tiny adapter: every figure present and consistent, and
    the served grounding (the model right and the paraphrase rules reading the same goal) never
    above the model's own."""
    from services.planner.learned.evaluate import evaluate, read_by_rules

    folder, _, _ = tiny
    data, _ = small_data
    _train(data, tmp_path / "adapter", folder, "--steps", "2")
    monkeypatch.setenv("PLANNER_HF_MODEL", str(folder))
    args = build_parser().parse_args(
        ["planner", "eval", "--split", "test", "--data", str(data), "--adapter", str(tmp_path / "adapter")]
        + ["--limit-states", "6", "--json"]
    )
    metrics = evaluate(args)
    rows = dataset.load(data, "ground", "test")
    assert metrics["states"] >= 6 and metrics["grounding"]["instructions"] == len(rows)
    assert set(metrics["grounding"]["by_family"]) == {r["family"] for r in rows}
    assert 0.0 <= metrics["grounding"]["served"] <= metrics["grounding"]["accuracy"] <= 1.0
    assert all(0.0 <= a <= 1.0 for a in metrics["both_by_family"].values())
    # the rules read the held-out phrasings of the data (the service's check of every grounding)
    assert sum(read_by_rules(r) == r["canonical"] for r in rows) >= 0.9 * len(rows)


def test_periodic_replanning_cuts_turns_off_too_and_the_expert_walks_on_after_one():
    """The sim's 3 s re-plan ends a turn part of the way as it ends a walk. The training world cuts
    turns too, so the adapter sees "Turn right [Success: no]" with nothing in front and learns the
    expert's answer, to walk on (P5, never shown one, turned back and forth to the step limit)."""
    from services.planner.backends.symbolic.belief import replay
    from services.planner.backends.symbolic.decide import _obstacle_step

    world = _room_world("Reach the finish line which is 12m in front of you", "periodic", cut=1.0)
    turned = world.step("Turn right", [], ["no obstacle in the front"])
    assert [(f.kind, f.text) for f in turned[:-1]] == [("success", "no")] and turned[-1].kind == "scene"
    history = [HistoryEntry(step="Go forward", feedback=[Feedback(kind="success", text="no")])]
    history.append(HistoryEntry(step="Turn right", feedback=turned))
    assert _obstacle_step(replay(history)) == "forward"
