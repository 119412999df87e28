"""Qwen2.5-VL behind the backbone interface (`pip install lola-data[qwen]`).

`pretrained:` (a hub id such as `Qwen/Qwen2.5-VL-7B-Instruct` or a local directory, overridden
by `--vlm PATH`) is loaded with `from_pretrained`, together with its tokenizer and image
processor; qwen_inputs.py turns a batch into the model's inputs. Weights are upcast to fp32
whatever dtype the checkpoint stores (the trainer's precision policy casts for compute). The
language-model head is dropped: LoLA reads the per-layer keys and values, never the logits.

Each text layer's K_i, V_i ([B, N_v, T, H], after rotary embedding, exactly what the KV cache
would hold) are captured by the attention function and returned by the layer's unit (`KVLayer`)
beside its hidden state: SALR's gradients enter the layer through them (the last layer's
output feeds nothing), so FSDP2 must see them as the unit's outputs to gather its weights for
backward. `KVTap` hands the hidden state on to the model's own layer loop.

Without `pretrained`, the module tree is built from the config's sizes (the parameter report and
the memory plan, on the meta device); it has no tokenizer and cannot run.
"""

from __future__ import annotations

import contextvars
import os
from pathlib import Path

import torch
from torch import nn

from lola_data.errors import LolaDataError
from lola_data.train.config import VLMConfig

_ATTENTION = "lola_kv"  # sdpa, plus recording the text layers' K, V
_RECORD: contextvars.ContextVar[dict | None] = contextvars.ContextVar("lola_kv_record", default=None)
_COLLECT: contextvars.ContextVar[dict | None] = contextvars.ContextVar("lola_kv_collect", default=None)


class KVLayer(nn.Module):
    """A decoder layer that returns (hidden state, K, V): the shard and checkpoint unit."""

    def __init__(self, layer: nn.Module):
        super().__init__()
        self.inner = layer

    def forward(self, *args, **kwargs):
        record: dict = {}
        token = _RECORD.set(record)
        try:
            hidden = self.inner(*args, **kwargs)
        finally:
            _RECORD.reset(token)
        (k, v), = record.values()
        return hidden, k, v


class KVTap(nn.Module):
    """Sits in the model's layer list: runs the unit, keeps K, V for LoLA, passes the hidden state on."""

    def __init__(self, layer: nn.Module, index: int):
        super().__init__()
        self.layer, self.index = KVLayer(layer), index

    def forward(self, *args, **kwargs):
        hidden, k, v = self.layer(*args, **kwargs)
        collect = _COLLECT.get()
        if collect is not None:
            collect[self.index] = (k, v)
        return hidden


def _register_attention() -> None:
    from transformers import AttentionInterface
    from transformers.integrations.sdpa_attention import sdpa_attention_forward
    from transformers.masking_utils import ALL_MASK_ATTENTION_FUNCTIONS, sdpa_mask
    from transformers.models.qwen2_5_vl.modeling_qwen2_5_vl import Qwen2_5_VLAttention

    def attention(module, query, key, value, attention_mask, **kwargs):
        record = _RECORD.get()
        if record is not None and isinstance(module, Qwen2_5_VLAttention):
            record[module.layer_idx] = (key, value)
        return sdpa_attention_forward(module, query, key, value, attention_mask, **kwargs)

    AttentionInterface.register(_ATTENTION, attention)
    ALL_MASK_ATTENTION_FUNCTIONS.register(_ATTENTION, sdpa_mask)


def qwen_config(cfg: VLMConfig):
    from transformers import Qwen2_5_VLConfig

    vocab = cfg.vocab or 512
    text = {"hidden_size": cfg.hidden, "intermediate_size": cfg.intermediate or 4 * cfg.hidden,
            "num_hidden_layers": cfg.layers, "num_attention_heads": cfg.heads, "num_key_value_heads": cfg.kv_heads,
            "vocab_size": vocab, "max_position_embeddings": 32768, "head_dim": cfg.head_dim,
            "rope_scaling": {"type": "mrope", "mrope_section": mrope_sections(cfg.head_dim)},
            "bos_token_id": 1, "eos_token_id": 2, "pad_token_id": 0}
    vision = {"depth": 2, "hidden_size": 32, "intermediate_size": 64, "num_heads": 2, "patch_size": 14,
              "spatial_merge_size": 2, "temporal_patch_size": 2, "window_size": 56, "fullatt_block_indexes": [1],
              "out_hidden_size": cfg.hidden} | dict(cfg.vision)
    return Qwen2_5_VLConfig(text_config=text, vision_config=vision, image_token_id=vocab - 1,
                            video_token_id=vocab - 2, vision_start_token_id=vocab - 3, vision_end_token_id=vocab - 4)


