"""Run by tests/test_train_dist.py and tests/test_train_qwen.py, alone or under torchrun: train the
tiny config (or, with `qwen`, the tiny Qwen2.5-VL checkpoint as backbone and activation
checkpointing on) and leave the checkpoint in OUT.
Usage: train_target.py STORE SPEC OUT STEPS STRATEGY [qwen]"""

import os
import sys
from dataclasses import replace

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from train_helpers import tiny  # noqa: E402
from train_qwen_checkpoint import qwen_train_config, tiny_qwen_checkpoint  # noqa: E402

from lola_data.train.trainer import train  # noqa: E402

store, spec, out, steps, strategy = sys.argv[1:6]
cfg = replace(tiny(steps=int(steps)), strategy=strategy, ckpt_every=2)
if sys.argv[6:] == ["qwen"]:
    cfg = replace(qwen_train_config(cfg, tiny_qwen_checkpoint()), activation_checkpointing=True)
result = train(cfg, store, spec, out, log=lambda *a: print(*a, flush=True))
if int(os.environ.get("RANK", 0)) == 0:  # rank 0 logs the losses; the others' lines would race it to stdout
    print("LOSSES", " ".join(f"{x:.10f}" for x in result.losses), flush=True)
