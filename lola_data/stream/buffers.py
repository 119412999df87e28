"""Batch memory reused instead of allocated per batch.

A LoLA batch is tens of MB (64 samples: 60 MB of history frames). Allocated afresh, it sits
above glibc's mmap threshold, so every batch is new pages that the kernel zero-fills on first
touch: the stream then spends as long faulting pages as copying frames, and the cost grows with
the batch. Here each batch lives in one storage carved into the batch's tensors; a pool keeps a
bounded number of them and hands one out again once nobody references it any more.

"Nobody references it" is read from the storage's reference count (every tensor, view or numpy
array over the batch holds one), so a consumer never sees a batch overwritten while it still
holds any part of it; when every pooled storage is in use the pool allocates a fresh one and
counts the miss. Inside a DataLoader worker the storages are shared memory: the worker cannot
see the main process's references, so the main process reports each batch it is done with
through a small shared flag table (`ReturnTable`), and the worker reuses a storage only once
its flag is clear.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

ALIGN = 64  # every tensor of a batch starts on a cache line


def use_count(storage: torch.UntypedStorage) -> int:
    """References to the C++ storage: tensors, views, numpy arrays and Python storage objects."""
    return torch._C._storage_Use_Count(storage._cdata)


def new_storage(nbytes: int, shared: bool) -> torch.UntypedStorage:
    # Straight into shared memory: `share_memory_()` on a fresh tensor would allocate twice and copy.
    return torch.UntypedStorage._new_shared(nbytes) if shared else torch.UntypedStorage(nbytes)


@dataclass(frozen=True)
class Layout:
    """Where each tensor of a batch sits in its one storage."""

    shapes: dict  # key -> (shape, dtype)
    offsets: dict  # key -> byte offset
    nbytes: int

    @staticmethod
    def of(shapes: dict) -> "Layout":
        offsets, at = {}, 0
        for key, (shape, dtype) in shapes.items():
            offsets[key] = at
            size = math.prod(shape) * torch.empty(0, dtype=dtype).element_size()
            at += -(-size // ALIGN) * ALIGN
        return Layout(shapes, offsets, max(at, ALIGN))

    def carve(self, storage: torch.UntypedStorage) -> dict[str, torch.Tensor]:
        out = {}
        for key, (shape, dtype) in self.shapes.items():
            item = torch.empty(0, dtype=dtype).element_size()
            out[key] = torch.empty(0, dtype=dtype).set_(storage, self.offsets[key] // item, shape)
        return out


class ReturnTable:
    """Shared flags [workers, slots]: 1 while a worker's pooled batch is out with the main process."""

    def __init__(self, workers: int, slots: int):
        self.flags = torch.zeros((workers, slots), dtype=torch.int8).share_memory_()

    @property
    def slots(self) -> int:
        return self.flags.shape[1]


class BatchPool:
    """Up to `capacity` batch storages of one layout, reused when free (see the module's doc).

    `take(layout)` returns (slot, tensors); slot is -1 for a fresh storage outside the pool.
    In a worker, `returns` is this worker's row of the shared flag table.
    """

    def __init__(self, capacity: int, shared: bool = False, returns: torch.Tensor | None = None):
        self.capacity, self.shared, self.returns = capacity, shared, returns
        self.layout: Layout | None = None
        self.storages: list[torch.UntypedStorage] = []
        self.misses = 0

    def _free(self, slot: int) -> bool:
        if use_count(self.storages[slot]) != 1:  # the pool's own reference only
            return False
        return self.returns is None or int(self.returns[slot]) == 0

    def take(self, layout: Layout) -> tuple[int, dict[str, torch.Tensor]]:
        if layout != self.layout:  # another batch shape: the old storages are released
            self.layout, self.storages = layout, []
        slot = next((k for k in range(len(self.storages)) if self._free(k)), -1)
        if slot < 0 and len(self.storages) < self.capacity:
            self.storages.append(new_storage(layout.nbytes, self.shared))
            slot = len(self.storages) - 1
        if slot < 0:
            self.misses += 1
            return -1, layout.carve(new_storage(layout.nbytes, self.shared))
        if self.returns is not None:
            self.returns[slot] = 1
        return slot, layout.carve(self.storages[slot])


class Returns:
    """The main process's side of the flag table: which delivered worker batches are still held."""

    def __init__(self, table: ReturnTable):
        self.table = table
        self.mapped: dict[tuple[int, int], list[torch.UntypedStorage]] = {}  # kept mapped: a resend maps nothing
        self.out: set[tuple[int, int]] = set()

    def received(self, worker: int, slot: int, batch: dict | None) -> None:
        """A batch from (worker, slot); None when it was copied already (pinned), so it is free at once."""
        if slot < 0:
            return
        key = (worker, slot)
        if batch is None:
            self.table.flags[key] = 0
            return
        # One storage per batch when torch's receiving side maps it once; every distinct one otherwise,
        # so a tensor the consumer still holds is never handed back with the rest.
        storages = {}
        for value in batch.values():
            if isinstance(value, torch.Tensor):
                st = value.untyped_storage()
                storages.setdefault(st._cdata, st)
        self.mapped[key] = list(storages.values())
        self.out.add(key)

    def collect(self) -> None:
        for key in [k for k in self.out if all(use_count(st) == 1 for st in self.mapped[k])]:
            self.table.flags[key] = 0
            self.out.discard(key)
