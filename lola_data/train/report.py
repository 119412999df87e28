"""Parameter counts per component, built on the meta device (no memory, no weights)."""

from __future__ import annotations

import torch

from lola_data.train.config import ModelConfig
from lola_data.train.model import LoLA


def parameter_report(cfg: ModelConfig, views: int = 3, history: int = 25) -> dict[str, int]:
    with torch.device("meta"):
        return LoLA(cfg, views=views, history=history).parameter_report()


def render_report(name: str, report: dict[str, int], tokens=None) -> str:
    lines = [f"{name}: parameters per component"]
    for k, v in report.items():
        lines.append(f"  {k:<18} {v:>15,}  ({v / 1e9:.3f} B)")
    if tokens is not None:  # a qwen_inputs.TokenBudget
        lines.append(f"{name}: tokens per sample in the language model: {tokens.total}")
        for k in ("views", "history", "template"):
            lines.append(f"  {k:<18} {getattr(tokens, k):>15,}")
        lines.append(f"  {'instruction':<18} {tokens.instruction:>15,}  (at most, for planning; never cut)")
        lines.append(f"  {'vision patches':<18} {tokens.vision_patches:>15,}  (the vision encoder's tokens, before the 2x2 merge)")
    return "\n".join(lines)
