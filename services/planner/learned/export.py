"""``doremi planner export``: the fine-tuned planner as one plain model folder, for a server.

The base model the ``hf`` backend loads with the LoRA adapter merged in (``merge_and_unload``, the
adapter's kept layers included), written with ``save_pretrained`` beside its tokenizer, so that an
OpenAI-compatible server (``transformers serve DIR``, vLLM, ...) serves what the in-process planner
runs; the ``openai`` backend then plans with ``PLANNER_OPENAI_PROMPT=short``.
"""

from pathlib import Path

from services.planner.config import PlannerSettings


def export_merged(out: Path, settings: PlannerSettings | None = None) -> dict:
    from services.planner.backends.hf.loading import adapter_folder, load_adapter, load_model

    settings = settings or PlannerSettings(backend="hf")
    folder = adapter_folder(settings)
    if folder is None:
        raise ValueError(f"hf_adapter={settings.hf_adapter!r} with hf_model={settings.hf_model!r} names no adapter")
    model, tokenizer, model_id = load_model(settings)
    model, record = load_adapter(model, folder)
    # the cached config still names the GGUF it came from, which save_pretrained refuses to write:
    # a model built from the config without it takes the merged weights
    from transformers import AutoModelForCausalLM

    config = model.config
    if hasattr(config, "quantization_config"):
        del config.quantization_config
    plain = AutoModelForCausalLM.from_config(config, dtype=model.dtype)
    plain.load_state_dict(model.state_dict())
    plain.generation_config = model.generation_config
    out.mkdir(parents=True, exist_ok=True)
    plain.save_pretrained(out)
    tokenizer.save_pretrained(out)
    return {
        "out": str(out),
        "model": f"{model_id}+{folder.name}",
        "layers": plain.config.num_hidden_layers,
        "dataset_sha256": record.get("dataset_sha256"),
    }
