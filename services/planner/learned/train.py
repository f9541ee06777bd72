"""``doremi planner train``: a LoRA adapter of SmolLM2-135M-Instruct on the expert's decisions, on a CPU.

One torch thread (the machine is shared). The loss is on the answer tokens only (the step and its
constraint set, or the canonical goal of a grounding example). LoRA sits on a few attention and MLP
projections of the top layers, so the backward pass stops there. An episode's states are packed
in one row (its history runs once, each state branches off it: ``pack_episode``). The learning
rate warms up, then decays linearly to the end of the epochs or of ``--budget-min``, whichever
comes first, so a run cut by its budget still ends on a small rate. The adapter and
``training.json`` (the command, the dataset's checksum, the
samples, the loss curve, the time taken) are written to ``--out``.
"""

import json
import random
import sys
import time
from pathlib import Path

from services.planner.backends.hf.names import Names
from services.planner.backends.hf.short_prompt import Pieces, state_line
from services.planner.learned import dataset

TARGET_MODULES = ("q_proj", "v_proj", "o_proj", "down_proj")


def pruned_layers(depth: int, keep: int) -> list[int]:
    """The first ``keep - 1`` decoder layers and the last one (all of them when ``keep >= depth``)."""
    return list(range(depth)) if keep >= depth else list(range(keep - 1)) + [depth - 1]


def answer_loss(model, ids, labels, segments):
    """Cross-entropy of the answer tokens of packed rows (``masks``), the vocabulary projected only
    where an answer token is next (an answer token's predecessor is always in its own branch)."""
    import torch

    causal = model.get_base_model() if hasattr(model, "get_base_model") else model
    allowed, positions = masks(segments, ids.device)
    hidden = causal.model(input_ids=ids, attention_mask=allowed, position_ids=positions).last_hidden_state[:, :-1]
    targets = labels[:, 1:]
    where = targets != -100
    logits = causal.lm_head(hidden[where])
    return torch.nn.functional.cross_entropy(logits.float(), targets[where])


def target_regex(first_layer: int, last_layer: int, modules: tuple[str, ...] = TARGET_MODULES) -> str:
    layers = "|".join(str(i) for i in range(first_layer, last_layer + 1))
    return rf".*layers\.({layers})\.(self_attn|mlp)\.({'|'.join(modules)})"


Packed = tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]
"""One training row: token ids, each token's segment (0: the episode's task line and history,
k: the k-th state line and its answer, -1: padding) and its label (-100: no loss)."""


def pack_episode(pieces: Pieces, requests: list, answers: list[list[int]]) -> Packed:
    """An episode's states in one row: the history runs once, each state line and answer branches off
    the history as it stood then (``masks`` keeps a branch out of the later tokens' sight), so the
    row costs the episode's tokens instead of the sum of every state's prompt."""
    ids: list[int] = []
    segments: list[int] = []
    labels: list[int] = []
    done = 0
    for number, (request, answer) in enumerate(zip(requests, answers), start=1):
        history = pieces.history(request)
        if history[:done] != ids_of_trunk(ids, segments):
            raise ValueError("the states of an episode must extend one history")
        grown = history[done:]
        ids += grown
        segments += [0] * len(grown)
        labels += [-100] * len(grown)
        done = len(history)
        state = list(pieces.ids(state_line(request)))
        ids += state + answer
        segments += [number] * (len(state) + len(answer))
        labels += [-100] * len(state) + answer
    return tuple(ids), tuple(segments), tuple(labels)


def pack_rows(pieces: Pieces, requests: list, answers: list[list[int]], max_tokens: int) -> list[tuple[int, Packed]]:
    """(states, packed row) of an episode split at state boundaries into rows of at most
    ``max_tokens`` (0: one row; a state whose own prompt and answer are longer has a row of its own); each row
    runs the history up to its first state once. Attention over a packed row costs its length
    squared: a 40-state prepare-food episode of 3,000 tokens took 100 to 170 s a step on one core
    where a batch of median rows (176 tokens) takes 2 s."""
    lengths = [(len(pieces.history(r)), len(pieces.ids(state_line(r))) + len(a)) for r, a in zip(requests, answers)]
    rows, first, branches = [], 0, 0
    for i, (history, branch) in enumerate(lengths):
        if max_tokens and i > first and history + branches + branch > max_tokens:
            rows.append((i - first, pack_episode(pieces, requests[first:i], answers[first:i])))
            first, branches = i, 0
        branches += branch
    rows.append((len(requests) - first, pack_episode(pieces, requests[first:], answers[first:])))
    return rows


def ids_of_trunk(ids: list[int], segments: list[int]) -> list[int]:
    return [token for token, segment in zip(ids, segments) if segment == 0]


