"""The VQA detector backends ``blip2``, ``instructblip`` and ``blip`` (paper 4.3; Table 5's VLMs).

- ``backend.py``: the detectors, one batched forward per frame with the image encoded once;
- ``yes_no.py``: P('yes') from the next-token logits of the answers' spellings;
- ``torch_device.py``: device and dtype (half precision on a GPU);
- ``lora.py``: LoRA adapters, loaded here and trained by ``training/finetune_blip2.py``.
"""

from services.detector.backends.vqa.backend import Blip2Detector, BlipVqaDetector, InstructBlipDetector, VqaDetector

__all__ = ["Blip2Detector", "BlipVqaDetector", "InstructBlipDetector", "VqaDetector"]
