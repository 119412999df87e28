"""The memory plan's activation estimate against CUDA's allocator, on one GPU (run by
benchmarks/gpu_check.sh): lola-10b at its real widths with fewer layers, bf16 compute,
activation checkpointing on every layer, a synthetic batch of the default sample.

    .venv/bin/python benchmarks/gpu_memory.py [--layers 2] [--micro 2 4]

Prints, per micro-batch, the measured peak minus the resident weights and gradients, the
plan's activation rows for the same module tree, and the per-sample slope of both.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import torch

from lola_data.train.config import load_config
from lola_data.train.model import LoLA, draw_noise
from lola_data.train.plan import GiB, memory_plan

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
from train_qwen_checkpoint import tiny_qwen_checkpoint  # noqa: E402


def reduced(layers: int):
    cfg = load_config("lola-10b")
    m = cfg.model
    vision = dict(m.vlm.vision, depth=layers, fullatt_block_indexes=[layers - 1])
    vlm = replace(m.vlm, layers=layers, vision=vision, pretrained=None)
    return replace(cfg, model=replace(m, vlm=vlm, state=replace(m.state, layers=layers),
                                      action=replace(m.action, layers=layers)), activation_checkpointing=True)


def batch(b: int, device) -> dict:
    g = torch.Generator().manual_seed(0)
    return {"images": torch.randint(0, 256, (b, 3, 3, 224, 224), dtype=torch.uint8, generator=g).to(device),
            "image_mask": torch.ones(b, 3, dtype=torch.bool, device=device),
            "history": torch.randint(0, 256, (b, 25, 3, 112, 112), dtype=torch.uint8, generator=g).to(device),
            "history_mask": torch.ones(b, 25, dtype=torch.bool, device=device),
            "history_dt": (torch.arange(25, dtype=torch.float32) * 0.1 - 2.4).expand(b, -1).to(device),
            "state": torch.randn(b, 48, generator=g).to(device), "state_mask": torch.ones(b, 48, dtype=torch.bool, device=device),
            "actions": torch.randn(b, 16, 48, generator=g).to(device),
            "action_mask": torch.ones(b, 16, 48, dtype=torch.bool, device=device),
            "instruction": ["pick up the red block and put it in the bowl on the left of the table then open the drawer"] * b,
            "global_index": torch.arange(b)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layers", type=int, default=2)
    ap.add_argument("--micro", type=int, nargs="+", default=[2, 4])
    ap.add_argument("--device", default="cuda", help="cpu: a dry run of the same code (no memory figures)")
    a = ap.parse_args()
    from transformers import AutoImageProcessor, AutoTokenizer

    from lola_data.train.vlm_qwen import _inputs

    device = torch.device(a.device)
    cuda = device.type == "cuda"
    cfg = reduced(a.layers)
    model = LoLA(cfg.model, views=3, history=25, activation_checkpointing=True)
    ckpt = tiny_qwen_checkpoint()  # its tokenizer and processor; ids fall inside the 7B vocabulary
    model.vlm.inputs = _inputs(cfg.model.vlm, model.vlm.model, AutoTokenizer.from_pretrained(ckpt),
                               AutoImageProcessor.from_pretrained(ckpt))
    model = model.to(device, torch.bfloat16)  # bf16 weights, as FSDP2's policy gathers them: no autocast copies
    figures = {}
    for b in a.micro:
        x = batch(b, device)
        noise, t = draw_noise(x["global_index"], 0, 0, 16, 48)
        noise, t = noise.to(device), t.to(device)
        for p in model.parameters():
            p.grad = torch.zeros_like(p)
        if cuda:
            torch.cuda.synchronize()
            torch.cuda.reset_peak_memory_stats()
        resident = torch.cuda.memory_allocated() if cuda else 0
        with torch.autocast(device.type, dtype=torch.bfloat16):
            err, _ = model(x, noise, t)
        err.float().backward()
        if not cuda:
            print(f"micro-batch {b}: dry run on {device}, loss sum {float(err.detach()):.3f}")
            continue
        torch.cuda.synchronize()
        measured = torch.cuda.max_memory_allocated() - resident
        plan = memory_plan(replace(cfg, global_batch=b, micro_batch=b), 1, 1, 80 * GiB)
        planned = sum(v for k, v in plan.lines if k.startswith("activations"))
        figures[b] = {"measured_GiB": round(measured / GiB, 3), "plan_GiB": round(planned / GiB, 3)}
        print(f"micro-batch {b}: measured {measured / GiB:.3f} GiB, plan {planned / GiB:.3f} GiB", flush=True)
    if len(a.micro) > 1 and cuda:
        lo, hi = a.micro[0], a.micro[-1]
        slope = {k: round((figures[hi][k] - figures[lo][k]) / (hi - lo), 4) for k in ("measured_GiB", "plan_GiB")}
        print(f"per sample: measured {slope['measured_GiB']} GiB, plan {slope['plan_GiB']} GiB ({a.layers} layers)")
        figures["per_sample"] = slope
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
