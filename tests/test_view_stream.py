"""`view --spec`: the stream's samples in a Rerun recording, read back with Rerun's own reader and
held to what the DataLoader yields for the same spec, store and seed (and to the store itself)."""

from __future__ import annotations

import numpy as np
import pytest

from rerun_helpers import entity_rows, recordings, rr, static_values, values
from stream_helpers import decode, spec_text, two_dataset_store

from lola_data.cli import main
from lola_data.store.reader import DatasetReader
from lola_data.stream.loader import make_dataloader

SAMPLES = 54  # four whole batches of 12 and a cut one: more than the in-process pool holds (3), so storages are reused


@pytest.fixture(scope="module")
def viewed(tmp_path_factory):
    root = tmp_path_factory.mktemp("view_stream")
    store = two_dataset_store(root)
    spec = root / "spec.yaml"
    spec.write_text(spec_text([{"name": "arm", "weight": 2}, {"name": "duo", "weight": 1}]))
    out = root / "stream.rrd"
    assert main(["view", "--spec", str(spec), "--store", str(store), "--samples", str(SAMPLES), "--workers", "0",
                 "--out", str(out)]) == 0
    batches, seen = [], 0
    for batch in make_dataloader(store, spec, num_workers=0):
        batches.append({k: (v.clone() if hasattr(v, "clone") else list(v)) for k, v in batch.items()})
        seen += len(batch["instruction"])
        if seen >= SAMPLES:
            break
    expected = {k: (np.concatenate([b[k].numpy() for b in batches])[:SAMPLES] if hasattr(batches[0][k], "numpy")
                    else sum((b[k] for b in batches), [])[:SAMPLES]) for k in batches[0]}
    return out, store, expected


def test_the_recording_has_one_row_per_sample_for_every_entity(viewed):
    out, _, _ = viewed
    assert recordings(out) == ["stream test seed 3"]
    images = entity_rows(out, "Image:buffer")
    assert dict(images) == {f"/slots/{s}": SAMPLES for s in ("primary", "secondary", "wrist")} | {
        "/history/strip": SAMPLES}
    assert dict(entity_rows(out, "Scalars:scalars")) == {p: SAMPLES for p in ("/slots/mask", "/history/mask",
                                                                               "/history/dt")}
    assert dict(entity_rows(out, "Tensor:data")) == {p: SAMPLES for p in (
        "/actions/normalized", "/actions/mask", "/actions/raw", "/state/normalized", "/state/mask")}
    assert entity_rows(out, "TextDocument:text") == {"/sample": SAMPLES}


def test_recorded_views_and_history_are_the_bytes_the_dataloader_yields(viewed):
    out, _, exp = viewed
    n_hist = exp["history"].shape[1]
    for slot_index, slot in enumerate(("primary", "secondary", "wrist")):
        got = values(out, f"/slots/{slot}", "Image:buffer", "sample")
        assert sorted(got) == exp["global_index"].tolist()
        for b, g in enumerate(exp["global_index"].tolist()):
            want = np.moveaxis(exp["images"][b, slot_index], 0, -1)
            assert np.array_equal(np.array(got[g][0], np.uint8).reshape(want.shape), want)
    strips = values(out, "/history/strip", "Image:buffer", "sample")
    for b, g in enumerate(exp["global_index"].tolist()):
        frames = np.moveaxis(exp["history"][b], 1, -1)  # [N, h, w, 3]
        want = np.concatenate(list(frames), axis=1)
        assert np.array_equal(np.array(strips[g][0], np.uint8).reshape(want.shape), want)
        # and the frames are the episode's own: frame, episode and camera decoded from the pixels
        first = np.array(strips[g][0], np.uint8).reshape(want.shape)[:, :frames.shape[2]]
        f, e, _ = decode(np.moveaxis(first, -1, 0))
        assert e == exp["episode_index"][b] and f <= exp["frame_index"][b]
    assert n_hist == 25


def test_recorded_masks_offsets_and_actions_equal_the_batch_and_the_store(viewed):
    out, store, exp = viewed
    g_all = exp["global_index"].tolist()
    for entity, key in (("/slots/mask", "image_mask"), ("/history/mask", "history_mask"), ("/history/dt", "history_dt")):
        got = values(out, entity, "Scalars:scalars", "sample")
        for b, g in enumerate(g_all):
            assert np.allclose(got[g], exp[key][b].astype(np.float64))
    normalized = values(out, "/actions/normalized", "Tensor:data", "sample")
    mask = values(out, "/actions/mask", "Tensor:data", "sample")
    raw = values(out, "/actions/raw", "Tensor:data", "sample")
    readers = {name: DatasetReader(store / name) for name in ("arm", "duo")}
    texts = values(out, "/sample", "TextDocument:text", "sample")
    for b, g in enumerate(g_all):
        assert normalized[g][0]["shape"] == list(exp["actions"][b].shape)
        assert np.array_equal(np.array(normalized[g][0]["buffer"], np.float32).reshape(exp["actions"][b].shape),
                              exp["actions"][b])
        assert np.array_equal(np.array(mask[g][0]["buffer"]).reshape(exp["action_mask"][b].shape),
                              exp["action_mask"][b].astype(np.float32))
        name, e, t = exp["dataset"][b], int(exp["episode_index"][b]), int(exp["frame_index"][b])
        stored = readers[name].frames(e, columns=["action"])["action"][t:t + 8]  # the spec's horizon is 8
        assert np.array_equal(np.array(raw[g][0]["buffer"], np.float32).reshape(raw[g][0]["shape"]), stored)
        assert f"**{name}** episode {e} frame {t}" in texts[g][0] and repr(exp["instruction"][b]) in texts[g][0]


def test_the_fill_audit_and_mix_table_ride_along_as_static_text(viewed):
    out, _, _ = viewed
    audit = static_values(out, "/mix/fill_audit", "TextDocument:text")[0]
    table = static_values(out, "/mix/report", "TextDocument:text")[0]
    for name in ("arm", "duo"):
        assert name in audit and name in table
    assert f"{SAMPLES} samples (assembled" in table


def test_the_column_built_tensor_is_the_arrow_rerun_builds_per_row():
    from lola_data.view.columns import tensor_column

    v = np.random.default_rng(0).normal(size=(4, 3, 5)).astype(np.float32)
    column = tensor_column(v, ["step", "dim"]).component_batch.as_arrow_array()
    for k in range(4):
        assert column[k] == rr.Tensor(v[k], dim_names=["step", "dim"]).data.as_arrow_array()[0]
