"""Model and training configuration as dataclasses, loadable from YAML (configs/*.yaml)."""

from __future__ import annotations

from dataclasses import MISSING, asdict, dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

import yaml

from lola_data.errors import LolaDataError

CONFIGS = Path(__file__).with_name("configs")


HISTORY_AS = ("video", "images")


@dataclass
class VLMConfig:
    kind: str = "tiny"  # "tiny" (built-in, CPU-trainable) or "qwen2_5_vl" (transformers)
    layers: int = 2  # L
    hidden: int = 64
    heads: int = 4
    kv_heads: int = 2  # N_v (GQA)
    head_dim: int = 16  # H
    patch: int = 32  # tiny: pixels per patch side (224 -> 7x7 tokens per view, 112 -> 3x3 per history frame)
    text_tokens: int = 32  # tiny: bytes of the instruction kept; qwen2_5_vl: instruction tokens the memory plan assumes
    intermediate: int | None = None  # qwen2_5_vl: MLP width of the language model
    vocab: int | None = None  # qwen2_5_vl: vocabulary size
    pretrained: str | None = None  # qwen2_5_vl: a hub id or checkpoint directory (--vlm); None = sizes only (meta)
    history_as: str = "video"  # qwen2_5_vl: the history as one video or as separate images
    vision: dict = field(default_factory=dict)  # qwen2_5_vl: Qwen2_5_VLVisionConfig fields


@dataclass
class StateConfig:
    layers: int = 2  # equals the VLM's L: one SALR per VLM layer
    hidden: int = 64
    heads: int = 4  # N_s (query heads of Q_r), each of the VLM's head_dim H
    tokens: int = 4  # the state vector is projected to this many tokens


@dataclass
class ActionConfig:
    layers: int = 2  # M
    hidden: int = 64
    heads: int = 4
    kv_heads: int = 2  # N_a: heads of K^a, V^a produced by SALR
    horizon: int = 16
    dim: int = 48  # padded action width (the spec's action_width)


@dataclass
class ModelConfig:
    vlm: VLMConfig = field(default_factory=VLMConfig)
    state: StateConfig = field(default_factory=StateConfig)
    action: ActionConfig = field(default_factory=ActionConfig)
    state_dim: int = 48  # padded state width (the spec's state_width)
    salr: bool = True  # False: the ablation's MLP head adapter
    history: bool = True  # False: the ablation without history frames
    use_state: bool = True  # False: the "w/o state" ablation (the state transformer sees no state)
    freeze_vlm: bool = False


@dataclass
class TrainConfig:
    model: ModelConfig = field(default_factory=ModelConfig)
    steps: int = 60
    global_batch: int = 16
    micro_batch: int | None = None  # per-rank micro batch; None = the whole rank batch (no accumulation)
    lr: float = 3e-4
    min_lr_ratio: float = 0.1
    warmup: int = 5
    weight_decay: float = 0.01
    betas: tuple[float, float] = (0.9, 0.999)
    grad_clip: float = 1.0
    strategy: str = "ddp"  # "ddp" or "fsdp" (hybrid sharding: shard in a node, replicate across)
    activation_checkpointing: bool = False
    bf16: bool = True  # autocast where the device supports it (CUDA)
    euler_steps: int = 10
    seed: int | None = None  # None: the mixture spec's seed, as `mix` takes it
    num_workers: int = 0
    log_every: int = 5
    ckpt_every: int = 20


def _build(cls, data: dict, where: str):
    known = {f.name: f for f in fields(cls)}
    kwargs = {}
    for k, v in (data or {}).items():
        if k not in known:
            raise LolaDataError(f"{where}: unknown field {k!r} (known: {', '.join(known)})")
        factory = known[k].default_factory
        proto = factory() if factory is not MISSING else None
        kwargs[k] = _build(type(proto), v, f"{where}.{k}") if is_dataclass(proto) and isinstance(v, dict) else v
    if "betas" in kwargs:
        kwargs["betas"] = tuple(kwargs["betas"])
    return cls(**kwargs)


def load_config(name_or_path: str) -> TrainConfig:
    """`tiny`, `lola-10b` (configs/<name>.yaml) or a path to a YAML file."""
    path = Path(name_or_path)
    if not path.exists():
        path = CONFIGS / f"{name_or_path}.yaml"
    if not path.exists():
        known = ", ".join(p.stem for p in sorted(CONFIGS.glob("*.yaml")))
        raise LolaDataError(f"no training config {name_or_path!r} (known: {known}, or a YAML path)")
    cfg = _build(TrainConfig, yaml.safe_load(path.read_text()) or {}, str(path))
    if cfg.model.vlm.history_as not in HISTORY_AS:  # the memory plan reads it too, not only the processor
        raise LolaDataError(f"{path}: model.vlm.history_as: one of {', '.join(HISTORY_AS)}, "
                            f"not {cfg.model.vlm.history_as!r}")
    return cfg


def to_dict(cfg: Any) -> dict:
    return asdict(cfg)
