"""Reused batch memory: a tensor the consumer still holds is never overwritten, in-process or
with workers; what it keeps costs its own storage and no more; a dropped storage is used again;
a worker that dies leaves no shared memory behind."""

from __future__ import annotations

import gc
import os
import signal
import threading
import time

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from lola_data.cache import build_store_cache
from lola_data.errors import WorkerDied
from lola_data.stream import LolaStream, StreamPlan, make_dataloader
from lola_data.stream.buffers import BatchPool, Layout
from memory_probe import shared_objects, tree
from stream_helpers import CAMERA_IDS, decode, spec_text, write_indexed

STEPS = 14
BATCH = 12
HISTORY = 6  # frames, 0.1 s apart at 10 fps: one frame apart, oldest first
VIEWS = ("primary", "secondary", "wrist")  # spec_text's view slots, each the camera of that name here


@pytest.fixture(scope="module")
def plan_args(tmp_path_factory):
    root = tmp_path_factory.mktemp("pool")
    store = root / "store"
    write_indexed(store, "arm", [30, 9, 20], VIEWS, fps=10)
    build_store_cache(store, progress=False)
    spec = root / "spec.yaml"
    spec.write_text(spec_text([{"name": "arm", "weight": 1}], history={"frames": HISTORY, "spacing_s": 0.1}))
    return store, spec


def _fresh(plan: StreamPlan, step: int) -> dict:
    return plan.assembler.batch(plan.schedule.rows(step))


def _same(got: dict, want: dict) -> bool:
    return all(torch.equal(got[k], want[k]) for k in want if isinstance(want[k], torch.Tensor))


def test_pool_reuses_a_dropped_storage_and_never_one_still_referenced():
    layout = Layout.of({"history": ((4, 3), torch.uint8), "a": ((4, 3), torch.float32), "m": ((4,), torch.bool)})
    assert layout.parts == (("history",), ("a", "m"))  # the pixels apart from the small tensors
    pool = BatchPool(2)
    slots0, first = pool.take(layout)
    view, small = first["history"][1], first["m"]  # a view of the pixels and a small tensor survive
    del first
    slots1, second = pool.take(layout)
    assert (slots0, slots1) == ((0, 0), (1, 1))
    del second
    assert pool.take(layout)[0] == (1, 1)  # slot 0 of both parts is still held
    del small
    slots3, fourth = pool.take(layout)  # the third batch is dropped: slot 1 free again in both parts
    assert slots3 == (1, 0)
    slots4, fifth = pool.take(layout)
    assert slots4 == (-1, 1) and pool.misses == 1  # history: both pooled storages held, a fresh one, counted
    del view
    assert pool.take(layout)[0][0] == 0


@pytest.mark.parametrize("workers", [0, 1, 2])
def test_held_batches_keep_their_values_and_dropped_ones_are_reused(plan_args, workers):
    store, spec = plan_args
    plan = StreamPlan(store, spec, BATCH)
    held = list(make_dataloader(store, spec, BATCH, rank=0, world_size=1, num_workers=workers, steps=STEPS))
    assert len(held) == STEPS
    assert len({b["history"].data_ptr() for b in held}) == STEPS  # every held batch has its own memory
    for step, batch in enumerate(held):
        assert _same(batch, _fresh(plan, step)), step
    del held

    kept_view, pointers = None, set()
    for step, batch in enumerate(make_dataloader(store, spec, BATCH, rank=0, world_size=1, num_workers=workers,
                                                 steps=STEPS)):
        assert _same(batch, _fresh(plan, step)), step  # a reused storage shows nothing of an earlier batch
        pointers.add(batch["history"].data_ptr())
        if step == 2:
            kept_view = batch["history"][3]  # one sample's history outlives its batch
    assert _same({"h": kept_view}, {"h": _fresh(plan, 2)["history"][3]})
    pooled = 3 if workers == 0 else workers * (2 + 3)  # in-process buffers; per worker prefetch_factor + 3
    assert len(pointers) <= pooled + 1 < STEPS  # storages came back round (+1: the one the view kept)
    assert "buffer_slot" not in batch and "buffer_worker" not in batch


def _keep(step: int, batch: dict) -> dict:
    """A different part of each batch, as user loops keep them: all of it, the pixels, a view of
    them, the logged indices, the actions, or nothing."""
    return [lambda: {k: v for k, v in batch.items() if isinstance(v, torch.Tensor)},
            lambda: {"history": batch["history"]},
            lambda: {"images[2:5, 1:]": batch["images"][2:5, 1:]},
            lambda: {"global_index": batch["global_index"], "episode_index": batch["episode_index"]},
            lambda: {"actions": batch["actions"], "action_mask": batch["action_mask"]},
            lambda: {}][step % 6]()


