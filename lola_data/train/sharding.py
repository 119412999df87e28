"""Per-layer units for FSDP2 and activation checkpointing, the hybrid mesh, and the precision policy.

Units: every Qwen decoder layer, every vision block, every state-transformer and action-expert
block (the same list is checkpointed), and the embeddings (token embedding, vision patch
embedding; the tiny backbone's patch and byte embeddings); the rest (norms, mergers, SALR,
projections) belongs to the root unit.

Precision: master weights, gradients and optimizer states are fp32 whatever dtype a checkpoint
is stored in. On CUDA, compute is bf16: FSDP2 all-gathers bf16 parameters and reduce-scatters
fp32 gradients (`MixedPrecisionPolicy`), and autocast covers the ops outside the units. On CPU
everything is fp32.
"""

from __future__ import annotations

import os
from functools import partial

import torch
from torch import nn


def checkpoint_units(model: nn.Module) -> None:
    """Wrap every unit layer in a non-reentrant activation checkpoint (its forward is recomputed
    in backward; only its input is kept)."""
    from torch.distributed.algorithms._checkpoint.checkpoint_wrapper import (
        CheckpointImpl,
        apply_activation_checkpointing,
        checkpoint_wrapper,
    )

    classes = model.unit_classes()
    apply_activation_checkpointing(model, checkpoint_wrapper_fn=partial(checkpoint_wrapper,
                                                                        checkpoint_impl=CheckpointImpl.NO_REENTRANT),
                                   check_fn=lambda m: isinstance(m, classes))


def layer_units(model: nn.Module) -> list[nn.Module]:
    """The unit layers, outermost module of each (the checkpoint wrapper where there is one)."""
    from torch.distributed.algorithms._checkpoint.checkpoint_wrapper import CheckpointWrapper

    classes = model.unit_classes()
    wrapped = {id(m._checkpoint_wrapped_module) for m in model.modules() if isinstance(m, CheckpointWrapper)}
    return [m for m in model.modules()
            if (isinstance(m, CheckpointWrapper) and isinstance(m._checkpoint_wrapped_module, classes))
            or (isinstance(m, classes) and id(m) not in wrapped)]


def shard_units(model: nn.Module) -> list[nn.Module]:
    return [*model.vlm.embeddings(), *layer_units(model)]


def hybrid_mesh(device: torch.device, world: int):
    """(replicate across nodes, shard within a node); one node: shard over all ranks."""
    from torch.distributed.device_mesh import init_device_mesh

    local = int(os.environ.get("LOCAL_WORLD_SIZE", world))
    nodes = max(1, world // local)
    if nodes > 1:
        return init_device_mesh(device.type, (nodes, local), mesh_dim_names=("replicate", "shard"))
    return init_device_mesh(device.type, (world,), mesh_dim_names=("shard",))


def fsdp(model: nn.Module, device: torch.device, world: int, bf16: bool = True) -> nn.Module:
    from torch.distributed.fsdp import MixedPrecisionPolicy, fully_shard

    mesh = hybrid_mesh(device, world)
    compute = torch.bfloat16 if bf16 and device.type == "cuda" else None  # as autocast: the config's bf16
    policy = MixedPrecisionPolicy(param_dtype=compute, reduce_dtype=torch.float32)
    for unit in shard_units(model):
        fully_shard(unit, mesh=mesh, mp_policy=policy)
    return fully_shard(model, mesh=mesh, mp_policy=policy)


def fsdp_unit_count(model: nn.Module) -> int:
    from torch.distributed.fsdp import FSDPModule

    return sum(isinstance(m, FSDPModule) for m in model.modules())


def autocast(device: torch.device, bf16: bool):
    """bf16 autocast on CUDA (the precision policy), None elsewhere."""
    return torch.autocast("cuda", dtype=torch.bfloat16) if bf16 and device.type == "cuda" else None
