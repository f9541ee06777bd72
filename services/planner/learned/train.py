"""``doremi planner train``: a LoRA adapter of SmolLM2-135M-Instruct on the expert's decisions, on a CPU.

One torch thread (the machine is shared). The loss is on the answer tokens only (the step and its
constraint set, or the canonical goal of a grounding example). LoRA sits on a few attention and MLP
projections of the top layers, so the backward pass stops there; the samples are capped so a run
fits its budget. The adapter and ``training.json`` (the command, the dataset's checksum, the
samples, the loss curve, the time taken) are written to ``--out``.
"""

import json
import random
import sys
import time
from pathlib import Path

from services.planner.backends.hf.short_prompt import Pieces
from services.planner.learned import dataset

TARGET_MODULES = ("q_proj", "v_proj", "o_proj", "down_proj")


def pruned_layers(depth: int, keep: int) -> list[int]:
    """The first ``keep - 1`` decoder layers and the last one (all of them when ``keep >= depth``)."""
    return list(range(depth)) if keep >= depth else list(range(keep - 1)) + [depth - 1]


def answer_loss(model, ids, labels, mask):
    """Cross-entropy of the answer tokens, the vocabulary projected only where an answer token is next."""
    import torch

    causal = model.get_base_model()
    hidden = causal.model(input_ids=ids, attention_mask=mask).last_hidden_state[:, :-1]
    targets = labels[:, 1:]
    where = targets != -100
    logits = causal.lm_head(hidden[where])
    return torch.nn.functional.cross_entropy(logits.float(), targets[where])


def target_regex(first_layer: int, last_layer: int, modules: tuple[str, ...] = TARGET_MODULES) -> str:
    layers = "|".join(str(i) for i in range(first_layer, last_layer + 1))
    return rf".*layers\.({layers})\.(self_attn|mlp)\.({'|'.join(modules)})"


def examples(
    pieces: Pieces, folder: Path, split: str, max_plan: int, max_ground: int, seed: int, after_share: float = 0.5
) -> list[tuple]:
    """(prompt ids, answer ids) pairs: up to ``max_plan`` unique planning states, at most
    ``after_share`` of them right after a misalignment (the rest the others; 1.0: those after a
    misalignment first, then the others), and grounding examples; shuffled."""
    rng = random.Random(f"train-sample:{seed}")
    from schemas.planner import PlanRequest

    seen: dict[tuple, bool] = {}
    for row in dataset.load(folder, "plan", split):
        request = PlanRequest.model_validate(row["request"])
        prompt, answer = pieces.plan_example(request, row["step"], row["constraints"])
        key = (tuple(prompt), tuple(answer))
        seen[key] = seen.get(key, False) or row["after"] is not None
    after = [k for k, a in seen.items() if a]
    others = [k for k, a in seen.items() if not a]
    rng.shuffle(after)
    rng.shuffle(others)
    quota = max_plan - min(len(others), int(round(max_plan * (1 - after_share))))
    plans = (after[:quota] + others)[:max_plan]
    grounds = []
    for row in dataset.load(folder, "ground", split)[:max_ground]:
        grounds.append(tuple(map(tuple, pieces.grounding_example(row["instruction"], row["canonical"]))))
    out = [("plan", p, a) for p, a in plans] + [("ground", p, a) for p, a in grounds]
    rng.shuffle(out)
    return out


def batches(rows: list[tuple], size: int, pad_id: int):
    """Padded (ids, labels, mask) batches of rows of similar length (less padding); labels -100 on prompts."""
    import torch

    order = sorted(range(len(rows)), key=lambda i: len(rows[i][1]) + len(rows[i][2]))
    groups = [order[i : i + size] for i in range(0, len(order), size)]
    random.Random(len(rows)).shuffle(groups)
    for group in groups:
        seqs = [(list(rows[i][1]), list(rows[i][2])) for i in group]
        width = max(len(p) + len(a) for p, a in seqs)
        ids = torch.full((len(seqs), width), pad_id, dtype=torch.long)
        labels = torch.full((len(seqs), width), -100, dtype=torch.long)
        mask = torch.zeros((len(seqs), width), dtype=torch.long)
        for r, (p, a) in enumerate(seqs):
            n = len(p) + len(a)
            ids[r, :n] = torch.tensor(p + a)
            labels[r, len(p) : n] = torch.tensor(a)
            mask[r, :n] = 1
        yield ids, labels, mask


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
    rows = examples(pieces, args.data, "train", args.max_plan, args.max_ground, args.seed, args.after_share)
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
    schedule = torch.optim.lr_scheduler.LambdaLR(
        optimiser, lambda s: min(1.0, (s + 1) / 20) * max(0.05, 1 - s / max(1, total))
    )
    losses: list[float] = []
    start = time.perf_counter()
    bar = tqdm(total=total, desc="LoRA steps", unit="step", file=sys.stderr, mininterval=5)
    step = seen = 0
    for _ in range(args.epochs):
        for ids, labels, mask in batches(rows, args.batch, pad):
            if step >= total:
                break
            loss = answer_loss(model, ids, labels, mask)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(trainable, 1.0)
            optimiser.step()
            schedule.step()
            optimiser.zero_grad(set_to_none=True)
            losses.append(float(loss.detach()))
            step, seen = step + 1, seen + ids.shape[0]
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
        "samples": {"plan": sum(r[0] == "plan" for r in rows), "ground": sum(r[0] == "ground" for r in rows)},
        "layers": kept,
        "lora": {"rank": args.rank, "top_layers": args.top_layers, "modules": list(TARGET_MODULES)},
        "samples_seen": seen,
        "after_share": args.after_share,
        "epochs": args.epochs,
        "batch": args.batch,
        "lr": args.lr,
        "steps": step,
        "threads": args.threads,
        "train_seconds": round(elapsed, 1),
        "loss_first_20": round(sum(losses[:20]) / max(1, len(losses[:20])), 4),
        "loss_last_20": round(sum(losses[-20:]) / max(1, len(losses[-20:])), 4),
    }
    if not args.dry_run:
        args.out.mkdir(parents=True, exist_ok=True)
        model.save_pretrained(args.out)
        (args.out / "training.json").write_text(json.dumps(record, indent=2) + "\n")
    return record
