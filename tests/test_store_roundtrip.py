"""Write through the store writer, read back through the reader: every value survives."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pyarrow.parquet as pq
import pytest

from helpers import FPS, psnr, small_episode, write_dataset
from lola_data.errors import SchemaMismatchError
from lola_data.store import DatasetReader, DatasetWriter, Store, episode_key, validate_dataset
from lola_data.store.features import FeatureSet

LENGTHS = [7, 12, 5, 9, 11, 6]
VIDEO_PSNR_DB = 30.0  # AV1 crf 30 on smooth 64x64 content; measured ~40 dB


def test_roundtrip_values_tasks_timestamps(tmp_path, schema):
    write_dataset(tmp_path, "ds", schema, LENGTHS)
    r = DatasetReader(tmp_path / "ds")
    assert r.num_episodes == len(LENGTHS) and r.num_frames == sum(LENGTHS)
    for e, length in enumerate(LENGTHS):
        cols, tasks = small_episode(schema.features, 0, e, length)
        got = r.frames(e)
        np.testing.assert_array_equal(got["observation.state"], cols["observation.state"])
        np.testing.assert_array_equal(got["action"], cols["action"])
        np.testing.assert_array_equal(got["observation.reward"], cols["observation.reward"])
        np.testing.assert_array_equal(got["observation.images.wrist"], cols["observation.images.wrist"])  # PNG: lossless
        np.testing.assert_array_equal(got["frame_index"], np.arange(length))
        np.testing.assert_allclose(got["timestamp"], np.arange(length) / FPS, atol=1e-6)
        assert [r.tasks[i] for i in got["task_index"]] == tasks
        video = r.video_frames(e, "observation.images.primary", np.arange(length))
        assert psnr(video, cols["observation.images.primary"]) > VIDEO_PSNR_DB
    assert validate_dataset(tmp_path / "ds")["episodes"] == len(LENGTHS)


def test_random_access_in_any_order(tmp_path, schema):
    write_dataset(tmp_path, "ds", schema, LENGTHS)
    r = DatasetReader(tmp_path / "ds")
    cols, _ = small_episode(schema.features, 0, 4, LENGTHS[4])
    picks = [10, 0, 3, 3, 7]
    np.testing.assert_array_equal(r.frames(4, picks)["observation.state"], cols["observation.state"][picks])
    video = r.video_frames(4, "observation.images.primary", picks)
    assert psnr(video, cols["observation.images.primary"][picks]) > VIDEO_PSNR_DB
    one = r.frame(4, 3)
    assert one["task"] == "task 1" and one["index"] == sum(LENGTHS[:4]) + 3


def test_size_caps_force_several_files_and_chunks(tmp_path, schema):
    small = replace(schema, data_file_mb=0.004, video_file_mb=0.004, chunks_size=2)
    write_dataset(tmp_path, "ds", small, LENGTHS)
    root = tmp_path / "ds"
    data_files = sorted(root.glob("data/*/*.parquet"))
    video_files = sorted(root.glob("videos/observation.images.primary/*/*.mp4"))
    assert len(data_files) >= 3 and len(video_files) >= 3
    assert len({p.parent.name for p in data_files}) >= 2  # chunk rollover after 2 files
    for p in data_files:  # one row group per episode, as LeRobot writes
        meta = pq.ParquetFile(p).metadata
        eps = pq.read_table(p, columns=["episode_index"]).column("episode_index").to_numpy()
        assert meta.num_row_groups == len(np.unique(eps))
    validate_dataset(root)
    r = DatasetReader(root)
    cols, _ = small_episode(schema.features, 0, 5, LENGTHS[5])
    np.testing.assert_array_equal(r.frames(5)["observation.state"], cols["observation.state"])


def test_resume_skips_done_episodes_and_appends_new_files(tmp_path, schema):
    write_dataset(tmp_path, "ds", schema, LENGTHS[:3])
    before = {p: p.read_bytes() for p in (tmp_path / "ds").glob("data/*/*.parquet")}
    with DatasetWriter(tmp_path, "ds", schema) as w:
        for i, length in enumerate(LENGTHS):
            cols, tasks = small_episode(schema.features, 0, i, length)
            added = w.add_episode(episode_key(i), cols, tasks)
            assert added == (i >= 3)
    r = DatasetReader(tmp_path / "ds")
    assert r.num_episodes == len(LENGTHS)
    for p, data in before.items():  # files are immutable once written
        assert p.read_bytes() == data
    for e, length in enumerate(LENGTHS):
        cols, _ = small_episode(schema.features, 0, e, length)
        np.testing.assert_array_equal(r.frames(e)["observation.state"], cols["observation.state"])
    validate_dataset(tmp_path / "ds")
    info = json.loads((tmp_path / "ds/meta/info.json").read_text())
    assert info["total_episodes"] == len(LENGTHS) and info["splits"] == {"train": f"0:{len(LENGTHS)}"}


def test_episode_order_follows_keys_not_arrival(tmp_path, schema):
    with DatasetWriter(tmp_path, "ds", schema) as w:
        for i in [3, 0, 2, 1]:
            cols, tasks = small_episode(schema.features, 0, i, 5)
            w.add_episode(episode_key(i), cols, tasks)
    r = DatasetReader(tmp_path / "ds")
    for e in range(4):
        cols, _ = small_episode(schema.features, 0, e, 5)
        np.testing.assert_array_equal(r.frames(e)["observation.state"], cols["observation.state"])


def test_schema_mismatch_is_refused(tmp_path, schema):
    write_dataset(tmp_path, "ds", schema, [4])
    spec = schema.features.to_json()
    spec["observation.state"] = {"dtype": "float32", "shape": [4], "names": None}
    other = replace(schema, features=FeatureSet.from_dict(spec))
    with pytest.raises(SchemaMismatchError, match="'observation.state' is .*shape': \\[3\\]"):
        DatasetWriter(tmp_path, "ds", other)
    with pytest.raises(SchemaMismatchError, match="fps"):
        DatasetWriter(tmp_path, "ds", replace(schema, fps=15))


def test_stats_files_and_sidecar(tmp_path, schema):
    write_dataset(tmp_path, "ds", schema, LENGTHS, seed=1)
    root = tmp_path / "ds"
    stats = json.loads((root / "meta/stats.json").read_text())
    all_state = np.concatenate([small_episode(schema.features, 1, e, n)[0]["observation.state"]
                                for e, n in enumerate(LENGTHS)])
    np.testing.assert_allclose(stats["observation.state"]["mean"], all_state.mean(axis=0), rtol=1e-5)
    np.testing.assert_allclose(stats["observation.state"]["std"], all_state.std(axis=0), rtol=1e-5)
    np.testing.assert_allclose(stats["observation.state"]["min"], all_state.min(axis=0))
    assert stats["observation.state"]["count"] == [sum(LENGTHS)]
    img = np.asarray(stats["observation.images.primary"]["std"])
    assert img.shape == (3, 1, 1) and np.all(img > 0)
    source = json.loads((root / "lola/source.json").read_text())
    assert source == schema.source
    r = DatasetReader(root)
    ep_stats = r.episode_stats(2)
    cols, _ = small_episode(schema.features, 1, 2, LENGTHS[2])
    np.testing.assert_allclose(ep_stats["action"]["max"], cols["action"].max(axis=0))
    assert Store(tmp_path).dataset_names() == ["ds"]
