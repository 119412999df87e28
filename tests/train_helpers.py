"""A small store and a tiny LoLA config matched to its sample (for the trainer tests)."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

from lola_data.train.config import TrainConfig, load_config
from stream_helpers import spec_text, two_dataset_store

HORIZON, ACTION_DIM, STATE_DIM = 8, 4, 6
TARGET = str(Path(__file__).with_name("train_target.py"))


def tiny(steps: int = 20, **over) -> TrainConfig:
    cfg = load_config("tiny")
    model = replace(cfg.model, state_dim=STATE_DIM,
                    action=replace(cfg.model.action, horizon=HORIZON, dim=ACTION_DIM))
    return replace(cfg, model=model, steps=steps, global_batch=8, warmup=2, log_every=1000, ckpt_every=4, **over)


def small_store(root: Path) -> tuple[Path, Path]:
    store = two_dataset_store(root)
    spec = root / "spec.yaml"
    spec.write_text(spec_text([{"name": "arm", "weight": 2}, {"name": "duo", "weight": 1}]))
    return store, spec


def store_and_batch(root: Path) -> tuple[Path, Path, dict]:
    """The small store, its spec, and the first global batch of 8 its stream assembles."""
    from lola_data.stream import StreamPlan

    store, spec = small_store(root)
    plan = StreamPlan(store, spec, 8)
    return store, spec, plan.assembler.batch(plan.schedule.rows(0))


def run_target(args: list[str], nproc: int = 1) -> str:
    """train_target.py alone, or under torchrun on a free port (`--standalone`); its stdout."""
    cmd = [sys.executable, TARGET, *args] if nproc == 1 else \
        [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", str(nproc), TARGET, *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout
