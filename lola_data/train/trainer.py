"""The training loop, top to bottom (nanoGPT style). `lola-data train` and torchrun both land here.

    torchrun --nproc_per_node 8 -m lola_data.cli train --config lola-10b --store STORE \
        --spec mixtures/pretrain.yaml --out runs/lola

Data comes only from `make_dataloader` (rank slice of each global batch). The global batch is
split into micro-batches per rank for gradient accumulation. Loss normalization uses the
global count of real action entries, so any ranks x micro-batch layout gives the gradient of
the same global mean. Flow time and noise are drawn per sample from (seed, global index), so
resumed and re-sharded runs draw the same numbers. Checkpoints hold model, optimizer,
schedule, step and the stream's state.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections import Counter
from contextlib import nullcontext
from dataclasses import dataclass, field, replace
from pathlib import Path

import torch
import torch.distributed as dist
from torch import nn

from lola_data.errors import LolaDataError
from lola_data.store.crash_points import crash_point
from lola_data.stream import make_dataloader
from lola_data.stream.audit import FillAudit, render_audit
from lola_data.train.config import TrainConfig, to_dict
from lola_data.train.model import LoLA, draw_noise
from lola_data.train.sharding import autocast as amp

AUDIT_BATCHES = 4  # the fill audit of this many first batches is logged


@dataclass
class RunResult:
    out: Path
    steps: int
    losses: list[float] = field(default_factory=list)
    samples_per_second: float = 0.0
    dataset_counts: dict = field(default_factory=dict)


def _setup_distributed() -> tuple[int, int, torch.device]:
    world = int(os.environ.get("WORLD_SIZE", 1))
    # under torchrun even one process joins a group, so FSDP2 (and its precision policy) runs on one GPU
    if (world > 1 or "TORCHELASTIC_RUN_ID" in os.environ) and not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    rank = dist.get_rank() if dist.is_initialized() else 0
    if torch.cuda.is_available():
        local = int(os.environ.get("LOCAL_RANK", 0))
        torch.cuda.set_device(local)
        return rank, world, torch.device("cuda", local)
    return rank, world, torch.device("cpu")


def _all_sum(x: torch.Tensor) -> torch.Tensor:
    if dist.is_initialized():
        dist.all_reduce(x)
    return x


def _wrap(model: nn.Module, cfg: TrainConfig, device: torch.device, world: int) -> nn.Module:
    if not dist.is_initialized():
        return model
    if cfg.strategy == "ddp":
        from torch.nn.parallel import DistributedDataParallel as DDP

        # the last VLM layer's attention output and MLP feed nothing (only every layer's K, V are used)
        return DDP(model, device_ids=[device.index] if device.type == "cuda" else None, find_unused_parameters=True)
    if cfg.strategy == "fsdp":
        from lola_data.train.sharding import fsdp

        return fsdp(model, device, world, cfg.bf16)
    raise LolaDataError(f"unknown strategy {cfg.strategy!r} (ddp or fsdp)")


def _lr(cfg: TrainConfig, step: int) -> float:
    """Linear warmup, then cosine decay to min_lr_ratio x lr at the last step."""
    if step < cfg.warmup:
        return cfg.lr * (step + 1) / cfg.warmup
    progress = min(1.0, (step - cfg.warmup) / max(1, cfg.steps - cfg.warmup))
    return cfg.lr * (cfg.min_lr_ratio + (1 - cfg.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * progress)))


def _to(batch: dict, device: torch.device) -> dict:
    return {k: (v.to(device, non_blocking=True) if isinstance(v, torch.Tensor) else v) for k, v in batch.items()}


def _micro(batch: dict, size: int) -> list[dict]:
    n = len(batch["instruction"])
    return [{k: v[i:i + size] for k, v in batch.items()} for i in range(0, n, size)]


def _full(strict: bool = True):
    """Full (unsharded, CPU) state dicts, whatever the wrapper: plain, DDP or FSDP2."""
    from torch.distributed.checkpoint.state_dict import StateDictOptions

    return StateDictOptions(full_state_dict=True, cpu_offload=True, strict=strict)


def save_checkpoint(path: Path, model: nn.Module, opt, step: int, loader_state: dict, losses: list[float],
                    rank: int, *, schedule: dict | None = None, lrs: list[float] | None = None) -> None:
    """Called on every rank (gathering FSDP shards is collective); rank 0 writes, atomically."""
    from torch.distributed.checkpoint.state_dict import get_model_state_dict, get_optimizer_state_dict

    state = {"model": get_model_state_dict(model, options=_full()),
             "optimizer": get_optimizer_state_dict(model, opt, options=_full()),
             "step": step, "data": loader_state, "losses": losses, "schedule": schedule, "lrs": lrs or []}
    if rank == 0:
        tmp = path.with_suffix(".tmp")
        torch.save(state, tmp)
        os.replace(tmp, path)  # a crash leaves the previous checkpoint intact
        crash_point("train.checkpoint_saved")


def _read_checkpoint(path: Path, hint: str = "") -> dict:
    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # pickle and zip errors of a damaged file come in many types
        raise LolaDataError(f"{path}: not a readable checkpoint ({type(exc).__name__}){hint}") from exc


def _check_matches(path: Path, model: nn.Module, state: dict) -> None:
    """One line naming the first differing tensors, instead of torch's list of every mismatch."""
    own = {k.removeprefix("module."): v for k, v in model.state_dict().items()}  # DDP's prefix; DTensor shapes are global
    wrong = [f"{k} {tuple(v.shape)} (run: {tuple(state[k].shape)})" for k, v in own.items()
             if k in state and state[k].shape != v.shape]
    missing, extra = sorted(own.keys() - state.keys()), sorted(state.keys() - own.keys())
    if wrong or missing or extra:
        detail = "; ".join(x for x in (f"shapes differ: {', '.join(wrong[:3])}" if wrong else "",
                                       f"missing: {', '.join(missing[:3])}" if missing else "",
                                       f"unexpected: {', '.join(extra[:3])}" if extra else "") if x)
        raise LolaDataError(f"{path}: the run's model does not match this config ({detail})")