def mrope_sections(head_dim: int) -> list[int]:
    """Qwen2.5-VL splits half the head dim into (temporal, height, width) rope sections: 16/24/24 of 64."""
    half = head_dim // 2
    t = half // 4
    return [t, (half - t) // 2, half - t - (half - t) // 2]


def _check_sizes(cfg: VLMConfig, text, source: str) -> None:
    """The state transformer and SALR are sized from the config, so it must describe the checkpoint."""
    head_dim = getattr(text, "head_dim", None) or text.hidden_size // text.num_attention_heads
    have = {"layers": text.num_hidden_layers, "hidden": text.hidden_size, "heads": text.num_attention_heads,
            "kv_heads": text.num_key_value_heads, "head_dim": head_dim}
    wrong = [f"{k} {getattr(cfg, k)} (checkpoint: {v})" for k, v in have.items() if getattr(cfg, k) != v]
    if wrong:
        raise LolaDataError(f"{source}: the training config's vlm sizes differ from the checkpoint's: {', '.join(wrong)}")


OFFLINE_VARIABLES = ("HF_HUB_OFFLINE", "TRANSFORMERS_OFFLINE")


def check_reachable(source: str) -> None:
    """A checkpoint that is neither a folder, nor in the local Hugging Face cache, nor downloadable
    now is one line at once. Rejected: leaving it to `from_pretrained`, whose retries took 28 s
    offline before an error that named neither --vlm nor the offline variables."""
    import socket
    from urllib.parse import urlsplit

    from huggingface_hub import constants, try_to_load_from_cache

    fix = f"pass --vlm DIR (a downloaded Qwen2.5-VL checkpoint), or download it first: hf download {source}"
    if Path(source).expanduser().exists() or source.startswith(("/", ".", "~")) or source.count("/") != 1:
        if not Path(source).expanduser().is_dir():
            raise LolaDataError(f"{source}: cannot load a Qwen2.5-VL checkpoint (no such folder)")
        return
    if isinstance(try_to_load_from_cache(source, "config.json"), str):
        return  # in the local cache: from_pretrained reads it there
    offline = [v for v in OFFLINE_VARIABLES if os.environ.get(v, "").upper() in ("1", "ON", "YES", "TRUE")]
    if offline:
        raise LolaDataError(f"{source}: not in the local Hugging Face cache ({constants.HF_HUB_CACHE}) and "
                            f"{offline[0]}=1 forbids downloading it; {fix}")
    if any(os.environ.get(v) for v in ("HTTPS_PROXY", "https_proxy", "ALL_PROXY", "all_proxy")):
        return  # the hub is reached through a proxy: a direct probe would say nothing
    endpoint = urlsplit(constants.ENDPOINT)
    host, port = endpoint.hostname, endpoint.port or (443 if endpoint.scheme == "https" else 80)
    try:
        socket.create_connection((host, port), timeout=3).close()
    except OSError as exc:
        raise LolaDataError(f"{source}: not in the local Hugging Face cache, and {host}:{port} cannot be reached "
                            f"({exc.strerror or exc}); {fix}; offline, set HF_HUB_OFFLINE=1") from None


def load_pretrained(source: str):
    """(Qwen2_5_VLModel in fp32, tokenizer, image processor) through exactly the hub code path."""
    from transformers import AutoImageProcessor, AutoTokenizer, Qwen2_5_VLForConditionalGeneration
    from transformers.utils import logging

    check_reachable(source)
    _register_attention()
    logging.disable_progress_bar()
    try:
        full = Qwen2_5_VLForConditionalGeneration.from_pretrained(source, dtype=torch.float32,
                                                                  attn_implementation=_ATTENTION)
        tokenizer = AutoTokenizer.from_pretrained(source)
        processor = AutoImageProcessor.from_pretrained(source)
    except (OSError, ValueError) as exc:
        raise LolaDataError(f"{source}: cannot load a Qwen2.5-VL checkpoint ({str(exc).splitlines()[0]})") from exc
    return full.model, tokenizer, processor


class QwenVLM(nn.Module):
    def __init__(self, cfg: VLMConfig):
        super().__init__()
        from transformers import Qwen2_5_VLModel
        from transformers.models.qwen2_5_vl.modeling_qwen2_5_vl import Qwen2_5_VLDecoderLayer, Qwen2_5_VLVisionBlock

        self.cfg, self.inputs = cfg, None
        self.unit_classes = (KVLayer, Qwen2_5_VLVisionBlock)
        if cfg.pretrained and torch.empty(0).device.type != "meta":
            self.model, tokenizer, processor = load_pretrained(cfg.pretrained)
        else:
            _register_attention()
            config = qwen_config(cfg)
            config._attn_implementation = _ATTENTION
            self.model, tokenizer, processor = Qwen2_5_VLModel(config), None, None
        c = self.model.config
        _check_sizes(cfg, c.text_config, cfg.pretrained or "vlm config")
        self.num_layers = c.text_config.num_hidden_layers
        self.num_kv_heads = c.text_config.num_key_value_heads
        self.head_dim = cfg.head_dim
        layers = self.model.language_model.layers
        for i, layer in enumerate(layers):
            if not isinstance(layer, Qwen2_5_VLDecoderLayer):
                raise LolaDataError(f"{cfg.pretrained}: unexpected text layer {type(layer).__name__}")
            layers[i] = KVTap(layer, i)
        if tokenizer is not None:
            self.inputs = _inputs(cfg, self.model, tokenizer, processor)

    def embeddings(self) -> list[nn.Module]:
        return [self.model.language_model.embed_tokens, self.model.visual.patch_embed]

    def forward(self, batch: dict, use_history: bool = True):
        if self.inputs is None:
            raise LolaDataError("the qwen2_5_vl backbone runs from a checkpoint: set `pretrained:` or --vlm PATH")
        args, attention = self.inputs(batch, use_history)
        args["mm_encoder_outputs"] = self._vision(args)
        collect: dict = {}
        token = _COLLECT.set(collect)
        try:
            self.model(**args, use_cache=False)
        finally:
            _COLLECT.reset(token)
        return [collect[i] for i in range(self.num_layers)], attention


    def _vision(self, args: dict) -> dict:
        """The views and the video through the vision tower in one call (each block runs once per
        step, as a shard unit must), split back into the model's image and video features."""
        from transformers.modeling_outputs import BaseModelOutputWithPooling

        clips, grids = [args.pop("pixel_values")], [args["image_grid_thw"]]
        if "pixel_values_videos" in args:
            clips.append(args.pop("pixel_values_videos"))
            grids.append(args["video_grid_thw"])
        pixels = torch.cat(clips).type(self.model.visual.dtype)  # as the model's get_image_features casts
        merged = self.model.visual(pixels, grid_thw=torch.cat(grids)).pooler_output
        n_image = int((args["image_grid_thw"].prod(-1) // self.model.visual.spatial_merge_size ** 2).sum())
        out = {"image": BaseModelOutputWithPooling(pooler_output=(merged[:n_image],))}
        if len(clips) > 1:
            out["video"] = BaseModelOutputWithPooling(pooler_output=(merged[n_image:],))
        return out


def _inputs(cfg: VLMConfig, model, tokenizer, processor):
    from lola_data.train.qwen_inputs import PixelSpec, QwenInputs, TokenIds

    c, pix = model.config, PixelSpec.from_processor(processor)
    v = c.vision_config
    if (pix.patch, pix.merge, pix.temporal) != (v.patch_size, v.spatial_merge_size, v.temporal_patch_size):
        raise LolaDataError(f"{cfg.pretrained}: the image processor's patch/merge/temporal sizes "
                            f"{(pix.patch, pix.merge, pix.temporal)} differ from the vision tower's "
                            f"{(v.patch_size, v.spatial_merge_size, v.temporal_patch_size)}")
    if tokenizer.pad_token_id is None:
        raise LolaDataError(f"{cfg.pretrained}: the tokenizer has no pad token")
    ids = TokenIds(c.image_token_id, c.video_token_id, c.vision_start_token_id, c.vision_end_token_id,
                   tokenizer.pad_token_id)
    return QwenInputs(tokenizer, pix, ids, cfg.history_as, model.get_rope_index)
