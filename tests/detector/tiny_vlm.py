"""Tiny random BLIP-2 (OPT, Flan-T5), InstructBLIP and BLIP-1 VQA, built offline and saved to disk.

The detector then loads them with ``from_pretrained`` like any checkpoint, so the real loading,
batching, scoring and LoRA code paths run on every test run.
"""

from pathlib import Path

import transformers
from tokenizers import Tokenizer, models, pre_tokenizers, processors
from transformers import PreTrainedTokenizerFast

WORDS = (
    "question : is the robot holding red green blue yellow block on in fixture plate apple ? answer yes no "
    "Yes No a photo of there any obstacle front what picture describe scene briefly ."
)
IMAGE_SIZE = 32
NUM_QUERY_TOKENS = 4
SPECIALS = ["<pad>", "<unk>", "<s>", "</s>", "<image>", "[CLS]", "[SEP]", "[DEC]"]


def tiny_tokenizer(kind: str) -> PreTrainedTokenizerFast:
    """A word-level tokenizer; ``kind`` 'opt' prepends BOS (left padding), 't5' appends EOS, 'bert' wraps CLS/SEP."""
    vocab = {tok: i for i, tok in enumerate(SPECIALS)}
    for word in WORDS.split():
        for form in (word, word.lower(), word.capitalize()):
            vocab.setdefault(form, len(vocab))
    tok = Tokenizer(models.WordLevel(vocab=vocab, unk_token="<unk>"))
    tok.pre_tokenizer = pre_tokenizers.Whitespace()
    if kind == "opt":
        tok.post_processor = processors.TemplateProcessing(single="<s> $A", special_tokens=[("<s>", vocab["<s>"])])
        extra = {"bos_token": "<s>", "eos_token": "</s>", "padding_side": "left"}
    elif kind == "t5":
        tok.post_processor = processors.TemplateProcessing(single="$A </s>", special_tokens=[("</s>", vocab["</s>"])])
        extra = {"eos_token": "</s>"}
    else:
        tok.post_processor = processors.TemplateProcessing(
            single="[CLS] $A [SEP]", special_tokens=[("[CLS]", vocab["[CLS]"]), ("[SEP]", vocab["[SEP]"])]
        )
        extra = {"cls_token": "[CLS]", "sep_token": "[SEP]", "bos_token": "[DEC]"}
    return PreTrainedTokenizerFast(tokenizer_object=tok, unk_token="<unk>", pad_token="<pad>", **extra)


def _image_processor():
    return transformers.BlipImageProcessorPil(size={"height": IMAGE_SIZE, "width": IMAGE_SIZE})


def _vision(config_cls):
    return config_cls(
        hidden_size=32,
        intermediate_size=64,
        num_hidden_layers=1,
        num_attention_heads=2,
        image_size=IMAGE_SIZE,
        patch_size=8,
        initializer_range=0.02,
    )  # the default 1e-10 makes the image all but invisible


def _qformer(config_cls, **kw):
    return config_cls(
        hidden_size=32, intermediate_size=64, num_hidden_layers=1, num_attention_heads=2, encoder_hidden_size=32, **kw
    )


def _text(lm: str, tok) -> transformers.PretrainedConfig:
    common = {"vocab_size": len(tok), "pad_token_id": tok.pad_token_id}
    if lm == "opt":
        return transformers.OPTConfig(
            hidden_size=32,
            ffn_dim=64,
            num_hidden_layers=1,
            num_attention_heads=2,
            word_embed_proj_dim=32,
            max_position_embeddings=64,
            bos_token_id=tok.bos_token_id,
            eos_token_id=tok.eos_token_id,
            **common,
        )
    return transformers.T5Config(
        d_model=32,
        d_kv=16,
        d_ff=64,
        num_layers=1,
        num_decoder_layers=1,
        num_heads=2,
        decoder_start_token_id=tok.pad_token_id,
        eos_token_id=tok.eos_token_id,
        **common,
    )


def save_tiny_blip2(path: Path, lm: str = "opt", seed: int = 0) -> Path:
    transformers.set_seed(seed)
    tok = tiny_tokenizer(lm)
    processor = transformers.Blip2Processor(
        image_processor=_image_processor(), tokenizer=tok, num_query_tokens=NUM_QUERY_TOKENS
    )
    tok = processor.tokenizer  # now holds <image>
    config = transformers.Blip2Config(
        vision_config=_vision(transformers.Blip2VisionConfig).to_dict(),
        qformer_config=_qformer(transformers.Blip2QFormerConfig).to_dict(),
        text_config=_text(lm, tok).to_dict(),
        num_query_tokens=NUM_QUERY_TOKENS,
        image_token_index=tok.convert_tokens_to_ids("<image>"),
    )
    transformers.Blip2ForConditionalGeneration(config).save_pretrained(path)
    processor.save_pretrained(path)
    return path


def save_tiny_instructblip(path: Path, seed: int = 0) -> Path:
    transformers.set_seed(seed)
    tok = tiny_tokenizer("opt")
    qformer_tok = tiny_tokenizer("bert")
    processor = transformers.InstructBlipProcessor(
        image_processor=_image_processor(),
        tokenizer=tok,
        qformer_tokenizer=qformer_tok,
        num_query_tokens=NUM_QUERY_TOKENS,
    )
    tok = processor.tokenizer
    config = transformers.InstructBlipConfig(
        vision_config=_vision(transformers.InstructBlipVisionConfig).to_dict(),
        qformer_config=_qformer(
            transformers.InstructBlipQFormerConfig, vocab_size=len(qformer_tok), pad_token_id=qformer_tok.pad_token_id
        ).to_dict(),
        text_config=_text("opt", tok).to_dict(),
        num_query_tokens=NUM_QUERY_TOKENS,
        image_token_index=tok.convert_tokens_to_ids("<image>"),
    )
    transformers.InstructBlipForConditionalGeneration(config).save_pretrained(path)
    processor.save_pretrained(path)
    return path


def save_tiny_blip_vqa(path: Path, seed: int = 0) -> Path:
    transformers.set_seed(seed)
    tok = tiny_tokenizer("bert")
    processor = transformers.BlipProcessor(image_processor=_image_processor(), tokenizer=tok)
    text = transformers.BlipTextConfig(
        vocab_size=len(tok),
        hidden_size=32,
        intermediate_size=64,
        num_hidden_layers=1,
        num_attention_heads=2,
        encoder_hidden_size=32,
        max_position_embeddings=64,
        pad_token_id=tok.pad_token_id,
        bos_token_id=tok.convert_tokens_to_ids("[DEC]"),
        sep_token_id=tok.sep_token_id,
    )
    config = transformers.BlipConfig(
        text_config=text.to_dict(), vision_config=_vision(transformers.BlipVisionConfig).to_dict()
    )
    transformers.BlipForQuestionAnswering(config).save_pretrained(path)
    processor.save_pretrained(path)
    return path
