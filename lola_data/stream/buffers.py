"""Batch memory reused instead of allocated per batch, and never reused while anyone holds it.

A LoLA batch is tens of MB (64 samples: 60 MB of history frames). Allocated afresh, it sits
above glibc's mmap threshold, so every batch is new pages that the kernel zero-fills on first
touch: the stream then spends as long faulting pages as copying frames, and the cost grows with
the batch. Here a batch lives in three storages: one for `images`, one for `history` (the pixels,
over 99% of the bytes) and one carved into all the small tensors; a pool keeps a bounded number
of each and hands one out again only once nobody references it any more.

"Nobody references it" is read from the storage's reference count (every tensor, view or numpy
array over it holds one), so a consumer never sees a tensor overwritten while it still holds
any part of it; when every pooled storage of a part is in use the pool allocates a fresh one
and counts the miss. The rejected alternative, one storage per batch (one allocation, one file
descriptor per hand-over), made a kept 512-byte `global_index` pin its whole 60 MB batch: a
consumer that logged one tensor of every batch grew by a batch per step. With three storages,
what a consumer keeps costs that part; the loader also hands out the small tensors as copies
(stream/loader.py), so a kept index or mask costs its own bytes.

Inside a DataLoader worker the storages are shared memory: the worker cannot see the main
process's references, so the main process reports each storage it is done with through a
small shared flag table (`ReturnTable`), and the worker reuses a storage only once its flag is
clear. The shared memory is an anonymous `memfd`, never a named file: torch's own allocator
creates `/dev/shm/torch_*` and removes the name only after reserving every page, so a worker
killed in between (the kernel's OOM killer strikes exactly there) would leave the file and its
memory behind until the next reboot. A memfd is freed by the kernel when its last user exits.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import torch

ALIGN = 64  # every tensor of a batch starts on a cache line
OWN_STORAGE = ("images", "history")  # the pixel tensors: each in a storage of its own


def use_count(storage: torch.UntypedStorage) -> int:
    """References to the C++ storage: tensors, views, numpy arrays and Python storage objects."""
    return torch._C._storage_Use_Count(storage._cdata)


def new_storage(nbytes: int, shared: bool) -> torch.UntypedStorage:
    if not shared:
        return torch.UntypedStorage(nbytes)
    if not hasattr(os, "memfd_create"):  # not Linux: torch's named segment (see the module's doc)
        return torch.UntypedStorage._new_shared(nbytes)
    fd = os.memfd_create("lola-batch", os.MFD_CLOEXEC)
    try:
        os.ftruncate(fd, nbytes)
        return torch.UntypedStorage._new_shared_fd_cpu(fd, nbytes)  # maps a duplicate of fd
    finally:
        os.close(fd)


@dataclass(frozen=True)
class Layout:
    """Which storage (part) each tensor of a batch sits in, and where."""

    shapes: dict  # key -> (shape, dtype)
    parts: tuple  # per storage, the keys it holds
    offsets: dict  # key -> byte offset in its part's storage
    sizes: tuple  # bytes per part

    @property
    def small(self) -> int | None:
        """The part of the small tensors, which the loader hands out as copies (`copy_small`)."""
        return next((p for p, keys in enumerate(self.parts) if keys[0] not in OWN_STORAGE), None)

    @staticmethod
    def of(shapes: dict, own: tuple[str, ...] = OWN_STORAGE) -> "Layout":
        rest = tuple(k for k in shapes if k not in own)
        parts = tuple((k,) for k in shapes if k in own) + ((rest,) if rest else ())
        offsets, sizes = {}, []
        for keys in parts:
            at = 0
            for key in keys:
                shape, dtype = shapes[key]
                offsets[key] = at
                at += -(-math.prod(shape) * _item(dtype) // ALIGN) * ALIGN
            sizes.append(max(at, ALIGN))
        return Layout(shapes, parts, offsets, tuple(sizes))

    def carve(self, storages: list[torch.UntypedStorage]) -> dict[str, torch.Tensor]:
        out = {}
        for keys, storage in zip(self.parts, storages):
            for key in keys:
                shape, dtype = self.shapes[key]
                out[key] = torch.empty(0, dtype=dtype).set_(storage, self.offsets[key] // _item(dtype), shape)
        return out

    def fresh(self, shared: bool) -> dict[str, torch.Tensor]:
        return self.carve([new_storage(n, shared) for n in self.sizes])


def _item(dtype: torch.dtype) -> int:
    return torch.empty(0, dtype=dtype).element_size()


class ReturnTable:
    """Shared flags [workers, parts, slots]: 1 while a worker's pooled storage is out with the main process."""

    def __init__(self, workers: int, parts: int, slots: int):
        shape = (workers, parts, slots)
        storage = new_storage(math.prod(shape), shared=True)  # zero-filled, as ftruncate'd memory is
        self.flags = torch.empty(0, dtype=torch.int8).set_(storage, 0, shape)

    @property
    def slots(self) -> int:
        return self.flags.shape[2]


