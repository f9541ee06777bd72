"""LoRA adapters (peft) for the blip-family detectors (paper 5.2.2, B.4).

Target modules are regexes because the vision tower's fused ``qkv`` must stay frozen and
untouched: the language model's query/value projections (OPT, Llama/Vicuna: ``self_attn.q_proj``;
T5: ``SelfAttention.q``) and the Q-Former's attention query/value.
"""

from pathlib import Path

LORA_TARGETS = {
    "blip2": r".*language_model\..*\.(self_attn\.(q_proj|v_proj)|(SelfAttention|EncDecAttention)\.(q|v))"
    r"|.*qformer\..*attention\.(query|value)",
    "instructblip": r".*language_model\..*\.(self_attn\.(q_proj|v_proj)|(SelfAttention|EncDecAttention)\.(q|v))"
    r"|.*qformer\..*attention\.(query|value)",
    "blip": r".*text_(encoder|decoder)\..*attention\.self\.(query|value)",
}


def add_lora(model, family: str, *, rank: int = 8, alpha: int = 16, dropout: float = 0.05):
    """A trainable LoRA wrapper around ``model`` (a peft ``PeftModel``); everything else is frozen."""
    from peft import LoraConfig, get_peft_model

    config = LoraConfig(
        r=rank, lora_alpha=alpha, lora_dropout=dropout, target_modules=LORA_TARGETS[family], bias="none"
    )
    return get_peft_model(model, config)


def load_lora(model, adapter: Path, *, merge: bool):
    """Apply a saved adapter; merged into the weights (no extra cost per forward) or kept as LoRA layers."""
    from peft import PeftModel

    peft_model = PeftModel.from_pretrained(model, str(adapter))
    if merge:
        return peft_model.merge_and_unload()
    return peft_model.get_base_model()
