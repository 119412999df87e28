"""The streaming PyTorch side: an IterableDataset of whole device batches and a DataLoader
wrapper whose state is the step number.

`make_dataloader(store, spec, global_batch_size, rank, world_size, num_workers, seed,
start_step)` -> `LolaDataLoader`. Rank r of W gets slice r of every global batch; worker w of
n builds steps start+w, start+w+n, ..., which torch's DataLoader hands out round-robin, so
the main process sees steps in order whatever the worker count. `state_dict()` is the next
step plus what identifies the stream (seed, spec fingerprint, global batch); the loader counts
delivered batches itself, so read-ahead never leaks into a checkpoint.

Batches come from a bounded pool of reused storages (stream/buffers.py): in-process the pool
sees when the consumer has dropped a tensor; with workers the loader reports it back through a
shared flag table before taking each next batch. The small tensors reach the consumer as copies
of their own, the pixels as the pooled storages themselves. A worker that dies is a one-line
error naming it, not torch's traceback.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterator

import torch
from torch.utils.data import DataLoader, IterableDataset, get_worker_info

from lola_data.errors import LolaDataError, rebuilt
from lola_data.mixture.bind import BoundMixture, bind
from lola_data.mixture.filters import filter_mixture
from lola_data.mixture.schedule import Schedule
from lola_data.mixture.spec import MixtureSpec, load_spec
from lola_data.stream.assemble import Assembler
from lola_data.stream.buffers import BatchPool, Returns, ReturnTable, copy_small
from lola_data.stream.source import DatasetSource
from lola_data.stream.workers import quiet_hand_over, surviving


class StreamPlan:
    """Spec + store + seed + global batch: the schedule and the assembler, built lazily per process."""

    def __init__(self, store: str | Path, spec: MixtureSpec | str | Path, global_batch_size: int | None = None,
                 seed: int | None = None, allow_missing: bool = False):
        self.spec = spec if isinstance(spec, MixtureSpec) else load_spec(spec)
        self.mixture: BoundMixture = bind(self.spec, store, allow_missing=allow_missing)
        self.global_batch = int(global_batch_size or self.spec.batch_size)
        self.seed = self.spec.seed if seed is None else int(seed)
        weights = [m.target for m in self.mixture.present]
        self.filtering = filter_mixture(self.mixture)  # per present dataset: kept anchors, or None
        self.schedule = Schedule(self.mixture.episode_lengths(), weights, self.global_batch, self.seed,
                                 [f.kept if f else None for f in self.filtering])
        self._assembler: Assembler | None = None

    @property
    def assembler(self) -> Assembler:
        if self._assembler is None:
            sources = [DatasetSource(self.mixture.store, m, self.spec.datasets.index(m.entry), self.spec.sample)
                       for m in self.mixture.present]
            self._assembler = Assembler(sources, self.spec.sample)
        return self._assembler

    def per_rank(self, world_size: int) -> int:
        """This plan's device batch on each of `world_size` ranks."""
        if self.global_batch % world_size:
            raise LolaDataError(f"global batch {self.global_batch} does not divide by world size {world_size}")
        return self.global_batch // world_size

    def identity(self) -> dict:
        return {"seed": self.seed, "spec": self.spec.fingerprint, "global_batch_size": self.global_batch,
                "datasets": [m.store_name for m in self.mixture.present]}

    def __getstate__(self) -> dict:
        d = dict(self.__dict__)
        d["_assembler"] = None  # caches reopen in the worker
        return d


IN_PROCESS_BUFFERS = 3  # per part: the batch the consumer holds, the one being built, one spare
WORKER_ERROR = "worker_error"  # the key of the one item a worker yields when it hits a LolaDataError


def worker_slots(prefetch_factor: int) -> int:
    """Pooled storages per worker and part: prefetch_factor batches queued, one held by the consumer, one
    the loader has not yet seen dropped, one being built."""
    return prefetch_factor + 3


def pool_batches(workers: int, prefetch_factor: int = 2) -> int:
    """Batches after which every pooled storage exists: from then on no batch is freshly allocated."""
    return workers * worker_slots(prefetch_factor) if workers else IN_PROCESS_BUFFERS


class LolaStream(IterableDataset):
    """Yields this rank's device batch of steps start, start+1, ... (or `steps` of them).

    Each batch carries "buffer_worker" and "buffer_slot": where its pooled storages came from
    (per part; slot -1: a fresh storage), which `LolaDataLoader` removes before the consumer sees it.
    """

    def __init__(self, plan: StreamPlan, rank: int = 0, world_size: int = 1, start_step: int = 0,
                 steps: int | None = None, returns: ReturnTable | None = None):
        self.plan, self.rank, self.world_size = plan, rank, world_size
        self.start_step, self.steps, self.returns = start_step, steps, returns

    def __iter__(self) -> Iterator[dict]:
        info = get_worker_info()
        worker, workers = (info.id, info.num_workers) if info else (0, 1)
        if info is None:
            pool = BatchPool(IN_PROCESS_BUFFERS)
        elif self.returns is None:  # a caller's own DataLoader: no flag table says when a storage is free
            pool = BatchPool(0, shared=True)
        else:
            pool = BatchPool(self.returns.slots, shared=True, returns=self.returns.flags[worker])
        step = self.start_step + worker
        end = None if self.steps is None else self.start_step + self.steps
        while end is None or step < end:
            rows = self.plan.schedule.rows(step, self.rank, self.world_size)
            try:
                batch = self.plan.assembler.batch(rows, pool)
            except LolaDataError as exc:
                if info is None:
                    raise
                # torch would re-raise it in the main process with the worker's traceback in
                # the message; handed over as data, it stays the one-line error it is
                yield {WORKER_ERROR: (type(exc), str(exc))}
                return
            batch["buffer_worker"] = worker
            yield batch
            del batch  # in-process, the pool sees the batch free as soon as the consumer drops it
            step += workers


