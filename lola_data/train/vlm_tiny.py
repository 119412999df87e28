"""The built-in vision-language backbone: small enough to train on a CPU, the same interface as
the Qwen2.5-VL adapter (per-layer K, V of every token, and which tokens are real).

Tokens: each current view at 224 -> (224/patch)^2 patch tokens; each history frame at 112 ->
(112/patch)^2 tokens; the instruction's UTF-8 bytes (truncated) -> byte embeddings. Learned
type/position embeddings tell them apart. Tokens of masked views, masked history frames and
byte padding are excluded from attention (and reported in the mask).
"""

from __future__ import annotations

import torch
from torch import nn

from lola_data.train.config import VLMConfig
from lola_data.train.layers import Block


def instruction_bytes(texts: list[str], n: int, device) -> torch.Tensor:
    """[B, n] byte ids + 1 (0 = padding)."""
    out = torch.zeros(len(texts), n, dtype=torch.long)
    for i, t in enumerate(texts):
        b = t.encode("utf-8")[:n]
        out[i, :len(b)] = torch.tensor(list(b), dtype=torch.long) + 1
    return out.to(device)


class TinyVLM(nn.Module):
    def __init__(self, cfg: VLMConfig, views: int, history: int):
        super().__init__()
        if cfg.heads * cfg.head_dim != cfg.hidden:
            raise ValueError(f"tiny VLM: heads x head_dim ({cfg.heads} x {cfg.head_dim}) must equal hidden {cfg.hidden}")
        self.cfg = cfg
        self.num_layers, self.num_kv_heads, self.head_dim = cfg.layers, cfg.kv_heads, cfg.head_dim
        self.view_patch = nn.Conv2d(3, cfg.hidden, cfg.patch, stride=cfg.patch)
        self.hist_patch = nn.Conv2d(3, cfg.hidden, cfg.patch, stride=cfg.patch)
        self.view_embed = nn.Parameter(torch.zeros(views, cfg.hidden))
        self.hist_embed = nn.Parameter(torch.zeros(history, cfg.hidden))
        self.byte_embed = nn.Embedding(257, cfg.hidden)
        self.text_pos = nn.Parameter(torch.zeros(cfg.text_tokens, cfg.hidden))
        self.blocks = nn.ModuleList(Block(cfg.hidden, cfg.heads, cfg.kv_heads, cfg.head_dim) for _ in range(cfg.layers))
        nn.init.normal_(self.view_embed, std=0.02)
        nn.init.normal_(self.hist_embed, std=0.02)
        nn.init.normal_(self.text_pos, std=0.02)

    def _patches(self, conv: nn.Conv2d, img: torch.Tensor) -> torch.Tensor:
        x = conv(img.float() / 255.0 - 0.5)  # uint8 stays uint8 until here
        return x.flatten(2).transpose(1, 2)  # [B*, P, hidden]

    def embeddings(self) -> list[nn.Module]:
        return [self.view_patch, self.hist_patch, self.byte_embed]

    def forward(self, batch: dict, use_history: bool = True):
        images, image_mask = batch["images"], batch["image_mask"]
        b, v = images.shape[:2]
        toks = self._patches(self.view_patch, images.flatten(0, 1))
        p = toks.shape[1]
        toks = toks.view(b, v, p, -1) + self.view_embed[None, :, None]
        parts, masks = [toks.flatten(1, 2)], [image_mask[:, :, None].expand(b, v, p).flatten(1)]
        if use_history:
            hist, hmask = batch["history"], batch["history_mask"]
            n = hist.shape[1]
            ht = self._patches(self.hist_patch, hist.flatten(0, 1))
            q = ht.shape[1]
            parts.append((ht.view(b, n, q, -1) + self.hist_embed[None, :, None]).flatten(1, 2))
            masks.append(hmask[:, :, None].expand(b, n, q).flatten(1))
        ids = instruction_bytes(batch["instruction"], self.cfg.text_tokens, images.device)
        parts.append(self.byte_embed(ids) + self.text_pos[None])
        masks.append(ids > 0)
        x, mask = torch.cat(parts, 1), torch.cat(masks, 1)
        mask = mask | ~mask.any(1, keepdim=True)  # a sample with nothing real still attends somewhere
        kv = []
        for block in self.blocks:
            x, layer_kv = block(x, mask)
            kv.append(layer_kv)
        return kv, mask
