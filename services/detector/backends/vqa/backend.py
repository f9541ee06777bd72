"""BLIP-2, InstructBLIP and BLIP-1 VQA as constraint detectors (paper 4.3; VLM ablation, Table 5).

All constraints of a batch of frames go through one batched forward with each image encoded
once: the vision tower runs on the stacked frames and each frame's features are repeated over
its own questions. The answer is read from the next-token logits of 'yes' and 'no' after
"Question: ... Answer:".
"""

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
import transformers
from PIL import Image

from services.detector.backends.base import DetectorBackend, FrameQuestions, frame_index
from services.detector.backends.vqa.lora import load_lora
from services.detector.backends.vqa.torch_device import check_device, resolve_dtype
from services.detector.backends.vqa.yes_no import answer_tokens, p_yes
from services.detector.config import DetectorSettings


class VqaDetector(DetectorBackend):
    """The shared load, preprocess and yes/no scoring; subclasses say how a family encodes and answers."""

    family: str
    model_class: str
    processor_class: str
    decoder_only_padding_left = True
    caption_prompt: str | None = None

    def __init__(self, settings: DetectorSettings) -> None:
        self.name = settings.backend
        self.model_id = settings.model_or_default()
        check_device(settings.device)
        self.device = torch.device(settings.device)
        self.dtype = resolve_dtype(settings.dtype, settings.device)
        self.max_new_tokens = settings.describe_max_tokens
        self.processor = load_processor(self.processor_class, self.model_id)
        model = getattr(transformers, self.model_class).from_pretrained(self.model_id, dtype=self.dtype)
        if settings.lora_adapter is not None:
            model = load_lora(model, settings.lora_adapter, merge=settings.merge_lora)
        self.model = model.to(self.device).eval()
        if self.is_decoder_only():
            self.tokenizer.padding_side = "left"  # right padding would read the last logits off a pad token
        self.tokens = answer_tokens(self.tokenizer)

    @property
    def tokenizer(self):
        return self.processor.tokenizer

    def is_decoder_only(self) -> bool:
        return bool(getattr(self.model.config, "use_decoder_only_language_model", False))

    # -- pipeline steps ------------------------------------------------------------------------

    def preprocess(self, frames: Sequence[FrameQuestions]) -> dict[str, Any]:
        return {
            "pixel_values": self.pixel_values([image for image, _ in frames]),
            "text": self.encode_text([q for _, questions in frames for q in questions]),
            "frame_index": frame_index(frames).to(self.device),
        }

    def forward(self, inputs: dict[str, Any]) -> torch.Tensor:
        with torch.inference_mode():
            state = self.encode_image(inputs["pixel_values"])
            if state.shape[0] > 1:  # several frames: each question reads its own frame's features
                state = state[inputs["frame_index"]]
            return self.next_token_logits(state, inputs["text"])

    def postprocess(self, outputs: torch.Tensor) -> list[float]:
        return p_yes(outputs, self.tokens).tolist()

    # -- shared pieces -------------------------------------------------------------------------

    def pixel_values(self, images: Sequence[np.ndarray]) -> torch.Tensor:
        pil = [Image.fromarray(np.asarray(im, dtype=np.uint8)) for im in images]
        pv = self.processor.image_processor(images=pil, return_tensors="pt")["pixel_values"]
        return pv.to(self.device, self.dtype)

    def prompt(self, question: str) -> str:
        return question

    def training_loss(
        self, pixel_values: torch.Tensor, questions: Sequence[str], answers_yes: Sequence[bool]
    ) -> torch.Tensor:
        """Cross-entropy of the answer token after each question (LoRA fine-tuning, paper 5.2.2)."""
        logits = self.next_token_logits(self.encode_image(pixel_values), self.encode_text(questions))
        targets = torch.tensor(
            [self.tokens.yes_target if y else self.tokens.no_target for y in answers_yes], device=logits.device
        )
        return torch.nn.functional.cross_entropy(logits.float(), targets)

    def describe(self, image: np.ndarray, objects: Sequence[str], threshold: float) -> str:
        """A caption (paper 5.1: the VLM as Inner Monologue's scene descriptor)."""
        pil = Image.fromarray(np.asarray(image, dtype=np.uint8))
        inputs = self.processor(images=pil, text=self.caption_prompt, return_tensors="pt").to(self.device)
        inputs["pixel_values"] = inputs["pixel_values"].to(self.dtype)
        with torch.inference_mode():
            ids = self.model.generate(**inputs, max_new_tokens=self.max_new_tokens, do_sample=False)
        text = self.tokenizer.decode(ids[0], skip_special_tokens=True).strip()
        if self.caption_prompt:  # decoder-only models echo the prompt; drop it as the tokenizer spells it
            echoed = self.tokenizer.decode(
                self.tokenizer(self.caption_prompt, add_special_tokens=False)["input_ids"]
            ).strip()
            text = text.removeprefix(echoed).strip()
        return text

    def encode_text(self, questions: Sequence[str]) -> dict[str, torch.Tensor]:
        raise NotImplementedError

    def encode_image(self, pixel_values: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def next_token_logits(self, image_state: torch.Tensor, text: dict[str, torch.Tensor]) -> torch.Tensor:
        """[batch, vocab] logits of the first answer token; ``image_state`` of batch 1 is shared by all questions,
        else it has one row per question."""
        raise NotImplementedError


class Blip2Detector(VqaDetector):
    """Blip2ForConditionalGeneration, OPT or Flan-T5 (the paper's BLIP-2 ViT-g Flan-T5-XL, B.4)."""

    family = "blip2"
    model_class = "Blip2ForConditionalGeneration"
    processor_class = "Blip2Processor"
    caption_prompt = "a photo of"  # BLIP-2's captioning prefix; an empty prompt trips T5 generate (no BOS)

    def encode_text(self, questions: Sequence[str]) -> dict[str, torch.Tensor]:
        # As Blip2Processor does: the query-token placeholders precede the (padded) prompt.
        enc = self.tokenizer([self.prompt(q) for q in questions], padding=True, return_tensors="pt")
        n, q = enc["input_ids"].shape[0], self.model.config.num_query_tokens
        image_ids = torch.full((n, q), self.model.config.image_token_id, dtype=torch.long)
        input_ids = torch.cat([image_ids, enc["input_ids"]], dim=1)
        attention_mask = torch.cat([torch.ones((n, q), dtype=torch.long), enc["attention_mask"]], dim=1)
        return {"input_ids": input_ids.to(self.device), "attention_mask": attention_mask.to(self.device)}

    def encode_image(self, pixel_values: torch.Tensor) -> torch.Tensor:
        return self.model.get_image_features(pixel_values=pixel_values, return_dict=True).pooler_output

    def image_features(self, image_state: torch.Tensor, text: dict[str, torch.Tensor]) -> torch.Tensor:
        """[batch, num_query_tokens, lm_hidden]: BLIP-2's query features do not depend on the question."""
        return _expand(image_state, text["input_ids"].shape[0])

    def next_token_logits(self, image_state: torch.Tensor, text: dict[str, torch.Tensor]) -> torch.Tensor:
        features = self.image_features(image_state, text)
        input_ids, attention_mask = text["input_ids"], text["attention_mask"]
        embeds = self.model.get_input_embeddings()(input_ids)
        placeholders = (input_ids == self.model.config.image_token_id).unsqueeze(-1)
        embeds = embeds.masked_scatter(placeholders, features.to(embeds.dtype))
        lm = self.model.language_model
        if self.is_decoder_only():
            return lm(inputs_embeds=embeds, attention_mask=attention_mask).logits[:, -1, :]
        start = torch.full(
            (input_ids.shape[0], 1), lm.config.decoder_start_token_id, dtype=torch.long, device=self.device
        )
        return lm(inputs_embeds=embeds, attention_mask=attention_mask, decoder_input_ids=start).logits[:, 0, :]


class InstructBlipDetector(Blip2Detector):
    """InstructBlipForConditionalGeneration: the Q-Former also reads the question, so it runs per question
    over the once-encoded image."""

    family = "instructblip"
    model_class = "InstructBlipForConditionalGeneration"
    processor_class = "InstructBlipProcessor"
    caption_prompt = "Describe the scene briefly."

    def encode_text(self, questions: Sequence[str]) -> dict[str, torch.Tensor]:
        text = super().encode_text(questions)
        qf = self.processor.qformer_tokenizer([self.prompt(q) for q in questions], padding=True, return_tensors="pt")
        text["qformer_input_ids"] = qf["input_ids"].to(self.device)
        text["qformer_attention_mask"] = qf["attention_mask"].to(self.device)
        return text

    def encode_image(self, pixel_values: torch.Tensor) -> torch.Tensor:
        return self.model.vision_model(pixel_values=pixel_values, return_dict=True).last_hidden_state

    def image_features(self, image_state: torch.Tensor, text: dict[str, torch.Tensor]) -> torch.Tensor:
        # InstructBlipModel.get_image_features, steps 2-3, over image embeddings computed once.
        n = text["qformer_input_ids"].shape[0]
        image_embeds = _expand(image_state, n)
        image_mask = torch.ones(image_embeds.shape[:-1], dtype=torch.long, device=self.device)
        queries = self.model.query_tokens.expand(n, -1, -1)
        query_mask = torch.ones(queries.shape[:-1], dtype=torch.long, device=self.device)
        out = self.model.qformer(
            input_ids=text["qformer_input_ids"],
            attention_mask=torch.cat([query_mask, text["qformer_attention_mask"]], dim=1),
            query_embeds=queries,
            encoder_hidden_states=image_embeds,
            encoder_attention_mask=image_mask,
            return_dict=True,
        )
        query_output = out.last_hidden_state[:, : queries.shape[1], :]
        return self.model.language_projection(query_output.to(self.model.language_projection.weight.dtype))


class BlipVqaDetector(VqaDetector):
    """BlipForQuestionAnswering (BLIP-1): the question is encoded over the image, the decoder's first
    token is the answer."""

    family = "blip"
    model_class = "BlipForQuestionAnswering"
    processor_class = "BlipProcessor"
    caption_prompt = "what is in the picture?"

    def prompt(self, question: str) -> str:
        # BLIP-1 VQA was trained on bare questions, not BLIP-2's "Question: ... Answer:" template.
        return question.removeprefix("Question:").removesuffix("Answer:").strip()

    def encode_text(self, questions: Sequence[str]) -> dict[str, torch.Tensor]:
        enc = self.tokenizer([self.prompt(q) for q in questions], padding=True, return_tensors="pt")
        return {"input_ids": enc["input_ids"].to(self.device), "attention_mask": enc["attention_mask"].to(self.device)}

    def encode_image(self, pixel_values: torch.Tensor) -> torch.Tensor:
        return self.model.vision_model(pixel_values=pixel_values, return_dict=True).last_hidden_state

    def next_token_logits(self, image_state: torch.Tensor, text: dict[str, torch.Tensor]) -> torch.Tensor:
        n = text["input_ids"].shape[0]
        image_embeds = _expand(image_state, n)
        image_mask = torch.ones(image_embeds.shape[:-1], dtype=torch.long, device=self.device)
        question = self.model.text_encoder(
            input_ids=text["input_ids"],
            attention_mask=text["attention_mask"],
            encoder_hidden_states=image_embeds,
            encoder_attention_mask=image_mask,
            return_dict=True,
        ).last_hidden_state
        start = torch.full((n, 1), self.model.config.text_config.bos_token_id, dtype=torch.long, device=self.device)
        out = self.model.text_decoder(
            input_ids=start,
            encoder_hidden_states=question,
            encoder_attention_mask=text["attention_mask"],
            return_dict=True,
        )
        return out.logits[:, 0, :]


def _expand(state: torch.Tensor, n: int) -> torch.Tensor:
    return state.expand(n, *state.shape[1:]) if state.shape[0] == 1 else state


def load_processor(class_name: str, model_id: str):
    """The family's processor; the PIL image processor is used where torchvision is not installed."""
    cls = getattr(transformers, class_name)
    try:
        import torchvision  # noqa: F401
    except ImportError:
        image_processor = transformers.BlipImageProcessorPil.from_pretrained(model_id)
        return cls.from_pretrained(model_id, image_processor=image_processor)
    return cls.from_pretrained(model_id)
