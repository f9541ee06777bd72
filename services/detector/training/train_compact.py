"""Train CompactNet on a labelled dataset (``doremi detector train``).

Each training example is one (frame, question, ground-truth answer) row; frames are decoded once
at the model's input size and kept in memory. Light photometric and shift augmentation; the
weights with the best validation balanced accuracy are kept.
"""

import logging
import random
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch

from services.detector.compact.config import GROUNDED_ARCHITECTURES, CompactConfig
from services.detector.compact.grounding import question_colours
from services.detector.compact.model import build_compact, load_compact, save_compact
from services.detector.compact.relation_net import warm_start as warm_start_from
from services.detector.compact.text import QuestionEncoder
from services.detector.dataset.format import LabelledRow, load_frames, read_split

log = logging.getLogger("doremi.detector.train")


@dataclass(frozen=True)
class TrainRecipe:
    epochs: int = 12
    frames_per_batch: int = 16  # each frame's stem runs once for all of its questions
    questions_per_step: int = 6  # of a frame's questions, this many (drawn anew each epoch) per step
    lr: float = 2e-3
    weight_decay: float = 1e-4
    shift_px: int = 4
    hue_p: float = 0.5  # of the frames, this many recoloured by a random hue rotation (augment)
    seed: int = 0
    threads: int = 2


@dataclass
class Prepared:
    images: torch.Tensor  # [frames, 3 · views, S, S] uint8
    frame_index: torch.Tensor  # [rows]
    text: torch.Tensor  # [rows, 3 × 384]
    colours: torch.Tensor  # [rows, 2]: lexicon colour of subject and object (compact/grounding.py)
    labels: torch.Tensor  # [rows] float
    weights: torch.Tensor  # [rows]: each (predicate kind, answer) cell weighs the same in the loss


def prepare(root: Path, rows: Sequence[LabelledRow], config: CompactConfig, encoder: QuestionEncoder) -> Prepared:
    frames = load_frames(root, rows, config.image_size, config.crop, config.views)
    keys = list(frames)
    position = {k: i for i, k in enumerate(keys)}
    images = torch.from_numpy(np.stack([frames[k] for k in keys])).permute(0, 3, 1, 2).contiguous()
    questions = sorted({r.question for r in rows})
    table = encoder(questions)
    qpos = {q: i for i, q in enumerate(questions)}
    return Prepared(
        images=images,
        frame_index=torch.tensor([position[r.frame] for r in rows]),
        text=table[torch.tensor([qpos[r.question] for r in rows])],
        colours=question_colours([r.question for r in rows], config.object_colours),
        labels=torch.tensor([float(r.answer_yes) for r in rows]),
        weights=cell_weights(rows),
    )


def split_rows(root: Path, split: str, more: Sequence[Path] = ()) -> list[LabelledRow]:
    """``root``'s ``split`` rows, then each ``more`` folder's, their frames named by absolute path
    (``root / frame`` then reads them where they are)."""
    rows = read_split(root, split)
    for folder in more:
        rows += [replace(r, frame=str((folder / r.frame).resolve())) for r in read_split(folder, split)]
    return rows


def predicate_kind(row: LabelledRow) -> str:
    """'on(red block, table)' → 'on-table': blocks are on the table most of the time, on another block seldom."""
    name, _, args = row.predicate.partition("(")
    last = args.rstrip(")").split(", ")[-1] if "," in args else ""
    return f"{name}-{last}" if last in ("table", "fixture") else name


def cell_weights(rows: Sequence[LabelledRow]) -> torch.Tensor:
    """Without this the question alone predicts most answers ('on the table?' is nearly always yes) and
    the model learns that prior instead of looking at the frame; every (kind, answer) cell gets equal weight."""
    cells = [(predicate_kind(r), r.answer_yes) for r in rows]
    counts = Counter(cells)
    w = torch.tensor([1.0 / counts[c] for c in cells])
    return w * (len(w) / w.sum())


def _rows_by_frame(frame_index: torch.Tensor, n_frames: int) -> list[torch.Tensor]:
    order = torch.argsort(frame_index, stable=True)
    counts = torch.bincount(frame_index, minlength=n_frames).tolist()
    return list(torch.split(order, counts))


def _some(rows: torch.Tensor, k: int, gen: torch.Generator) -> torch.Tensor:
    if len(rows) <= k:
        return rows
    return rows[torch.randperm(len(rows), generator=gen)[:k]]


