"""Qwen2.5-VL behind the backbone interface (`pip install lola-data[qwen]`): the current views
(224x224) and history frames (112x112) as images, then the instruction's bytes as text; returns
the language model's real per-layer KV cache ([B, N_v, T, H] per layer, GQA heads as the model
has them) and which tokens are real.

Without `pretrained`, the model is built from the config's sizes with random weights (tests use
a tiny Qwen2_5_VLConfig; the lola-10b report builds the 7B sizes on the meta device).
Images are turned into Qwen's patch layout here (no processor, no download): each image is
repeated over the temporal patch, cut into patch_size squares and ordered in merge windows,
exactly as the Qwen2-VL image processor flattens them.
"""

from __future__ import annotations

import torch
from torch import nn

from lola_data.train.config import VLMConfig

_TEXT_OFFSET = 16  # byte b -> token id b + 16; ids below are specials


def qwen_config(cfg: VLMConfig):
    from transformers import Qwen2_5_VLConfig

    vocab = cfg.vocab or 512
    text = {"hidden_size": cfg.hidden, "intermediate_size": cfg.intermediate or 4 * cfg.hidden,
            "num_hidden_layers": cfg.layers, "num_attention_heads": cfg.heads, "num_key_value_heads": cfg.kv_heads,
            "vocab_size": vocab, "max_position_embeddings": 32768, "head_dim": cfg.head_dim,
            "rope_scaling": {"type": "mrope", "mrope_section": _mrope_sections(cfg.head_dim)},
            "bos_token_id": 1, "eos_token_id": 2, "pad_token_id": 0}
    vision = {"depth": 2, "hidden_size": 32, "intermediate_size": 64, "num_heads": 2, "patch_size": 14,
              "spatial_merge_size": 2, "temporal_patch_size": 2, "window_size": 56, "fullatt_block_indexes": [1],
              "out_hidden_size": cfg.hidden} | dict(cfg.vision)
    return Qwen2_5_VLConfig(text_config=text, vision_config=vision, image_token_id=vocab - 1,
                            video_token_id=vocab - 2, vision_start_token_id=vocab - 3, vision_end_token_id=vocab - 4)


def _mrope_sections(head_dim: int) -> list[int]:
    """Qwen2.5-VL splits half the head dim into (temporal, height, width) rope sections: 16/24/24 of 64."""
    half = head_dim // 2
    t = half // 4
    return [t, (half - t) // 2, half - t - (half - t) // 2]


class QwenVLM(nn.Module):
    def __init__(self, cfg: VLMConfig):
        super().__init__()
        from transformers import Qwen2_5_VLForConditionalGeneration

        self.cfg = cfg
        if cfg.pretrained and torch.device("meta") != torch.empty(0).device:
            self.model = Qwen2_5_VLForConditionalGeneration.from_pretrained(cfg.pretrained, torch_dtype=torch.bfloat16)
        else:
            self.model = Qwen2_5_VLForConditionalGeneration(qwen_config(cfg))
        c = self.model.config
        self.num_layers = c.text_config.num_hidden_layers
        self.num_kv_heads = c.text_config.num_key_value_heads
        self.head_dim = c.text_config.hidden_size // c.text_config.num_attention_heads
        if getattr(c.text_config, "head_dim", None):
            self.head_dim = c.text_config.head_dim
        v = c.vision_config
        self.patch, self.merge, self.temporal = v.patch_size, v.spatial_merge_size, v.temporal_patch_size
        self.ids = (c.image_token_id, c.vision_start_token_id, c.vision_end_token_id)

    def _patches(self, img: torch.Tensor) -> tuple[torch.Tensor, tuple[int, int, int]]:
        """uint8 [B, 3, S, S] -> Qwen patches [B, n, 3*T*p*p] and the (t, h, w) grid."""
        b, c, s, _ = img.shape
        p, m, tp = self.patch, self.merge, self.temporal
        grid = s // p // m * m  # patches per side, a multiple of the merge size
        x = img[:, :, :grid * p, :grid * p].float() / 255.0 - 0.5
        x = x[:, None].expand(b, tp, c, grid * p, grid * p)  # one image = tp identical frames
        x = x.reshape(b, tp, c, grid // m, m, p, grid // m, m, p)
        x = x.permute(0, 3, 6, 4, 7, 2, 1, 5, 8)  # (h_block, w_block, h_in, w_in, c, t, p, p)
        return x.reshape(b, grid * grid, c * tp * p * p), (1, grid, grid)

    def forward(self, batch: dict, use_history: bool = True, checkpoint=None):
        images = [batch["images"][:, i] for i in range(batch["images"].shape[1])]
        masks = [batch["image_mask"][:, i] for i in range(len(images))]
        if use_history:
            images += [batch["history"][:, i] for i in range(batch["history"].shape[1])]
            masks += [batch["history_mask"][:, i] for i in range(batch["history"].shape[1])]
        b, device = images[0].shape[0], images[0].device
        image_tok, start, end = self.ids
        pixels, grids, ids, attn = [], [], [], []
        for img, mask in zip(images, masks):
            patches, grid = self._patches(img)
            pixels.append(patches)
            grids.append(grid)
            n_tok = grid[1] * grid[2] // (self.merge ** 2)
            ids.append(torch.tensor([start] + [image_tok] * n_tok + [end], device=device).expand(b, -1))
            attn.append(mask[:, None].expand(b, n_tok + 2))
        text = torch.zeros(b, 32, dtype=torch.long, device=device)
        for i, s in enumerate(batch["instruction"]):
            raw = s.encode("utf-8")[:32]
            text[i, :len(raw)] = torch.tensor(list(raw), device=device) + _TEXT_OFFSET
        ids.append(text)
        attn.append(text > 0)
        input_ids, attention = torch.cat(ids, 1), torch.cat(attn, 1)
        attention = attention | ~attention.any(1, keepdim=True)
        # pixel rows ordered sample by sample, image by image, as the processor would batch them
        pixel_values = torch.cat([p[i] for i in range(b) for p in pixels])
        grid_thw = torch.tensor(grids, device=device).repeat(b, 1)
        out = self.model(input_ids=input_ids, attention_mask=attention.long(), pixel_values=pixel_values,
                         image_grid_thw=grid_thw, use_cache=True)
        cache = out.past_key_values
        kv = [(layer.keys, layer.values) for layer in cache.layers]
        return kv, attention