def examples(
    pieces: Pieces,
    folder: Path,
    split: str,
    max_plan: int,
    max_ground: int,
    seed: int,
    renumber: float = 0.0,
    renumber_ground: float = 0.0,
    only: str | None = None,
    max_row_tokens: int = 0,
) -> list[tuple]:
    """("plan", states, packed row, episode) rows of whole episodes, drawn at random until ``max_plan`` states
    (0: every episode), an episode longer than ``max_row_tokens`` split into several rows
    (``pack_rows``; 0: one row an episode), and ("ground", 1, packed example, "ground:<row>") rows
    of up to ``max_ground`` grounding examples (one segment: the instruction, then the canonical
    goal as the answer); shuffled.
    A share ``renumber`` of the episodes (``renumber_ground`` of the grounding examples) reads its
    slots numbered at random instead of by mention (``Names.renumbered``), the same draw for every
    state of an episode. ``only`` ("plan" or "ground") keeps one kind of row (a grounding adapter
    is trained on grounding examples alone)."""
    from schemas.planner import PlanRequest

    rng = random.Random(f"train-sample:{seed}")
    renumbering = random.Random(f"train-renumber:{seed}")

    def numbered(names: Names, share: float) -> Names:
        return names.renumbered(renumbering) if share and renumbering.random() < share else names

    episodes: dict[str, list[dict]] = {}
    for row in dataset.load(folder, "plan", split):
        episodes.setdefault(row["episode"], []).append(row)
    names = sorted(episodes)
    rng.shuffle(names)
    out: list[tuple] = []
    states = 0
    for name in names if only != "ground" else []:
        if max_plan and states >= max_plan:
            break
        rows = episodes[name]
        requests = [PlanRequest.model_validate(r["request"]) for r in rows]
        slots = numbered(Names.of_request(requests[0]), renumber)  # one episode, one instruction and one set of skills
        requests = [slots.hide_request(r) for r in requests]
        answers = [pieces.answer(slots.hide(r["step"]), [slots.hide(c) for c in r["constraints"]]) for r in rows]
        out += [("plan", n, packed, name) for n, packed in pack_rows(pieces, requests, answers, max_row_tokens)]
        states += len(rows)
    for number, row in enumerate(dataset.load(folder, "ground", split)[:max_ground] if only != "plan" else []):
        slots = numbered(Names.of_candidates(row["instruction"], row["candidates"]), renumber_ground)
        prompt, answer = pieces.grounding_example(slots.hide(row["instruction"]), slots.hide(row["canonical"]))
        packed = (tuple(prompt + answer), (1,) * (len(prompt) + len(answer)), (-100,) * len(prompt) + tuple(answer))
        out.append(("ground", 1, packed, f"ground:{number}"))
    rng.shuffle(out)
    return out


def masks(segments, device=None):
    """(attention mask [B, 1, L, L], position ids [B, L]) of packed rows: a history token sees the
    history before it; a state or answer token sees the history before its branch and its branch
    up to itself; padding sees itself. Positions count what a token sees of the history and its branch,
    exactly as the planner's calls number them."""
    import torch

    seg = torch.as_tensor(segments, device=device)
    length = seg.shape[1]
    causal = torch.ones(length, length, dtype=torch.bool, device=device).tril()
    same = seg[:, :, None] == seg[:, None, :]
    history = (seg == 0)[:, None, :]
    allowed = causal & (history | same) & (seg >= 0)[:, None, :]
    allowed |= torch.eye(length, dtype=torch.bool, device=device)
    positions = allowed.sum(-1) - 1
    return allowed[:, None], positions


def batches(rows: list[tuple], size: int, pad_id: int, seed: int = 0):
    """Padded (ids, labels, segments) batches of rows of similar length (less padding)."""
    import torch

    order = sorted(range(len(rows)), key=lambda i: len(rows[i][2][0]))
    groups = [order[i : i + size] for i in range(0, len(order), size)]
    random.Random(f"batches:{seed}:{len(rows)}").shuffle(groups)
    for group in groups:
        packed = [rows[i][2] for i in group]
        width = max(len(p[0]) for p in packed)
        ids = torch.full((len(packed), width), pad_id, dtype=torch.long)
        labels = torch.full((len(packed), width), -100, dtype=torch.long)
        segments = torch.full((len(packed), width), -1, dtype=torch.long)
        for r, (tokens, segs, labs) in enumerate(packed):
            ids[r, : len(tokens)] = torch.tensor(tokens)
            segments[r, : len(tokens)] = torch.tensor(segs)
            labels[r, : len(tokens)] = torch.tensor(labs)
        yield ids, labels, segments, sum(rows[i][1] for i in group)


def default_out(only: str | None) -> Path:
    """The committed adapter's folder: the grounding one for ``--only ground``, else the planning one."""
    from services.planner.backends.hf.loading import PACKAGED_ADAPTER, PACKAGED_GROUND_ADAPTER

    return PACKAGED_GROUND_ADAPTER if only == "ground" else PACKAGED_ADAPTER


def continued(model, folder: Path, kept: list[int]) -> tuple:
    """``model`` (pruned to ``kept``) with the adapter in ``folder``, trainable, and the adapter's
    LoRA record: a run that goes on from a trained adapter keeps its configuration (``--rank`` and
    ``--top-layers`` do not apply). The adapter must have been trained on the same layers."""
    from peft import PeftModel

    record = json.loads((folder / "training.json").read_text())
    if record["layers"] != kept:
        raise SystemExit(f"--from-adapter {folder} was trained on layers {record['layers']}, this run keeps {kept}")
    return PeftModel.from_pretrained(model, folder, is_trainable=True), record["lora"]


