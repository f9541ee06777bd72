"""Detector backends by name; each is imported only when chosen (torch/transformers stay unloaded until then)."""

from services.common.registry import BackendRegistry

REGISTRY = BackendRegistry(
    "detector",
    {
        "compact": "services.detector.backends.colour_routed:compact_detector",
        "blip2": "services.detector.backends.vqa:Blip2Detector",
        "instructblip": "services.detector.backends.vqa:InstructBlipDetector",
        "blip": "services.detector.backends.vqa:BlipVqaDetector",
    },
)
