"""A tiny Qwen2.5-VL checkpoint directory, built offline once (build/test-qwen2.5-vl-tiny-<hash>): random
tiny weights stored in bf16 with `save_pretrained`, a byte-level BPE tokenizer trained with
`tokenizers` and saved as the Qwen2 tokenizer with Qwen's special tokens, and the Qwen2-VL
image-processor config. The trainer loads it exactly as it loads `Qwen/Qwen2.5-VL-7B-Instruct`.

Run as a script to (re)build it and print its path."""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "build"
# keyed by this file's text, so an edited recipe never reuses a stale build
NAME = "test-qwen2.5-vl-tiny-" + hashlib.sha1(Path(__file__).read_bytes()).hexdigest()[:10]
SPECIAL = ["<|endoftext|>", "<|im_start|>", "<|im_end|>", "<|object_ref_start|>", "<|object_ref_end|>",
           "<|box_start|>", "<|box_end|>", "<|quad_start|>", "<|quad_end|>", "<|vision_start|>", "<|vision_end|>",
           "<|vision_pad|>", "<|image_pad|>", "<|video_pad|>"]
SIZES = {"layers": 2, "hidden": 64, "heads": 4, "kv_heads": 2, "head_dim": 16, "intermediate": 128}
VISION = {"depth": 2, "hidden_size": 32, "intermediate_size": 64, "num_heads": 2, "patch_size": 14,
          "spatial_merge_size": 2, "temporal_patch_size": 2, "window_size": 56, "fullatt_block_indexes": [1],
          "tokens_per_second": 2}
WORDS = ("pick up place put the a red blue green yellow block cup bowl plate drawer open close push pull "
         "move left right top bottom of into on from towards stack unstack cube can sponge towel fold wipe "
         "table shelf gripper arm slowly carefully then and next to behind").split()


def _corpus():
    for i in range(400):  # deterministic sentences over the word list
        yield " ".join(WORDS[(i * 7 + k * 13) % len(WORDS)] for k in range(3 + i % 9))
    yield "system You are a helpful assistant. user assistant"


def _tokenizer():
    from tokenizers import Tokenizer, decoders, models, pre_tokenizers, trainers
    from transformers import Qwen2TokenizerFast

    tok = Tokenizer(models.BPE())
    tok.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    tok.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(vocab_size=480, special_tokens=SPECIAL,
                                  initial_alphabet=pre_tokenizers.ByteLevel.alphabet())
    tok.train_from_iterator(_corpus(), trainer)
    return Qwen2TokenizerFast(tokenizer_object=tok, eos_token="<|im_end|>", pad_token="<|endoftext|>",
                              additional_special_tokens=SPECIAL[1:])


def _build(out: Path) -> None:
    import torch
    from transformers import Qwen2_5_VLConfig, Qwen2_5_VLForConditionalGeneration
    from transformers.models.qwen2_vl.image_processing_pil_qwen2_vl import Qwen2VLImageProcessorPil

    from lola_data.train.vlm_qwen import mrope_sections

    tokenizer = _tokenizer()
    ids = {t: tokenizer.convert_tokens_to_ids(t) for t in SPECIAL}
    vocab = len(tokenizer) + (-len(tokenizer) % 64)
    text = {"hidden_size": SIZES["hidden"], "intermediate_size": SIZES["intermediate"],
            "num_hidden_layers": SIZES["layers"], "num_attention_heads": SIZES["heads"],
            "num_key_value_heads": SIZES["kv_heads"], "head_dim": SIZES["head_dim"], "vocab_size": vocab,
            "max_position_embeddings": 4096,
            "rope_scaling": {"type": "mrope", "mrope_section": mrope_sections(SIZES["head_dim"])},
            "bos_token_id": ids["<|endoftext|>"], "eos_token_id": ids["<|im_end|>"],
            "pad_token_id": ids["<|endoftext|>"]}
    config = Qwen2_5_VLConfig(text_config=text, vision_config=VISION | {"out_hidden_size": SIZES["hidden"]},
                              image_token_id=ids["<|image_pad|>"], video_token_id=ids["<|video_pad|>"],
                              vision_start_token_id=ids["<|vision_start|>"], vision_end_token_id=ids["<|vision_end|>"],
                              tie_word_embeddings=False)
    torch.manual_seed(0)
    model = Qwen2_5_VLForConditionalGeneration(config).to(torch.bfloat16)  # stored as the 7B is: bf16
    model.save_pretrained(out)
    tokenizer.save_pretrained(out)
    Qwen2VLImageProcessorPil(min_pixels=56 * 56, max_pixels=28 * 28 * 1280).save_pretrained(out)


def tiny_qwen_checkpoint(root: Path = ROOT) -> Path:
    """The checkpoint directory, built once per checkout (atomically: concurrent builders race safely)."""
    out = root / NAME
    if (out / "config.json").exists():
        return out
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{NAME}-", dir=root))
    try:
        _build(tmp)
        os.replace(tmp, out)
    except OSError:
        if not (out / "config.json").exists():
            raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def qwen_train_config(base, checkpoint: Path, **vlm):
    """`base` (a TrainConfig) with the tiny checkpoint as its backbone."""
    from lola_data.train.config import VLMConfig

    sizes = {k: v for k, v in SIZES.items() if k != "intermediate"}
    model = replace(base.model, vlm=VLMConfig(kind="qwen2_5_vl", pretrained=str(checkpoint), **sizes, **vlm))
    return replace(base, model=model)


if __name__ == "__main__":
    print(tiny_qwen_checkpoint())
