"""A tiny random causal LM and a byte-level BPE tokenizer trained offline on the planner's texts."""

from pathlib import Path

from language.goals import parse_goal
from services.planner.prompt import few_shot, header
from services.planner.tasks import vocabulary

INSTRUCTIONS = [
    "Stack blocks in the order of brown, red, and green",
    "Pick the red block and place it in the fixture",
    "Move the red box from place A to place B",
    "Put the apple, banana and lemon on the plate",
    "Reach the finish line which is 15m in front of you",
]


def corpus() -> list[str]:
    texts = [header(), few_shot("tabletop"), few_shot("room"), "Done. [Constraint:], ()0123456789"]
    for instruction in INSTRUCTIONS:
        skills, constraints = vocabulary(parse_goal(instruction))
        texts += [instruction, *skills, *constraints]
    return texts


def build_tiny_lm(folder: Path, *, seed: int = 0) -> Path:
    import torch
    from tokenizers import Tokenizer, decoders, models, pre_tokenizers, trainers
    from transformers import LlamaConfig, LlamaForCausalLM, PreTrainedTokenizerFast

    raw = Tokenizer(models.BPE())
    raw.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    raw.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(
        vocab_size=600, special_tokens=["<pad>", "<eos>"], initial_alphabet=pre_tokenizers.ByteLevel.alphabet()
    )
    raw.train_from_iterator(corpus(), trainer=trainer)
    tokenizer = PreTrainedTokenizerFast(tokenizer_object=raw, pad_token="<pad>", eos_token="<eos>")
    torch.manual_seed(seed)
    config = LlamaConfig(
        vocab_size=len(tokenizer),
        hidden_size=32,
        intermediate_size=64,
        num_hidden_layers=2,
        num_attention_heads=4,
        num_key_value_heads=2,
        max_position_embeddings=4096,
        pad_token_id=tokenizer.pad_token_id,
        eos_token_id=tokenizer.eos_token_id,
        bos_token_id=None,
    )
    model = LlamaForCausalLM(config)
    folder.mkdir(parents=True, exist_ok=True)
    model.save_pretrained(folder)
    tokenizer.save_pretrained(folder)
    return folder
