"""Whether a run fits: per-GPU memory of the real module tree (built on the meta device) under the
trainer's sharding, precision and checkpointing, and the largest micro-batch that fits.

The estimate is analytical, from the module tree's parameter counts and the token budget:
- sharded state (FSDP2, sharded over the GPUs of a node, replicated across nodes): fp32
  parameters, fp32 gradients and AdamW's two fp32 moments of the trainable parameters, / GPUs per node;
- working copies: the bf16 all-gather of the unit in use and of the one prefetched, the root
  unit's parameters, and one unit's gradient before its fp32 reduce-scatter;
- activations with checkpointing on every layer (bf16): each checkpointed layer's input; every
  text layer's K, V (SALR reads them); SALR's expanded K*, V* (4 tensors of [B, N_s·N_v, T, H] per
  layer, not checkpointed); K^a, V^a; plus twice the largest single layer's full activations
  (recompute and its backward). Attention is taken as O(T) (flash / memory-efficient SDPA).
- a fixed reserve (CUDA context, NCCL buffers, cuBLAS workspace) and a fragmentation margin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from lola_data.train.config import TrainConfig
from lola_data.train.qwen_inputs import PixelSpec, TokenBudget, budget

GiB = 1 << 30
BF16, FP32 = 2, 4
RESERVE = 3 * GiB  # CUDA context, NCCL buffers, cuBLAS workspace
FRAGMENTATION = 0.10  # of everything else, the caching allocator's slack
QWEN_TEMPLATE_TOKENS = 19  # SYSTEM + ASSISTANT of qwen_inputs.py under the Qwen2.5 tokenizer


@dataclass(frozen=True)
class Layout:
    views: int = 3
    history: int = 25
    image_size: int = 224
    history_size: int = 112


def parse_bytes(text: str) -> int:
    units = {"gib": GiB, "gb": 10 ** 9, "mib": 1 << 20, "mb": 10 ** 6}
    t = text.strip().lower()
    for suffix, scale in units.items():
        if t.endswith(suffix):
            return int(float(t[:-len(suffix)]) * scale)
    return int(t)


def token_budget(cfg: TrainConfig, layout: Layout = Layout()) -> TokenBudget:
    v = cfg.model.vlm.vision
    pix = PixelSpec((0.0,) * 3, (1.0,) * 3, 1.0, v.get("patch_size", 14), v.get("spatial_merge_size", 2),
                    v.get("temporal_patch_size", 2), 56 * 56, 28 * 28 * 1280)
    history = layout.history if cfg.model.history else 0
    return budget(pix, layout.views, history, layout.image_size, layout.history_size, cfg.model.vlm.history_as,
                  QWEN_TEMPLATE_TOKENS, cfg.model.vlm.text_tokens)


def _meta_model(cfg: TrainConfig, layout: Layout):
    from lola_data.train.model import LoLA

    with torch.device("meta"):
        return LoLA(cfg.model, views=layout.views, history=layout.history)


def _numel(module) -> int:
    return sum(p.numel() for p in module.parameters())


@dataclass
class MemoryPlan:
    gpus: int
    per_node: int
    gpu_memory: int
    rank_batch: int
    lines: list[tuple[str, int]]  # (item, bytes) at the configured micro-batch
    micro: int
    largest_fit: int

    def render(self, name: str, tokens: TokenBudget) -> str:
        out = [f"{name}: memory per GPU, {self.gpus} GPUs ({self.gpus // self.per_node} nodes x {self.per_node}), "
               f"{self.gpu_memory / GiB:.0f} GiB each; rank batch {self.rank_batch}, micro-batch {self.micro}",
               f"  tokens per sample: {tokens.total} in the language model (views {tokens.views}, history "
               f"{tokens.history}, template {tokens.template}, instruction <= {tokens.instruction}); "
               f"{tokens.vision_patches} vision-encoder patches"]
        out += [f"  {item:<58} {size / GiB:8.2f} GiB" for item, size in self.lines]
        total = sum(size for _, size in self.lines)
        verdict = "fits" if total <= self.gpu_memory else "does NOT fit"
        out.append(f"  {'total':<58} {total / GiB:8.2f} GiB  ({verdict})")
        out.append(f"  largest micro-batch that fits: {self.largest_fit}"
                   + (f" ({math.ceil(self.rank_batch / self.largest_fit)} accumulation steps for the rank batch)"
                      if self.largest_fit else ""))
        return "\n".join(out)


def memory_plan(cfg: TrainConfig, gpus: int, per_node: int, gpu_memory: int, layout: Layout = Layout()) -> MemoryPlan:
    from lola_data.train.sharding import shard_units

    model = _meta_model(cfg, layout)
    m, vlm, vis = cfg.model, cfg.model.vlm, cfg.model.vlm.vision
    shard = min(per_node, gpus)
    total = _numel(model)
    trainable = total - (_numel(model.vlm) if m.freeze_vlm else 0)
    units = [_numel(u) for u in shard_units(model)]
    root = total - sum(units)
    tokens = token_budget(cfg, layout)
    t, patches = tokens.total, tokens.vision_patches
    d, f, kvh = vlm.hidden, vlm.intermediate or 4 * vlm.hidden, vlm.kv_heads * vlm.head_dim
    dv, fv = vis.get("hidden_size", 1280), vis.get("intermediate_size", 3420)
    s, a = m.state, m.action

    def per_sample() -> list[tuple[str, int]]:
        inputs = (vlm.layers * t * d + vis.get("depth", 32) * patches * dv
                  + s.layers * s.tokens * s.hidden + a.layers * a.horizon * a.hidden) * BF16
        kv = vlm.layers * 2 * t * kvh * BF16
        salr = vlm.layers * 4 * m.state.heads * vlm.kv_heads * t * vlm.head_dim * BF16 if m.salr else 0
        adapted = a.layers * 2 * a.kv_heads * t * vlm.head_dim * BF16
        text_layer = t * (BF16 * (10 * d + 3 * kvh + 4 * f) + 2 * FP32 * d)  # fp32 inside the RMSNorms
        vision_block = patches * (BF16 * (13 * dv + 4 * fv) + 2 * FP32 * dv)
        return [("activations: checkpointed layer inputs", inputs), ("activations: K, V of every text layer", kv),
                ("activations: SALR K*, V* (every layer)", salr), ("activations: K^a, V^a", adapted),
                ("activations: one layer recomputed + its backward", 2 * max(text_layer, vision_block))]

    fixed = [("parameters (fp32 shard)", FP32 * total // shard),
             ("gradients (fp32 shard)", FP32 * trainable // shard),
             ("optimizer: AdamW moments (fp32 shard)", 2 * FP32 * trainable // shard),
             ("working: 2 gathered units (bf16) + root unit", BF16 * (2 * max(units) + root)),
             ("working: one unit's gradient before reduce-scatter", (BF16 + FP32) * max(units))]

    def lines(b: int) -> list[tuple[str, int]]:
        rows = fixed + [(k, v * b) for k, v in per_sample()]
        used = sum(v for _, v in rows)
        return rows + [("reserve: CUDA context, NCCL, cuBLAS workspace", RESERVE),
                       (f"fragmentation margin ({FRAGMENTATION:.0%})", int(FRAGMENTATION * used))]

    rank_batch = cfg.global_batch // gpus
    micro = cfg.micro_batch or rank_batch
    fit = 0
    for b in range(1, max(rank_batch, 1) + 1):
        if sum(v for _, v in lines(b)) > gpu_memory:
            break
        fit = b
    return MemoryPlan(gpus, shard, gpu_memory, rank_batch, lines(micro), micro, fit)