def load_checkpoint(path: Path, model: nn.Module, opt) -> dict:
    from torch.distributed.checkpoint.state_dict import set_model_state_dict, set_optimizer_state_dict

    ckpt = _read_checkpoint(path, "; remove it or pass --fresh")
    _check_matches(path, model, {k.removeprefix("module."): v for k, v in ckpt["model"].items()})
    set_model_state_dict(model, ckpt["model"], options=_full())
    # parameters that never got a gradient (the last VLM layer's outputs feed nothing) have no
    # optimizer state in the checkpoint, exactly as in the run that wrote it
    set_optimizer_state_dict(model, opt, ckpt["optimizer"], options=_full(strict=False))
    return ckpt


def schedule_of(cfg: TrainConfig) -> dict:
    """What fixes every step's learning rate: the cosine is planned over `steps`, so a run's length
    is part of its schedule."""
    return {"steps": cfg.steps, "warmup": cfg.warmup, "lr": cfg.lr, "min_lr_ratio": cfg.min_lr_ratio}


def check_schedule(path: Path, saved: dict | None, cfg: TrainConfig, out: Path) -> None:
    """A resume keeps the run's schedule, or is refused. Rejected: re-planning the cosine over the
    new --steps on resume (what training did before): 10 steps, then resumed to 20, took other
    rates than a 20-step run from the start, with nothing in the log to say so."""
    if saved is None:
        raise LolaDataError(f"{path}: records no learning-rate schedule (written by an older lola-data), so a "
                            f"resume cannot keep it; start over with --fresh")
    wanted = schedule_of(cfg)
    changed = [k for k in wanted if saved.get(k) != wanted[k]]
    if not changed:
        return
    what = ", ".join(f"{k} {saved.get(k)} -> {wanted[k]}" for k in changed)
    way = (f"pass --steps {saved['steps']} to finish it, " if changed == ["steps"] else "")
    raise LolaDataError(f"{path}: resuming would change the run's learning-rate schedule ({what}), and its "
                        f"steps would not train as one run of that length from the start; {way}start over with "
                        f"train --fresh, or train a new run from its weights: --init-from {out} --out NEW_RUN")


