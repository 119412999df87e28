"""LeRobot 0.6.1 itself loads our stores, value for value; and our reader reads LeRobot's own."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from helpers import FPS, psnr, small_episode, small_features, write_dataset
from lola_data.store import DatasetReader, DatasetSchema, validate_dataset

LENGTHS = [6, 9, 4, 8, 7]
SOURCE_PSNR_DB = 30.0   # decoded AV1 (crf 30) against the frames we encoded
DECODER_PSNR_DB = 45.0  # LeRobot's PyAV decode against ours: same bitstream, same decoder family
DELTA_S = {"observation.state": [-0.2, -0.1, 0.0], "action": [0.0, 0.1, 0.2, 0.3]}

STORES = {
    # several data and video files, a chunk rollover, several tasks, video and image features
    "video+image, small caps": dict(video=True, image=True, data_file_mb=0.003, video_file_mb=0.01, chunks_size=2),
    "images only": dict(video=False, image=True, data_file_mb=100, video_file_mb=200, chunks_size=1000),
}


def _expected(schema: DatasetSchema) -> tuple[dict, list[str], list[int], list[int]]:
    cols: dict[str, list] = {}
    tasks, episode, frame = [], [], []
    for e, n in enumerate(LENGTHS):
        c, t = small_episode(schema.features, 0, e, n)
        for k, v in c.items():
            cols.setdefault(k, []).append(v)
        tasks += t
        episode += [e] * n
        frame += list(range(n))
    return {k: np.concatenate(v) for k, v in cols.items()}, tasks, episode, frame


def _window(values: np.ndarray, episode: list[int], frame: list[int], deltas: list[float]):
    """What LeRobot should return: indices clamped to the episode, pads where they fell outside."""
    starts = np.cumsum([0] + LENGTHS)
    out, pads = [], []
    for e, f in zip(episode, frame):
        raw = np.array([f + round(d * FPS) for d in deltas])
        clamped = np.clip(raw, 0, LENGTHS[e] - 1)
        out.append(values[starts[e] + clamped])
        pads.append((raw < 0) | (raw >= LENGTHS[e]))
    return np.stack(out), np.stack(pads)


@pytest.mark.parametrize("name", sorted(STORES))
def test_lerobot_loads_our_store(tmp_path, lerobot, name):
    opts = dict(STORES[name])
    features = small_features(video=opts.pop("video"), image=opts.pop("image"))
    schema = replace(DatasetSchema(fps=FPS, features=features, robot_type="test_arm"), **opts)
    write_dataset(tmp_path, "ds", schema, LENGTHS)
    root = tmp_path / "ds"
    validate_dataset(root)
    if name.endswith("small caps"):
        assert len(list(root.glob("data/*/*.parquet"))) >= 3 and len(list(root.glob("data/*"))) >= 2
        assert len(list(root.glob("videos/*/*/*.mp4"))) >= 3
    camera = "observation.images.primary" if features.video_keys else "observation.images.wrist"
    deltas = {**DELTA_S, camera: [-0.1, 0.0]}
    got = lerobot("load", str(root), str(tmp_path / "lr.npz"), json.dumps(deltas), out=tmp_path / "lr.npz")

    assert got["warnings"].tolist() == []
    cols, tasks, episode, frame = _expected(schema)
    assert int(got["num_frames"]) == sum(LENGTHS) and int(got["num_episodes"]) == len(LENGTHS)
    for key in ("observation.state", "action"):
        np.testing.assert_array_equal(got[key], cols[key])
    np.testing.assert_array_equal(got["observation.reward"], cols["observation.reward"])
    assert got["task"].tolist() == tasks
    np.testing.assert_array_equal(got["episode_index"], episode)
    np.testing.assert_array_equal(got["frame_index"], frame)
    np.testing.assert_array_equal(got["index"], np.arange(sum(LENGTHS)))
    np.testing.assert_allclose(got["timestamp"], np.array(frame) / FPS, atol=1e-6)
    np.testing.assert_array_equal(got["observation.images.wrist"], cols["observation.images.wrist"])  # PNG: exact
    if features.video_keys:
        assert psnr(got[camera], cols[camera]) > SOURCE_PSNR_DB
        ours = DatasetReader(root)
        decoded = np.concatenate([ours.video_frames(e, camera, np.arange(n)) for e, n in enumerate(LENGTHS)])
        assert psnr(got[camera], decoded) > DECODER_PSNR_DB

    for key, d in deltas.items():
        want, pads = _window(cols[key], episode, frame, d)
        np.testing.assert_array_equal(got[f"window/{key}_is_pad"], pads, err_msg=key)
        if key.startswith("observation.images.") and key != "observation.images.wrist":
            assert psnr(got[f"window/{key}"], want) > SOURCE_PSNR_DB
        else:
            np.testing.assert_array_equal(got[f"window/{key}"], want, err_msg=key)


def test_our_reader_reads_a_lerobot_written_dataset(tmp_path, lerobot):
    root = tmp_path / "by_lerobot"
    truth = lerobot("write", str(root), str(tmp_path / "truth.npz"), out=tmp_path / "truth.npz")
    validate_dataset(root)
    r = DatasetReader(root)
    assert r.num_episodes == 4 and r.num_frames == len(truth["frame_index"])
    for e in range(r.num_episodes):
        sel = truth["episode_index"] == e
        n = int(sel.sum())
        got = r.frames(e)
        np.testing.assert_array_equal(got["observation.state"], truth["observation.state"][sel])
        np.testing.assert_array_equal(got["action"], truth["action"][sel])
        np.testing.assert_array_equal(got["observation.images.wrist"], truth["observation.images.wrist"][sel])
        assert [r.tasks[t] for t in got["task_index"]] == truth["task"][sel].tolist()
        video = r.video_frames(e, "observation.images.front", np.arange(n))
        assert psnr(video, truth["observation.images.front"][sel]) > SOURCE_PSNR_DB
    one = r.frame(2, 3)
    assert one["task"] == "task 2" and one["observation.images.front"].shape == (48, 64, 3)
