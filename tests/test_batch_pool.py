"""Reused batch memory: a batch (or any view of it) the consumer still holds is never overwritten,
in-process or with workers, and a dropped batch's storage is used again."""

from __future__ import annotations

import pytest
import torch
from torch.utils.data import DataLoader

from lola_data.cache import build_store_cache
from lola_data.stream import LolaStream, StreamPlan, make_dataloader
from lola_data.stream.buffers import BatchPool, Layout
from stream_helpers import spec_text, write_indexed

STEPS = 14


@pytest.fixture(scope="module")
def plan_args(tmp_path_factory):
    root = tmp_path_factory.mktemp("pool")
    store = root / "store"
    write_indexed(store, "arm", [30, 9, 20], ("primary", "secondary", "wrist"), fps=10)
    build_store_cache(store, progress=False)
    spec = root / "spec.yaml"
    spec.write_text(spec_text([{"name": "arm", "weight": 1}], history={"frames": 6, "spacing_s": 0.1}))
    return store, spec


def _fresh(plan: StreamPlan, step: int) -> dict:
    return plan.assembler.batch(plan.schedule.rows(step))


def _same(got: dict, want: dict) -> bool:
    return all(torch.equal(got[k], want[k]) for k in want if isinstance(want[k], torch.Tensor))


def test_pool_reuses_a_dropped_storage_and_never_one_still_referenced():
    layout = Layout.of({"a": ((4, 3), torch.float32), "m": ((4,), torch.bool)})
    pool = BatchPool(2)
    slot0, first = pool.take(layout)
    view = first["a"][1]  # only a view survives
    del first
    slot1, second = pool.take(layout)
    assert (slot0, slot1) == (0, 1)
    del second
    slot2, third = pool.take(layout)
    assert slot2 == 1  # slot 0 is still held through the view
    slot3, fourth = pool.take(layout)
    assert slot3 == -1 and pool.misses == 1  # both pooled storages held: a fresh one, counted
    del view
    assert pool.take(layout)[0] == 0


@pytest.mark.parametrize("workers", [0, 1, 2])
def test_held_batches_keep_their_values_and_dropped_ones_are_reused(plan_args, workers):
    store, spec = plan_args
    plan = StreamPlan(store, spec, 12)
    held = list(make_dataloader(store, spec, 12, rank=0, world_size=1, num_workers=workers, steps=STEPS))
    assert len(held) == STEPS
    assert len({b["history"].data_ptr() for b in held}) == STEPS  # every held batch has its own memory
    for step, batch in enumerate(held):
        assert _same(batch, _fresh(plan, step)), step
    del held

    kept_view, pointers = None, set()
    for step, batch in enumerate(make_dataloader(store, spec, 12, rank=0, world_size=1, num_workers=workers,
                                                 steps=STEPS)):
        assert _same(batch, _fresh(plan, step)), step  # a reused storage shows nothing of an earlier batch
        pointers.add(batch["history"].data_ptr())
        if step == 2:
            kept_view = batch["history"][3]  # one sample's history outlives its batch
    assert _same({"h": kept_view}, {"h": _fresh(plan, 2)["history"][3]})
    pooled = 3 if workers == 0 else workers * (2 + 3)  # in-process buffers; per worker prefetch_factor + 3
    assert len(pointers) <= pooled + 1 < STEPS  # storages came back round (+1: the one the view kept)
    assert "buffer_slot" not in batch and "buffer_worker" not in batch



def test_the_stream_in_a_callers_own_dataloader_never_reuses_a_held_batch(plan_args):
    store, spec = plan_args
    plan = StreamPlan(store, spec, 12)
    held = list(DataLoader(LolaStream(plan, steps=10), batch_size=None, num_workers=1))
    assert len(held) == 10
    for step, batch in enumerate(held):
        assert _same(batch, _fresh(plan, step)), step
