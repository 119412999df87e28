"""A small store and a tiny LoLA config matched to its sample (for the trainer tests)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from lola_data.train.config import TrainConfig, load_config
from stream_helpers import spec_text, two_dataset_store

HORIZON, ACTION_DIM, STATE_DIM = 8, 4, 6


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


