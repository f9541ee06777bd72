"""``doremi planner export``: the base model with a LoRA adapter merged in, as a plain folder a
server loads, computes what the in-process fine-tuned planner computes (a tiny random model and a
random LoRA adapter built here, its training record naming the layers kept)."""

import json

import pytest
import torch

from services.planner.config import PlannerSettings
from services.planner.learned.export import export_merged
from tests.planner.tiny_lm import build_tiny_lm


@pytest.fixture
def tiny_with_adapter(tmp_path):
    from peft import LoraConfig, get_peft_model
    from transformers import AutoModelForCausalLM

    base = build_tiny_lm(tmp_path / "base")
    model = AutoModelForCausalLM.from_pretrained(base)
    torch.manual_seed(1)
    config = LoraConfig(r=4, lora_alpha=8, target_modules=["q_proj", "v_proj"], init_lora_weights=False)
    adapter = tmp_path / "adapter"
    get_peft_model(model, config).save_pretrained(adapter)
    (adapter / "training.json").write_text(json.dumps({"layers": [0, 1]}))
    return base, adapter


def test_the_exported_folder_computes_what_the_in_process_planner_computes(tiny_with_adapter, tmp_path):
    from transformers import AutoModelForCausalLM, AutoTokenizer

    from services.planner.backends.hf import HFPlanner

    base, adapter = tiny_with_adapter
    settings = PlannerSettings(backend="hf", hf_model=str(base), hf_adapter=str(adapter))
    record = export_merged(tmp_path / "merged", settings)
    assert record["model"].endswith("+adapter") and record["layers"] == 2
    config = json.loads((tmp_path / "merged" / "config.json").read_text())
    assert "quantization_config" not in config
    served = AutoModelForCausalLM.from_pretrained(tmp_path / "merged").eval()
    tokenizer = AutoTokenizer.from_pretrained(tmp_path / "merged")
    planner = HFPlanner(settings)
    ids = torch.tensor([tokenizer("Task: Pick the red block.\nState: hand empty\nNext:")["input_ids"]])
    with torch.inference_mode():
        expected = planner.model(ids).logits
        got = served(ids).logits
    torch.testing.assert_close(got, expected)
    base_model = AutoModelForCausalLM.from_pretrained(base).eval()
    with torch.inference_mode():
        assert not torch.allclose(base_model(ids).logits, got), "the adapter is merged in"


def test_export_without_an_adapter_says_so(tmp_path):
    base = build_tiny_lm(tmp_path / "base")
    with pytest.raises(ValueError, match="names no adapter"):
        export_merged(tmp_path / "merged", PlannerSettings(backend="hf", hf_model=str(base), hf_adapter="none"))