_RESUME_HINTS = {"seed": "the seed differs (--seed or the spec's seed:)",
                 "spec": "the mixture spec's content differs (another --spec, or the file was edited)",
                 "global_batch_size": "the global batch differs (--batch-size)",
                 "datasets": "the store holds other datasets of the spec (--store, --allow-missing)"}


def usable_cores() -> int:
    """CPU cores this process may run on (its affinity, not the machine's count)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return cores or 1


def default_workers(steps: int) -> int:
    """`mix`'s default: one worker per usable CPU core, at most 8 and at most one per batch;
    none where that would be one worker (it only adds the hand-over to in-process work)."""
    n = min(usable_cores(), 8, steps)
    return n if n > 1 else 0


def _dist_defaults(rank: int | None, world_size: int | None) -> tuple[int, int]:
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        return (torch.distributed.get_rank() if rank is None else rank,
                torch.distributed.get_world_size() if world_size is None else world_size)
    return (int(os.environ.get("RANK", 0)) if rank is None else rank,
            int(os.environ.get("WORLD_SIZE", 1)) if world_size is None else world_size)


class LolaDataLoader:
    def __init__(self, plan: StreamPlan, rank: int, world_size: int, num_workers: int = 0, start_step: int = 0,
                 steps: int | None = None, pin_memory: bool = False, prefetch_factor: int = 2):
        self.batch_size = plan.per_rank(world_size)
        self.plan, self.rank, self.world_size = plan, rank, world_size
        self.num_workers, self.pin_memory, self.prefetch_factor = num_workers, pin_memory, prefetch_factor
        self.step = start_step  # the next step this loader delivers
        self.end = None if steps is None else start_step + steps

    def __iter__(self) -> Iterator[dict]:
        remaining = None if self.end is None else max(0, self.end - self.step)
        self.plan.assembler  # open every cache here: a bad store fails in one line, not inside a worker
        layout = self.plan.assembler.layout(self.batch_size)
        table = (ReturnTable(self.num_workers, len(layout.parts), worker_slots(self.prefetch_factor))
                 if self.num_workers else None)
        returns = Returns(table) if table else None
        ds = LolaStream(self.plan, self.rank, self.world_size, self.step, remaining, table)
        extra = {"prefetch_factor": self.prefetch_factor} if self.num_workers else {}
        if self.num_workers:
            extra["worker_init_fn"] = quiet_hand_over
        loader = DataLoader(ds, batch_size=None, num_workers=self.num_workers, pin_memory=self.pin_memory, **extra)
        for batch in surviving(loader):
            if WORKER_ERROR in batch:
                raise rebuilt(*batch[WORKER_ERROR])
            worker, slots = batch.pop("buffer_worker"), batch.pop("buffer_slot")
            if returns:
                returns.collect()
                returns.received(worker, slots, layout, None if self.pin_memory else batch)
            if not self.pin_memory:  # pinning copied everything already
                copy_small(batch, layout)
            self.step += 1
            yield batch
            del batch

    def state_dict(self) -> dict:
        return {"version": 1, "step": self.step, **self.plan.identity()}

    def load_state_dict(self, state: dict) -> None:
        mine = self.plan.identity()
        for key, value in mine.items():
            if state.get(key) != value:
                raise LolaDataError(f"the saved data-loader state is for another stream: {_RESUME_HINTS[key]} "
                                    f"(saved {state.get(key)!r}, now {value!r}); resume with the same data flags, "
                                    f"or start over (train --fresh)")
        self.step = int(state["step"])


def make_dataloader(store: str | Path, spec: MixtureSpec | str | Path, global_batch_size: int | None = None, *,
                    rank: int | None = None, world_size: int | None = None, num_workers: int = 0,
                    seed: int | None = None, start_step: int = 0, steps: int | None = None,
                    allow_missing: bool = False, pin_memory: bool = False) -> LolaDataLoader:
    """The stream for one rank. Rank and world size default to torch.distributed (or RANK/WORLD_SIZE)."""
    rank, world_size = _dist_defaults(rank, world_size)
    plan = StreamPlan(store, spec, global_batch_size, seed, allow_missing)
    return LolaDataLoader(plan, rank, world_size, num_workers, start_step, steps, pin_memory)