class BatchPool:
    """Up to `capacity` storages per part of one layout, reused when free (see the module's doc).

    `take(layout)` returns (slots, tensors): per part the pool slot, -1 for a fresh storage
    outside the pool. In a worker, `returns` is this worker's [parts, slots] of the flag table.
    """

    def __init__(self, capacity: int, shared: bool = False, returns: torch.Tensor | None = None):
        self.capacity, self.shared, self.returns = capacity, shared, returns
        self.layout: Layout | None = None
        self.storages: list[list[torch.UntypedStorage]] = []  # per part
        self.misses = 0  # storages allocated outside the pool because every pooled one was held

    def _free(self, part: int, slot: int) -> bool:
        if use_count(self.storages[part][slot]) != 1:  # the pool's own reference only
            return False
        return self.returns is None or int(self.returns[part, slot]) == 0

    def _take_part(self, part: int) -> tuple[int, torch.UntypedStorage]:
        pooled = self.storages[part]
        slot = next((k for k in range(len(pooled)) if self._free(part, k)), -1)
        if slot < 0 and len(pooled) < self.capacity:
            pooled.append(new_storage(self.layout.sizes[part], self.shared))
            slot = len(pooled) - 1
        if slot < 0:
            self.misses += 1
            return -1, new_storage(self.layout.sizes[part], self.shared)
        if self.returns is not None:
            self.returns[part, slot] = 1
        return slot, pooled[slot]

    def take(self, layout: Layout) -> tuple[tuple[int, ...], dict[str, torch.Tensor]]:
        if layout != self.layout:  # another batch shape: the old storages are released
            self.layout, self.storages = layout, [[] for _ in layout.parts]
        taken = [self._take_part(p) for p in range(len(layout.parts))]
        return tuple(slot for slot, _ in taken), layout.carve([st for _, st in taken])


class Returns:
    """The main process's side of the flag table: which delivered worker storages are still held."""

    def __init__(self, table: ReturnTable):
        self.table = table
        self.mapped: dict[tuple[int, int, int], torch.UntypedStorage] = {}  # kept mapped: a resend maps nothing
        self.out: set[tuple[int, int, int]] = set()

    def received(self, worker: int, slots: tuple[int, ...], layout: Layout, batch: dict | None) -> None:
        """A batch from `worker` in pool `slots` (per part), as torch delivered it (before
        `copy_small`); `batch` None when all of it was copied (pinned), so every storage is free
        at once. A part whose tensors the loader then copies is free at the next `collect`."""
        for part, slot in enumerate(slots):
            if slot < 0:
                continue
            key = (worker, part, slot)
            if batch is None:
                self.table.flags[key] = 0
                continue
            self.mapped[key] = batch[layout.parts[part][0]].untyped_storage()
            self.out.add(key)

    def collect(self) -> None:
        for key in [k for k in self.out if use_count(self.mapped[k]) == 1]:
            self.table.flags[key] = 0
            self.out.discard(key)


def copy_small(batch: dict, layout: Layout) -> None:
    """Replace the small tensors of `batch` by copies of their own: under 1% of the bytes, and a
    consumer that keeps one (a logged index, a mask) then keeps its own bytes, nothing pooled."""
    if layout.small is not None:
        for key in layout.parts[layout.small]:
            # numpy's copy, not `clone()`: torch splits a copy over 32K elements across its thread
            # pool, and waking it costs milliseconds on a busy machine (15 ms for the actions of 64)
            batch[key] = torch.from_numpy(batch[key].numpy().copy())