def _origin_ok(kept: dict, episode: np.ndarray, frame: np.ndarray) -> bool:
    """Kept pixels show the frames their sample came from (stream_helpers encodes them in the colour)."""
    for key, (b0, v0) in (("images", (0, 0)), ("images[2:5, 1:]", (2, 1))):
        for b, views in enumerate(kept[key].numpy() if key in kept else ()):
            for v, img in enumerate(views):
                if decode(img) != (frame[b0 + b], episode[b0 + b], CAMERA_IDS[VIEWS[v0 + v]]):
                    return False
    if "history" in kept:  # the primary camera, one frame apart, clamped at the episode start
        for b, frames in enumerate(kept["history"].numpy()):
            for n, img in enumerate(frames):
                if decode(img) != (max(frame[b] - (HISTORY - 1 - n), 0), episode[b], CAMERA_IDS["primary"]):
                    return False
    return True


@pytest.mark.parametrize("workers", [0, 2])
def test_no_held_tensor_is_ever_overwritten_while_the_stream_runs_on(plan_args, workers):
    store, spec = plan_args
    steps = 30  # several times round every pool
    held = []
    for step, batch in enumerate(make_dataloader(store, spec, BATCH, rank=0, world_size=1, num_workers=workers,
                                                 steps=steps)):
        kept = _keep(step, batch)
        origin = batch["episode_index"].numpy().copy(), batch["frame_index"].numpy().copy()
        assert _origin_ok(kept, *origin), step
        held.append((step, kept, {k: v.clone() for k, v in kept.items()}, origin))
        del batch, kept
    for step, kept, copy, origin in held:
        assert _same(kept, copy), step  # byte for byte what was delivered
        assert _origin_ok(kept, *origin), step


@pytest.mark.parametrize("workers", [0, 2])
def test_a_kept_tensor_costs_its_own_bytes_and_no_more(plan_args, workers):
    store, spec = plan_args
    history_bytes = BATCH * HISTORY * 3 * 112 * 112  # the contract's uint8 [B, N, 3, 112, 112]
    before = set(shared_objects([os.getpid()]))
    kept = []
    for batch in make_dataloader(store, spec, BATCH, rank=0, world_size=1, num_workers=workers, steps=30):
        kept.append((batch["global_index"], batch["history"][3]))  # a logged index; a view of the pixels
    for index, view in kept:
        assert index.untyped_storage().nbytes() == BATCH * 8  # 12 int64: its own bytes, nothing of the batch
        assert view.untyped_storage().nbytes() <= history_bytes + 64  # the history tensor, not the whole batch
    del kept, index, view, batch
    gc.collect()
    indices = [b["global_index"] for b in make_dataloader(store, spec, BATCH, rank=0, world_size=1,
                                                          num_workers=workers, steps=30)]
    assert len(indices) == 30
    # the kernel's view: 30 kept indices hold no shared memory at all once the stream has ended
    assert sum(v for k, v in shared_objects([os.getpid()]).items() if k not in before) < 4096


def _shm_names(pids: set[int]) -> set[str]:
    return {n for n in os.listdir("/dev/shm") if any(f"_{p}_" in n or n.endswith(f"_{p}") for p in pids)}


def test_a_worker_killed_mid_stream_is_one_line_and_leaves_no_shared_memory(plan_args):
    store, spec = plan_args
    loader = make_dataloader(store, spec, BATCH, rank=0, world_size=1, num_workers=2, steps=400)
    it = iter(loader)
    held = [next(it)]  # the workers run; every batch is held, so each next one is a fresh allocation
    workers = set(tree(os.getpid())) - {os.getpid()}
    assert len(workers) >= 2
    victim, seen = min(workers), set()

    def kill_when_allocating():
        # torch's own allocator names a segment after the worker's pid while it reserves its pages:
        # kill the worker right then if that ever happens, else after a while
        deadline = time.monotonic() + 1.5
        while time.monotonic() < deadline:
            names = _shm_names({victim})
            if names:
                seen.update(names)
                break
        os.kill(victim, signal.SIGKILL)

    killer = threading.Thread(target=kill_when_allocating)
    killer.start()
    with pytest.raises(WorkerDied) as err:
        for batch in it:
            held.append(batch)
    killer.join()
    message = str(err.value)
    assert "\n" not in message and str(victim) in message and "--workers" in message
    del it, held
    gc.collect()
    left = _shm_names(workers)
    for name in left:  # a failing run does not leak them
        os.unlink(f"/dev/shm/{name}")
    assert not left, f"left behind in /dev/shm: {left} (seen: {seen})"
    assert not seen  # no named segment existed at any instant


def test_the_stream_in_a_callers_own_dataloader_never_reuses_a_held_batch(plan_args):
    store, spec = plan_args
    plan = StreamPlan(store, spec, BATCH)
    held = list(DataLoader(LolaStream(plan, steps=10), batch_size=None, num_workers=1))
    assert len(held) == 10
    for step, batch in enumerate(held):
        assert _same(batch, _fresh(plan, step)), step