def init_from(model: nn.Module, run: str | Path) -> None:
    """Weights of a LoLA run (its checkpoint.pt), not its optimizer, schedule or data state."""
    path = Path(run) / "checkpoint.pt" if Path(run).is_dir() else Path(run)
    if not path.exists():
        raise LolaDataError(f"{path}: no checkpoint to initialize from")
    state = {k.removeprefix("module."): v for k, v in _read_checkpoint(path)["model"].items()}
    _check_matches(path, model, state)
    model.load_state_dict(state)


def train(cfg: TrainConfig, store: str | Path, spec: str | Path, out: str | Path, *, resume: bool = True,
          overfit: bool = False, allow_missing: bool = False, init: str | Path | None = None,
          log=print) -> RunResult:
    owns_group = not dist.is_initialized()
    world = dist.get_world_size() if dist.is_initialized() else int(os.environ.get("WORLD_SIZE", 1))
    if cfg.global_batch % world:  # before joining a group: every rank stops alike, none waits for the others
        raise LolaDataError(f"global batch {cfg.global_batch} (--batch-size or the config's global_batch) does not "
                            f"divide by the world size {world}: each rank trains on an equal share; "
                            f"use a multiple of {world}")
    rank, world, device = _setup_distributed()
    out = Path(out)
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
    loader = make_dataloader(store, spec, cfg.global_batch, rank=rank, world_size=world,
                             num_workers=cfg.num_workers, seed=cfg.seed, allow_missing=allow_missing)
    # mix's rule: the seed is the spec's unless one is given; it also seeds the weights and the flow noise
    cfg = replace(cfg, seed=loader.plan.seed)
    torch.manual_seed(cfg.seed)  # identical initial weights on every rank
    if rank == 0 and loader.plan.mixture.warning:
        print(f"lola-data: warning: {loader.plan.mixture.warning}", file=sys.stderr)
    sample = loader.plan.spec.sample
    if (sample.action_horizon, sample.action_width, sample.state_width) != \
            (cfg.model.action.horizon, cfg.model.action.dim, cfg.model.state_dim):
        raise LolaDataError(f"{spec}: the sample's action horizon/width and state width "
                            f"({sample.action_horizon}, {sample.action_width}, {sample.state_width}) differ from the "
                            f"model's ({cfg.model.action.horizon}, {cfg.model.action.dim}, {cfg.model.state_dim})")
    model = LoLA(cfg.model, views=len(sample.views), history=sample.history_frames,
                 activation_checkpointing=cfg.activation_checkpointing)
    ckpt_path = out / "checkpoint.pt"
    if init is not None and not (resume and ckpt_path.exists()):  # a resumed fine-tune continues its own run
        init_from(model, init)
        log(f"initialized the model from {init}")
    model = _wrap(model.to(device), cfg, device, world)
    if cfg.strategy == "fsdp" and dist.is_initialized() and rank == 0:
        from lola_data.train.sharding import fsdp_unit_count

        log(f"fsdp: {fsdp_unit_count(model)} units")
    params = [p for p in model.parameters() if p.requires_grad]
    decay = [p for p in params if p.ndim >= 2]
    no_decay = [p for p in params if p.ndim < 2]
    opt = torch.optim.AdamW([{"params": decay, "weight_decay": cfg.weight_decay},
                             {"params": no_decay, "weight_decay": 0.0}], lr=cfg.lr, betas=cfg.betas)
    step, losses, lrs = 0, [], []
    if resume and ckpt_path.exists():
        ckpt = load_checkpoint(ckpt_path, model, opt)
        check_schedule(ckpt_path, ckpt.get("schedule"), cfg, out)
        step, losses, lrs = ckpt["step"], ckpt["losses"], ckpt.get("lrs", [])
        loader.load_state_dict(ckpt["data"])
        log(f"resumed from {ckpt_path} at step {step}")
    per_rank = cfg.global_batch // world
    micro = cfg.micro_batch or per_rank
    autocast = amp(device, cfg.bf16)
    counts: Counter = Counter()
    fixed = None
    t0, seen = time.perf_counter(), 0
    audit = FillAudit(loader.plan.assembler.sources, loader.plan.spec.sample.views) if rank == 0 else None
    audited = 0
    for batch in loader:
        if step >= cfg.steps:
            break
        if overfit:  # the same first batch every step (the overfitting check)
            fixed = fixed or batch
            batch = fixed
        counts.update(batch["dataset"])
        if audit is not None:  # what the first batches really held, before the run is days old
            audit.add(batch)
            audited += 1
            if audited == AUDIT_BATCHES:
                log(render_audit(audit.to_json()))
                audit = None
        batch = _to(batch, device)
        lrs.append(_lr(cfg, step))
        for g in opt.param_groups:
            g["lr"] = lrs[-1]
        n_real = _all_sum(batch["action_mask"].sum().float().clone())  # global count: exact global mean
        total = torch.zeros((), device=device)
        chunks = _micro(batch, micro)
        for i, mb in enumerate(chunks):
            noise, t = draw_noise(mb["global_index"].cpu(), cfg.seed, step, cfg.model.action.horizon,
                                  cfg.model.action.dim)
            sync = getattr(model, "no_sync", None) if i < len(chunks) - 1 else None
            with (sync() if sync else nullcontext()), (autocast or nullcontext()):
                err, _ = model(mb, noise.to(device), t.to(device))
                loss = err * world / n_real.clamp(min=1)
            loss.backward()
            total += err.detach()
        if cfg.grad_clip:
            torch.nn.utils.clip_grad_norm_(params, cfg.grad_clip)
        opt.step()
        opt.zero_grad(set_to_none=True)
        step += 1
        seen += cfg.global_batch
        losses.append(float(_all_sum(total) / n_real.clamp(min=1)))
        if rank == 0 and (step % cfg.log_every == 0 or step == cfg.steps):
            sps = seen / (time.perf_counter() - t0)
            log(f"step {step:6d}  loss {losses[-1]:.4f}  lr {_lr(cfg, step - 1):.2e}  {sps:7.1f} samples/s  "
                f"datasets {dict(counts.most_common(4))}")
        if step % cfg.ckpt_every == 0 or step == cfg.steps:
            save_checkpoint(ckpt_path, model, opt, step, loader.state_dict(), losses, rank,
                            schedule=schedule_of(cfg), lrs=lrs)
    result = RunResult(out, step, losses, seen / max(time.perf_counter() - t0, 1e-9), dict(counts))
    if rank == 0:
        (out / "train_log.json").write_text(json.dumps({"config": to_dict(cfg), "losses": losses, "lrs": lrs,
                                                        "steps": step,
                                                        "samples_per_second": result.samples_per_second,
                                                        "dataset_counts": result.dataset_counts}, indent=1))
        plot_losses(losses, out / "loss.png", cfg)
    if owns_group and dist.is_initialized():  # a group this run created ends with it, on every rank together
        dist.barrier()
        dist.destroy_process_group()
    return result


def plot_losses(losses: list[float], path: Path, cfg: TrainConfig) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.plot(range(1, len(losses) + 1), losses)
    ax.set_yscale("log")
    from matplotlib.ticker import LogFormatter

    for axis_formatter in (ax.yaxis.set_major_formatter, ax.yaxis.set_minor_formatter):
        axis_formatter(LogFormatter(labelOnlyBase=False))  # plain numbers ("6"), not "6x10^0"
    ax.set_xlabel("step")
    ax.set_ylabel("flow-matching loss (log scale)")
    ax.set_title(f"LoLA {cfg.model.vlm.kind}: {len(losses)} steps, global batch {cfg.global_batch}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
