"""Detector settings (env prefix ``DETECTOR_``)."""

from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator
from pydantic_settings import SettingsConfigDict

from schemas.detector import MAX_CONSTRAINTS_PER_FRAME
from services.common.settings import ServiceSettings
from services.detector.registry import REGISTRY

DEFAULT_COMPACT_WEIGHTS = Path(__file__).resolve().parent / "weights"  # the tabletop's (the default)
# The other scenes' committed compact weights, loaded beside the default ones (DETECTOR_SCENE_MODELS).
DEFAULT_SCENE_WEIGHTS = {"room": str(DEFAULT_COMPACT_WEIGHTS / "room")}
# The committed colour-blind weights that answer the default's questions naming a colour it never saw
# (DETECTOR_OTHER_COLOURS_MODEL; backends/colour_routed.py).
DEFAULT_OTHER_COLOURS_WEIGHTS = str(DEFAULT_COMPACT_WEIGHTS / "relation")
# The paper's detector is BLIP-2 ViT-g Flan-T5-XL (B.4); the others are its VLM ablation (Table 5).
DEFAULT_MODELS = {
    "compact": str(DEFAULT_COMPACT_WEIGHTS),
    "blip2": "Salesforce/blip2-flan-t5-xl",
    "instructblip": "Salesforce/instructblip-flan-t5-xl",
    "blip": "Salesforce/blip-vqa-base",
}

Dtype = Literal["auto", "float32", "float16", "bfloat16"]


class DetectorSettings(ServiceSettings):
    model_config = SettingsConfigDict(env_prefix="DETECTOR_", extra="forbid", validate_default=True)

    port: int = Field(default=8102, ge=1, le=65535)
    max_body_bytes: int = Field(default=4 * 1_048_576, ge=1024, description="Whole multipart body; larger gets 413.")
    backend: str = Field(default="compact", description="Detector backend: " + ", ".join(REGISTRY.names()))
    model: str | None = Field(
        default=None,
        description="Hub id or local path. compact: the weights folder (default: the committed weights); "
        "blip2/instructblip/blip: a transformers checkpoint (default: "
        + ", ".join(f"{k} {v}" for k, v in DEFAULT_MODELS.items() if k != "compact")
        + ").",
    )
    scene_models: dict[str, str] | None = Field(
        default=None,
        description="compact: more weights folders, each answering the frames of the scene it was trained on "
        "(JSON {scene: folder}); a request's scene picks them. Default: the committed room weights when model is "
        "unset, none otherwise; {} loads none.",
    )
    other_colours_model: str | None = Field(
        default=None,
        description="compact: weights answering a frame whose questions name a colour the model's training "
        "frames never showed (the model's learnt per-colour corrections say which it saw); 'none': the model "
        "answers every frame. Default: the committed RelationNet weights when model is unset, none otherwise.",
    )
    lora_adapter: Path | None = Field(
        default=None, description="A peft LoRA adapter folder applied to blip-family models."
    )
    merge_lora: bool = Field(default=True, description="Merge the adapter into the weights at load (faster forwards).")
    device: str = Field(default="cpu", pattern=r"^(cpu|cuda(:\d+)?|mps)$")
    dtype: Dtype = Field(default="auto", description="auto: bfloat16 (or float16) on a GPU, float32 on the CPU.")
    max_frame_bytes: int = Field(
        default=2 * 1_048_576, ge=1024, description="Larger frames get a 413 problem naming 'frame'."
    )
    max_frame_pixels: int = Field(
        default=4 * 1024 * 1024,
        ge=16 * 16,
        description="A frame whose header declares more pixels (width × height) is refused with a 413 before "
        "it is decoded; the default is the largest frame the sim renders (4 views of 1024 × 1024).",
    )
    max_constraints: int = Field(default=MAX_CONSTRAINTS_PER_FRAME, ge=1, le=MAX_CONSTRAINTS_PER_FRAME)
    max_constraint_chars: int = Field(default=200, ge=8, le=1000)
    violation_confidence: float | None = Field(
        default=None,
        gt=0.0,
        lt=1.0,
        description="A constraint is reported violated when P(violated) >= this (operating_point.py). "
        "Default: the operating point saved with the compact weights, else 0.5 (the symmetric yes/no rule).",
    )
    batch_window_ms: float = Field(
        default=5.0,
        ge=0.0,
        le=1000.0,
        description="How long the oldest waiting frame waits for others to share its forward (0: none; frames "
        "that queued while a forward ran still share the next).",
    )
    max_batch: int = Field(default=16, ge=1, le=256, description="Frames one forward answers at most (1: no batching).")
    max_queue: int = Field(
        default=64,
        ge=1,
        le=10_000,
        description="Frames that may wait; beyond them a request gets a 503 with Retry-After.",
    )
    throughput_probe: bool = Field(
        default=True,
        description="At load, time forwards of max_batch frames and report frames_per_s on /readyz (the "
        "orchestrator's realtime admission reads it); turn off for a backend slow to load on this device.",
    )
    allow_untrained_scene: bool = Field(
        default=False,
        description="Answer frames of a scene the compact weights were not trained on (with a warning) instead of "
        "refusing them with a 422 naming 'scene'.",
    )
    describe_threshold: float = Field(
        default=0.5, gt=0.0, lt=1.0, description="/v1/describe (compact) writes a fact when p_yes >= this."
    )
    describe_max_tokens: int = Field(
        default=30, ge=1, le=200, description="Caption length of /v1/describe (blip family)."
    )

    @field_validator("backend")
    @classmethod
    def _known_backend(cls, name: str) -> str:
        return REGISTRY.check(name)

    @model_validator(mode="after")
    def _consistent(self) -> "DetectorSettings":
        if self.lora_adapter is not None and self.backend == "compact":
            raise ValueError("lora_adapter applies to the blip2, instructblip and blip backends, not compact")
        if self.lora_adapter is not None and not self.lora_adapter.is_dir():
            raise ValueError(f"lora_adapter {str(self.lora_adapter)!r} is not a folder")
        if self.other_colours_model not in (None, "none") and self.backend != "compact":
            raise ValueError(
                "other_colours_model is a compact weights folder; the blip-family backends name any colour"
            )
        if self.scene_models and self.backend != "compact":
            raise ValueError("scene_models are compact weights folders; the blip-family backends answer any scene")
        if self.device == "cpu" and self.dtype == "float16":
            raise ValueError("float16 is for GPUs; use float32 or bfloat16 on the CPU")
        return self

    def model_or_default(self) -> str:
        return self.model or DEFAULT_MODELS[self.backend]

    def other_colours_model_or_default(self) -> str | None:
        """The weights for the colours the model never saw: the setting, else the committed RelationNet."""
        if self.other_colours_model is not None:
            return None if self.other_colours_model == "none" else self.other_colours_model
        return DEFAULT_OTHER_COLOURS_WEIGHTS if self.backend == "compact" and self.model is None else None

    def scene_models_or_default(self) -> dict[str, str]:
        """The scene weights to load beside the default model: the setting, else the committed ones."""
        if self.scene_models is not None:
            return self.scene_models
        return dict(DEFAULT_SCENE_WEIGHTS) if self.backend == "compact" and self.model is None else {}


@lru_cache
def get_settings() -> DetectorSettings:
    return DetectorSettings.from_env()