def colour_maps(n: int, gen: torch.Generator, hue_p: float) -> torch.Tensor:
    """[n, 3, 4] random affine recolourings x → M x + t of RGB in [0, 1]: with probability ``hue_p`` a hue
    rotation by any angle (about the grey axis), always a saturation scale, a gain and an offset. A hue
    rotation turns the seen palette and table into colours no episode had; the prototypes follow the
    same map (ObjectNet.colour_prototypes), so what is learnt is "where the named colour is", whatever it is."""
    axis = torch.full((3,), 1.0 / 3**0.5)
    cross = torch.tensor([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    outer = torch.outer(axis, axis)
    theta = (torch.rand(n, generator=gen) * 2 - 1) * torch.pi
    theta = torch.where(torch.rand(n, generator=gen) < hue_p, theta, torch.zeros(n))
    cos, sin = theta.cos()[:, None, None], theta.sin()[:, None, None]
    rotation = cos * torch.eye(3) + sin * cross + (1 - cos) * outer
    saturation = 0.7 + 0.5 * torch.rand(n, 1, 1, generator=gen)
    grey = saturation * torch.eye(3) + (1 - saturation) * torch.full((3, 3), 1.0 / 3)
    gain = 1.0 + (torch.rand(n, 1, 1, generator=gen) - 0.5) * 0.5
    offset = (torch.rand(n, 1, 1, generator=gen) - 0.5) * 0.1
    return torch.cat([gain * rotation @ grey, offset.expand(n, 3, 1)], dim=2)


def augment(
    images: torch.Tensor, shift: int, gen: torch.Generator, hue_p: float = 0.5
) -> tuple[torch.Tensor, torch.Tensor]:
    """uint8 [n, 3·V, S, S] → (float [0, 1], randomly shifted by up to ``shift`` px and recoloured by
    :func:`colour_maps`, the same map for every view of a frame; the [n, 3, 4] maps)."""
    x = images.float().div_(255.0)
    n, c, s, _ = x.shape
    if shift:
        padded = torch.nn.functional.pad(x, (shift, shift, shift, shift), mode="replicate")
        dx, dy = torch.randint(0, 2 * shift + 1, (2,), generator=gen).tolist()
        x = padded[:, :, dy : dy + s, dx : dx + s]
    maps = colour_maps(n, gen, hue_p)
    views = x.reshape(n, c // 3, 3, s * s)
    recoloured = torch.einsum("nij,nvjp->nvip", maps[:, :, :3], views) + maps[:, None, :, 3:]
    return recoloured.reshape(n, c, s, s).clamp_(0.0, 1.0), maps


class Progress:
    """A progress line with the time left, about every 2 % of the steps (a training run is planned to fit)."""

    def __init__(self, total: int) -> None:
        self.total, self.done, self.start = total, 0, time.perf_counter()
        self.every = max(1, total // 50)

    def step(self, what: str) -> None:
        self.done += 1
        if self.done % self.every and self.done != self.total:
            return
        elapsed = time.perf_counter() - self.start
        left = elapsed / self.done * (self.total - self.done)
        log.info(
            "%s  step %d/%d (%d%%)  %.2f s/step  ETA %d min %02d s",
            what,
            self.done,
            self.total,
            100 * self.done // self.total,
            elapsed / self.done,
            left // 60,
            left % 60,
        )


@torch.inference_mode()
def predict(model: torch.nn.Module, data: Prepared, batch_size: int = 256) -> torch.Tensor:
    model.eval()
    out = []
    for i in range(0, len(data.labels), batch_size):
        idx = data.frame_index[i : i + batch_size]
        images = data.images[idx].float().div_(255.0)
        out.append(torch.sigmoid(model(images, data.text[i : i + batch_size], data.colours[i : i + batch_size])))
    return torch.cat(out) if out else torch.empty(0)


def balanced_accuracy(p_yes: torch.Tensor, labels: torch.Tensor) -> float:
    pred = p_yes >= 0.5
    pos, neg = labels > 0.5, labels <= 0.5
    tpr = (pred & pos).sum().item() / max(1, pos.sum().item())
    tnr = (~pred & neg).sum().item() / max(1, neg.sum().item())
    return 0.5 * (tpr + tnr)


def train(
    root: Path,
    out_dir: Path,
    config: CompactConfig | None = None,
    recipe: TrainRecipe = TrainRecipe(),
    encoder: QuestionEncoder | None = None,
    init: Path | None = None,
    warm_start: Path | None = None,
    more_data: Sequence[Path] = (),
    more_val: Sequence[Path] = (),
) -> dict:
    """Train on ``root``'s train split (and those of the ``more_data`` folders), select on ``root``'s val
    (and those of the ``more_val`` folders), save to ``out_dir``; returns the training record.

    ``init``: a saved compact model to continue from (its config replaces ``config``'s architecture
    and input settings, and its own training record is kept under ``init``). ``warm_start``: a saved
    ObjectNet to start a RelationNet from (``relation_net.warm_start``; its input settings win, the
    architecture, colour table and colour masks are ``config``'s, its record is kept under
    ``warm_start``). ``config`` defaults to ``CompactConfig()``."""
    config = config if config is not None else CompactConfig()
    torch.manual_seed(recipe.seed)
    random.seed(recipe.seed)
    torch.set_num_threads(recipe.threads)
    encoder = encoder or QuestionEncoder()
    start = time.perf_counter()
    if init is not None and warm_start is not None:
        raise ValueError("continue a model (init) or warm-start a new one (warm_start), not both")
    if init is not None:
        model = load_compact(init).train()
        config = replace(
            model.config, training={**config.training, "init": {"from": str(init), **model.config.training}}
        )
    elif warm_start is not None:
        source = load_compact(warm_start)
        if config.architecture != "relation" or source.config.architecture != "object":
            raise ValueError("warm_start starts a RelationNet ('relation') from an ObjectNet ('object')")
        config = replace(
            source.config,
            architecture=config.architecture,
            colour_table=config.colour_table,
            colour_masks=config.colour_masks,
            operating_point={},
            training={**config.training, "warm_start": {"from": str(warm_start), **source.config.training}},
        )
        model = build_compact(config).train()
        fresh = warm_start_from(model, source)
        log.info("warm start from %s: %d tensors new (%s)", warm_start, len(fresh), ", ".join(fresh))
    else:
        model = build_compact(config)
    train_rows = split_rows(root, "train", more_data)
    train_data = prepare(root, train_rows, config, encoder)
    val_data = prepare(root, split_rows(root, "val", more_val), config, encoder)
    if init is None and warm_start is None:  # a continued model keeps the standardisation it was trained under
        model.set_text_statistics(encoder(sorted({r.question for r in train_rows})))
    optimizer = torch.optim.AdamW(model.parameters(), lr=recipe.lr, weight_decay=recipe.weight_decay)
    steps_per_epoch = max(1, (len(train_data.images) + recipe.frames_per_batch - 1) // recipe.frames_per_batch)
    schedule = torch.optim.lr_scheduler.OneCycleLR(
        optimizer, max_lr=recipe.lr, total_steps=recipe.epochs * steps_per_epoch
    )
    gen = torch.Generator().manual_seed(recipe.seed)
    best = (-1.0, None, 0)
    history = []
    rows_of_frame = _rows_by_frame(train_data.frame_index, len(train_data.images))
    grounded = config.architecture in GROUNDED_ARCHITECTURES
    hue_p = recipe.hue_p if grounded else 0.0  # only the grounded nets' prototypes follow a hue
    progress = Progress(recipe.epochs * steps_per_epoch)
    for epoch in range(recipe.epochs):
        model.train()
        order = torch.randperm(len(train_data.images), generator=gen)
        total, seen = 0.0, 0
        for i in range(0, len(order), recipe.frames_per_batch):
            frames = order[i : i + recipe.frames_per_batch]
            rows = torch.cat([_some(rows_of_frame[f], recipe.questions_per_step, gen) for f in frames.tolist()])
            if len(rows) == 0:
                continue
            local = {f: j for j, f in enumerate(frames.tolist())}
            images, maps = augment(train_data.images[frames], recipe.shift_px, gen, hue_p)
            features = model.encode_image(images)  # once per frame
            frame_of_row = torch.tensor([local[f] for f in train_data.frame_index[rows].tolist()])
            recoloured = {"colour_map": maps} if grounded else {}
            logits = model.answer_logits(
                features, train_data.text[rows], train_data.colours[rows], frame_index=frame_of_row, **recoloured
            )
            loss = torch.nn.functional.binary_cross_entropy_with_logits(
                logits, train_data.labels[rows], weight=train_data.weights[rows]
            )
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            schedule.step()
            total += loss.item() * len(rows)
            seen += len(rows)
            progress.step(f"epoch {epoch + 1}/{recipe.epochs} loss {total / max(1, seen):.4f}")
        val_acc = balanced_accuracy(predict(model, val_data), val_data.labels)
        history.append(
            {"epoch": epoch + 1, "loss": round(total / max(1, seen), 4), "val_balanced_accuracy": round(val_acc, 4)}
        )
        log.info("epoch %d loss %.4f val balanced accuracy %.4f", epoch + 1, total / max(1, seen), val_acc)
        if val_acc > best[0]:
            best = (val_acc, {k: v.detach().clone() for k, v in model.state_dict().items()}, epoch + 1)
    model.load_state_dict(best[1])
    record = {
        "train_rows": len(train_data.labels),
        "train_frames": len(train_data.images),
        "val_rows": len(val_data.labels),
        "best_epoch": best[2],
        "val_balanced_accuracy": round(best[0], 4),
        "history": history,
        "train_seconds": round(time.perf_counter() - start, 1),
        "recipe": recipe.__dict__,
    }
    model.config = replace(config, training={**config.training, **record})
    save_compact(model.eval(), out_dir)
    return record
