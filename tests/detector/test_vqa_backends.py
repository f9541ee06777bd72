"""The blip-family backends on tiny random checkpoints: load, batched yes/no, LoRA, describe."""

import numpy as np
import pytest
import torch

from services.detector.config import DetectorSettings
from services.detector.registry import REGISTRY
from services.detector.training.finetune_blip2 import LabelledQuestion, LoraRecipe, attach_lora, finetune, train_step
from tests.detector.tiny_vlm import save_tiny_blip2, save_tiny_blip_vqa, save_tiny_instructblip

QUESTIONS = [
    "Question: Is the robot holding the red block? Answer:",
    "Question: Is the red block on the blue block? Answer:",
    "Question: Is there any obstacle in the front? Answer:",
]

BUILDERS = {
    "blip2-opt": ("blip2", lambda p: save_tiny_blip2(p, "opt")),
    "blip2-t5": ("blip2", lambda p: save_tiny_blip2(p, "t5")),
    "instructblip": ("instructblip", save_tiny_instructblip),
    "blip": ("blip", save_tiny_blip_vqa),
}


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny_vlms")
    return {key: (backend, builder(root / key)) for key, (backend, builder) in BUILDERS.items()}


def load(checkpoints, key, **overrides):
    backend, path = checkpoints[key]
    return REGISTRY.resolve(backend)(DetectorSettings(backend=backend, model=str(path), **overrides))


def frame(seed=0, shape=(48, 64, 3)):
    return (np.random.default_rng(seed).random(shape) * 255).astype(np.uint8)


@pytest.mark.parametrize("key", list(BUILDERS))
def test_batch_of_questions_matches_one_by_one_and_encodes_the_image_once(checkpoints, key):
    det = load(checkpoints, key)
    calls = []
    hook = det.model.vision_model.register_forward_hook(lambda m, i, o: calls.append(i))
    batched = det.answer(frame(), QUESTIONS)
    hook.remove()
    assert len(calls) == 1, "the vision tower must run once per frame, not once per question"
    singles = [det.answer(frame(), [q])[0] for q in QUESTIONS]
    assert len(batched) == len(QUESTIONS)
    assert all(0.0 <= p <= 1.0 for p in batched)
    np.testing.assert_allclose(batched, singles, atol=1e-4)


@pytest.mark.parametrize("key", list(BUILDERS))
def test_the_image_changes_the_answer(checkpoints, key):
    det = load(checkpoints, key)
    a = det.answer(frame(0), QUESTIONS[:1])[0]
    b = det.answer(np.zeros((48, 64, 3), np.uint8), QUESTIONS[:1])[0]
    assert a != pytest.approx(b, abs=1e-7), "the image must reach the language model (num_query_tokens trap)"


@pytest.mark.parametrize("key", list(BUILDERS))
def test_describe_returns_the_decoded_caption(checkpoints, key):
    det = load(checkpoints, key)
    text = det.describe(frame(), ["red block"], 0.5)
    assert isinstance(text, str)
    if det.caption_prompt:
        assert not text.startswith(det.caption_prompt)


def test_bfloat16_on_the_cpu(checkpoints):
    det = load(checkpoints, "blip2-opt", dtype="bfloat16")
    assert next(det.model.parameters()).dtype == torch.bfloat16
    ref = load(checkpoints, "blip2-opt").answer(frame(), QUESTIONS)
    np.testing.assert_allclose(det.answer(frame(), QUESTIONS), ref, atol=0.05)


@pytest.mark.parametrize("key", list(BUILDERS))
def test_lora_targets_only_language_and_qformer_projections(checkpoints, key):
    det = load(checkpoints, key)
    peft_model = attach_lora(det, LoraRecipe(rank=2))
    trainable = [n for n, p in peft_model.named_parameters() if p.requires_grad]
    assert trainable and all("lora_" in n for n in trainable)
    assert not any("vision_model" in n for n in trainable), "the vision tower's fused qkv must stay frozen"


@pytest.mark.parametrize("key", ["blip2-opt", "blip2-t5"])
def test_lora_step_save_reload_merged_and_unmerged_agree(checkpoints, key, tmp_path):
    det = load(checkpoints, key)
    samples = [LabelledQuestion(frame(i), QUESTIONS[i % 3], i % 2 == 0) for i in range(6)]
    peft_model = attach_lora(det, LoraRecipe(rank=4, dropout=0.0))
    peft_model.train()
    optimizer = torch.optim.AdamW([p for p in peft_model.parameters() if p.requires_grad], lr=5e-2)
    first = train_step(det, optimizer, samples)
    for _ in range(4):
        last = train_step(det, optimizer, samples)
    assert last < first, "a few LoRA steps on one batch must lower its loss"
    peft_model.eval()
    adapter = tmp_path / "adapter"
    peft_model.save_pretrained(str(adapter))
    assert (adapter / "adapter_config.json").is_file() and (adapter / "adapter_model.safetensors").is_file()
    trained = det.answer(frame(9), QUESTIONS)

    base = load(checkpoints, key).answer(frame(9), QUESTIONS)
    merged = load(checkpoints, key, lora_adapter=adapter, merge_lora=True)
    unmerged = load(checkpoints, key, lora_adapter=adapter, merge_lora=False)
    assert any("lora_" in n for n, _ in unmerged.model.named_parameters())
    assert not any("lora_" in n for n, _ in merged.model.named_parameters())
    np.testing.assert_allclose(merged.answer(frame(9), QUESTIONS), trained, atol=1e-5)
    np.testing.assert_allclose(unmerged.answer(frame(9), QUESTIONS), trained, atol=1e-5)
    merged_logits = merged.forward(merged.preprocess([(frame(9), QUESTIONS)]))
    unmerged_logits = unmerged.forward(unmerged.preprocess([(frame(9), QUESTIONS)]))
    torch.testing.assert_close(merged_logits, unmerged_logits, atol=1e-4, rtol=1e-4)
    assert not np.allclose(trained, base, atol=1e-4), "the adapter must change the answers"


def test_finetune_saves_an_adapter_the_service_loads(checkpoints, tmp_path):
    det = load(checkpoints, "blip2-t5")
    samples = [LabelledQuestion(frame(i), QUESTIONS[0], i % 2 == 0) for i in range(8)]
    out = finetune(det, samples, tmp_path / "ft", LoraRecipe(rank=2, epochs=2, batch_size=4, lr=1e-2))
    reloaded = load(checkpoints, "blip2-t5", lora_adapter=out)
    np.testing.assert_allclose(reloaded.answer(frame(1), QUESTIONS), det.answer(frame(1), QUESTIONS), atol=1e-5)
