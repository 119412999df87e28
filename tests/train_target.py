"""Run by tests/test_train_dist.py and tests/test_train_qwen.py, alone or under torchrun: train the
tiny config (or, with `qwen`, the tiny Qwen2.5-VL checkpoint as backbone and activation
checkpointing on) and leave the checkpoint in OUT. Under torchrun each rank also writes
OUT/sharding-rank<r>.json: how the model the trainer wrapped and its optimizer state really sit
on that rank (observed on the trainer's own objects, which pass through unchanged).
Usage: train_target.py STORE SPEC OUT STEPS STRATEGY [qwen]"""

import json
import os
import sys
from dataclasses import replace
from pathlib import Path

import torch

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from train_helpers import tiny  # noqa: E402
from train_qwen_checkpoint import qwen_train_config, tiny_qwen_checkpoint  # noqa: E402

import lola_data.train.trainer as trainer  # noqa: E402

seen: dict = {}
_wrap = trainer._wrap


def _observed_wrap(*args, **kw):
    seen["model"] = _wrap(*args, **kw)
    return seen["model"]


class _ObservedAdamW(torch.optim.AdamW):
    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        seen["optimizer"] = self


def sharding_facts(model, optimizer) -> dict:
    from torch.distributed.fsdp import FSDPModule
    from torch.distributed.tensor import DTensor

    def local(t):
        return t.to_local() if isinstance(t, DTensor) else t

    params = list(model.parameters())
    moments = [v for state in optimizer.state.values() for k, v in state.items() if k in ("exp_avg", "exp_avg_sq")]
    return {"model_class": type(model).__name__, "fsdp_modules": sum(isinstance(m, FSDPModule) for m in model.modules()),
            "params": len(params), "dtensor_params": sum(isinstance(p, DTensor) for p in params),
            "placements": sorted({str(p.placements) for p in params if isinstance(p, DTensor)}),
            "mesh_sizes": sorted({p.device_mesh.size() for p in params if isinstance(p, DTensor)}),
            "global_numel": sum(p.numel() for p in params), "local_numel": sum(local(p).numel() for p in params),
            "moments": len(moments), "dtensor_moments": sum(isinstance(v, DTensor) for v in moments),
            "moments_global_numel": sum(v.numel() for v in moments),
            "moments_local_numel": sum(local(v).numel() for v in moments)}


trainer._wrap = _observed_wrap
torch.optim.AdamW = _ObservedAdamW  # the trainer builds its optimizer as torch.optim.AdamW
store, spec, out, steps, strategy = sys.argv[1:6]
cfg = replace(tiny(steps=int(steps)), strategy=strategy, ckpt_every=2)
if sys.argv[6:] == ["qwen"]:
    cfg = replace(qwen_train_config(cfg, tiny_qwen_checkpoint()), activation_checkpointing=True)
result = trainer.train(cfg, store, spec, out, log=lambda *a: print(*a, flush=True))
rank = int(os.environ.get("RANK", 0))
if "WORLD_SIZE" in os.environ:
    (Path(out) / f"sharding-rank{rank}.json").write_text(json.dumps(sharding_facts(seen["model"], seen["optimizer"])))
if rank == 0:  # rank 0 logs the losses; the others' lines would race it to stdout
    print("LOSSES", " ".join(f"{x:.10f}" for x in result.losses), flush=True)