def train(args) -> dict:
    import torch
    from peft import LoraConfig, get_peft_model
    from tqdm import tqdm

    from services.planner.backends.hf.loading import keep_layers, load_model
    from services.planner.config import PlannerSettings

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    model, tokenizer, model_id = load_model(PlannerSettings(backend="hf", hf_model=args.model))
    depth = model.config.num_hidden_layers
    kept = pruned_layers(depth, args.layers)
    keep_layers(model, kept)
    pieces = Pieces(tokenizer)
    manifest = json.loads((args.data / "manifest.json").read_text())
    rows = examples(
        pieces,
        args.data,
        "train",
        args.max_plan,
        args.max_ground,
        args.seed,
        args.renumber,
        args.renumber_ground,
        args.only,
        args.max_row_tokens,
    )
    if args.from_adapter:
        model, lora = continued(model, args.from_adapter, kept)
    else:
        lora = {"rank": args.rank, "top_layers": args.top_layers, "modules": list(TARGET_MODULES)}
        layers = len(kept)
        config = LoraConfig(
            r=args.rank,
            lora_alpha=2 * args.rank,
            lora_dropout=0.0,
            target_modules=target_regex(layers - args.top_layers, layers - 1),
            task_type="CAUSAL_LM",
        )
        model = get_peft_model(model, config)
    model.train()
    trainable = [p for p in model.parameters() if p.requires_grad]
    optimiser = torch.optim.AdamW(trainable, lr=args.lr, weight_decay=0.0)
    pad = tokenizer.pad_token_id if tokenizer.pad_token_id is not None else tokenizer.eos_token_id
    total = args.epochs * ((len(rows) + args.batch - 1) // args.batch)
    if args.steps:
        total = min(total, args.steps)
    start = time.perf_counter()

    def progress(s: int) -> float:
        """How far the run is: by steps, or by the time budget when that runs out first."""
        spent = (time.perf_counter() - start) / (args.budget_min * 60) if args.budget_min else 0.0
        return max(s / max(1, total), spent)

    schedule = torch.optim.lr_scheduler.LambdaLR(
        optimiser, lambda s: min(1.0, (s + 1) / 20) * max(0.05, 1 - progress(s))
    )
    losses: list[float] = []
    bar = tqdm(total=total, desc="LoRA steps", unit="step", file=sys.stderr, mininterval=5)
    step = seen = 0
    for epoch in range(args.epochs):
        for ids, labels, segments, samples in batches(rows, args.batch, pad, seed=epoch):
            if step >= total:
                break
            loss = answer_loss(model, ids, labels, segments)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(trainable, 1.0)
            optimiser.step()
            schedule.step()
            optimiser.zero_grad(set_to_none=True)
            losses.append(float(loss.detach()))
            step, seen = step + 1, seen + samples
            bar.update(1)
            bar.set_postfix(loss=f"{sum(losses[-20:]) / len(losses[-20:]):.4f}")
            if args.budget_min and time.perf_counter() - start > args.budget_min * 60:
                break
        if args.budget_min and time.perf_counter() - start > args.budget_min * 60:
            break
    bar.close()
    elapsed = time.perf_counter() - start
    record = {
        "command": "doremi planner train "
        + " ".join(sys.argv[3:] if sys.argv[1:3] == ["planner", "train"] else sys.argv[1:]),
        "base_model": model_id,
        "dataset_sha256": manifest["sha256"],
        "data_files": {  # the files this run read: a run on one kind of example reads one
            name: manifest["files"][name]["sha256"]
            for name, kind in (("plan-train.jsonl", "plan"), ("ground-train.jsonl", "ground"))
            if args.only in (None, kind)
        },
        "samples": {
            "plan_episodes": len({r[3] for r in rows if r[0] == "plan"}),
            "plan_rows": sum(r[0] == "plan" for r in rows),
            "plan_states": sum(r[1] for r in rows if r[0] == "plan"),
            "ground": sum(r[0] == "ground" for r in rows),
        },
        "only": args.only,
        "layers": kept,
        "from_adapter": str(args.from_adapter) if args.from_adapter else None,
        "lora": lora,
        "samples_seen": seen,
        "epochs": args.epochs,
        "batch": args.batch,
        "max_row_tokens": args.max_row_tokens,
        "lr": args.lr,
        "renumber": {"plan": args.renumber, "ground": args.renumber_ground},
        "steps": step,
        "threads": args.threads,
        "train_seconds": round(elapsed, 1),
        "loss_first_20": round(sum(losses[:20]) / max(1, len(losses[:20])), 4),
        "loss_last_20": round(sum(losses[-20:]) / max(1, len(losses[-20:])), 4),
    }
    if not args.dry_run:
        out = args.out or default_out(args.only)
        out.mkdir(parents=True, exist_ok=True)
        model.save_pretrained(out)
        (out / "training.json").write_text(json.dumps(record, indent=2) + "\n")
    return record
