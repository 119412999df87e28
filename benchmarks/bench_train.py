"""The tiny LoLA on CPU (docs/training.md): step time and samples/s on the stream, the
overfitting check (the unit test's store and settings), the parameter counts of tiny and
lola-10b, and the tiny Qwen2.5-VL checkpoint as backbone (one process, the unit test's store,
activation checkpointing on).

    .venv/bin/python benchmarks/bench_train.py [--steps 30] [--out build/bench-train] [--only qwen]

Uses the stream benchmark's store (3 cameras 224x224 AV1, generated once under --out) with the
default LoLA sample (25 history frames, 3 views, 16 actions, widths 48), global batch 16.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from lola_data.cache import build_store_cache
from lola_data.stream.bench import spec_text
from lola_data.stream.bench_stores import DATASET, BenchStore, write_store
from lola_data.train.config import load_config
from lola_data.train.report import parameter_report
from lola_data.train.trainer import train

SPEC = spec_text(DATASET, 16)  # the stream benchmark's sample (pretrain.yaml's), global batch 16


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--out", default="build/bench-train")
    ap.add_argument("--only", choices=["qwen"], help="run only the Qwen2.5-VL part")
    a = ap.parse_args()
    out = Path(a.out)
    quiet = lambda *_: None  # noqa: E731
    sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))
    from train_helpers import small_store, tiny
    from train_qwen_checkpoint import qwen_train_config, tiny_qwen_checkpoint

    shutil.rmtree(out / "qwen", ignore_errors=True)
    small, small_spec = small_store(out / "qwen")
    qcfg = replace(qwen_train_config(tiny(steps=a.steps), tiny_qwen_checkpoint()), activation_checkpointing=True)
    qwen = train(qcfg, small, small_spec, out / "qwen" / "run", log=quiet)
    figures = {"qwen_tiny_samples_per_second": round(qwen.samples_per_second, 1),
               "qwen_tiny_loss_first5_last5": [round(float(np.mean(qwen.losses[:5])), 3),
                                               round(float(np.mean(qwen.losses[-5:])), 3)]}
    if a.only == "qwen":
        print(json.dumps(figures, indent=1))
        return
    store = write_store(BenchStore("synthetic", 40, 150), out)
    build_store_cache(store, progress=False)  # a no-op when the cache is fresh
    spec = out / "train.yaml"
    spec.write_text(SPEC)
    cfg = load_config("tiny")
    shutil.rmtree(out / "run", ignore_errors=True)
    run = train(replace(cfg, steps=a.steps, ckpt_every=a.steps), store, spec, out / "run", log=quiet)
    # the overfitting check exactly as tests/test_train_model.py runs it (its store and config)
    shutil.rmtree(out / "overfit", ignore_errors=True)
    small, small_spec = small_store(out / "overfit")
    fit = train(tiny(steps=250, lr=3e-3), small, small_spec, out / "overfit" / "run", overfit=True, log=quiet)
    figures |= {
        "tiny_samples_per_second": round(run.samples_per_second, 1),
        "tiny_seconds_per_step": round(cfg.global_batch / run.samples_per_second, 3),
        "tiny_loss_first5_last5": [round(float(np.mean(run.losses[:5])), 3), round(float(np.mean(run.losses[-5:])), 3)],
        "overfit_loss_first5_last5": [round(float(np.mean(fit.losses[:5])), 3), round(float(np.mean(fit.losses[-5:])), 4)],
        "overfit_ratio": round(float(np.mean(fit.losses[:5]) / np.mean(fit.losses[-5:])), 1),
        "parameters_tiny": parameter_report(cfg.model),
        "parameters_lola_10b": parameter_report(load_config("lola-10b").model),
    }
    print(json.dumps(figures, indent=1))
    (out / "train.json").write_text(json.dumps(figures, indent=2))


if __name__ == "__main__":
    main()
