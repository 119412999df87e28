"""`convert lerobot` on LeRobot datasets as other labs publish them: a GR00T-style v2.0 set
(tests/gr00t_fixtures.py) converts whole with default flags, its values and frames exact; a
conversion that skips episodes, or a path template that misses the files, exits 1 in one line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from gr00t_fixtures import CAMERA, GHOST, MODALITY, TASKS, read_marks, write_gr00t
from lerobot_fixtures import write_lerobot
from lola_data.cli import main
from lola_data.export import export_lerobot_v21
from lola_data.store import Store, validate_dataset

LENGTHS = [416, 40, 33, 52, 25]  # the first as long as GR00T's: timestamps 0.05 .. 20.80 s


@pytest.fixture(scope="module")
def gr00t(tmp_path_factory):
    """The set converted once with default flags (the cache built too): (source, store dataset, stdout)."""
    tmp = tmp_path_factory.mktemp("gr00t")
    expected = write_gr00t(tmp / "src" / "pnp", LENGTHS)
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(["convert", "lerobot", str(tmp / "src" / "pnp"), "--out", str(tmp / "store")])
    assert rc == 0, out.getvalue()
    return expected, tmp / "store" / "pnp", out.getvalue()


def _rewrite_column(path: Path, key: str, values) -> None:
    table = pq.read_table(path)
    table = table.set_column(table.column_names.index(key), key, pa.array(values, table.schema.field(key).type))
    pq.write_table(table, path)


def _last_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    return err[-1] if err else ""


def test_gr00t_style_set_converts_every_episode_with_default_flags_and_says_what_it_did(gr00t):
    _, root, stdout = gr00t
    assert validate_dataset(root)["episodes"] == len(LENGTHS)
    r = Store(root.parent).open(root.name)
    assert r.fps == 20 and r.num_frames == sum(LENGTHS)
    assert r.features.video_keys == [CAMERA]  # the camera without files is dropped ...
    assert f"dropped {GHOST}: declared in info.json, but no episode has a video file for it" in stdout  # ... aloud
    assert f"5 episode(s): no frame_index column; frame_index taken from row order" in stdout
    assert f"5 episode(s): {CAMERA}: timestamps run 1 frame(s) (0.0500s) late against the video" in stdout
    report = json.loads(sorted((root.parent / ".reports").glob("convert-lerobot-*.json"))[-1].read_text())
    assert report["datasets"][0]["skipped"] == [] and report["datasets"][0]["episodes"] == len(LENGTHS)
    assert GHOST in report["datasets"][0]["dropped"]


def test_float64_state_and_action_are_stored_as_their_nearest_float32(gr00t):
    expected, root, _ = gr00t
    r = Store(root.parent).open(root.name)
    for e, values in enumerate(expected["episodes"]):
        got = r.frames(e)
        for key in ("observation.state", "action"):
            assert got[key].dtype == np.float32
            np.testing.assert_array_equal(got[key], values[key].astype(np.float32))  # IEEE round to nearest
        np.testing.assert_array_equal(got["next.reward"], values["next.reward"])  # float64 kept as it is
    assert float(r.frames(0)["observation.state"][0, 0]) == 0.10000000149011612  # float32's nearest to 0.1


def test_each_row_shows_the_video_frame_of_its_row_order_under_one_frame_late_timestamps(gr00t):
    _, root, _ = gr00t
    r = Store(root.parent).open(root.name)
    for e, n in enumerate(LENGTHS):
        episode, frame = read_marks(r.video_frames(e, CAMERA, np.arange(n)))
        np.testing.assert_array_equal(episode, np.full(n, e))
        np.testing.assert_array_equal(frame, np.arange(n))  # row k is source frame k: first row, first frame
        np.testing.assert_allclose(r.frames(e)["timestamp"], np.arange(n) / 20, atol=1e-6)


def test_task_columns_keep_their_texts_and_modality_json_goes_to_lola_and_back_out(gr00t, tmp_path):
    expected, root, _ = gr00t
    r = Store(root.parent).open(root.name)
    for e in range(len(LENGTHS)):
        got = r.frames(e)
        assert [r.tasks[t] for t in got["annotation.human.action.task_description"]] == expected["tasks"][e]
        assert [r.tasks[t] for t in got["annotation.human.validity"]] == expected["validity"][e]
    assert json.loads((root / "lola" / "modality.json").read_text()) == MODALITY
    export_lerobot_v21(root, tmp_path / "v21")
    assert json.loads((tmp_path / "v21/meta/modality.json").read_text()) == MODALITY
    columns = pq.read_schema(tmp_path / "v21/data/chunk-000/episode_000000.parquet").names
    assert {"annotation.human.action.task_description", "annotation.human.validity"} <= set(columns)


def test_task_columns_follow_the_tasks_when_their_indices_are_renumbered(tmp_path):
    expected = write_gr00t(tmp_path / "src", [12, 9], task_ids=(2, 5, 9))  # gaps: renumbered 0..2
    assert main(["convert", "lerobot", str(tmp_path / "src"), "--out", str(tmp_path / "store"), "--no-cache"]) == 0
    r = Store(tmp_path / "store").open("src")
    assert r.tasks == TASKS
    for e in range(2):
        got = r.frames(e)
        assert [r.tasks[t] for t in got["annotation.human.action.task_description"]] == expected["tasks"][e]
        assert [r.tasks[t] for t in got["annotation.human.validity"]] == expected["validity"][e]


def test_rename_view_renames_the_camera_in_the_kept_modality_json_too(gr00t, tmp_path):
    import shutil

    _, root, _ = gr00t
    copy = tmp_path / "store" / "pnp"
    shutil.copytree(root, copy)
    assert main(["edit", str(copy), "rename-view", "ego_view", "primary"]) == 0
    export_lerobot_v21(copy, tmp_path / "v21")
    got = json.loads((tmp_path / "v21/meta/modality.json").read_text())
    assert got["video"] == {"ego_view": {"original_key": "observation.images.primary"}}
    assert {k: v for k, v in got.items() if k != "video"} == {k: v for k, v in MODALITY.items() if k != "video"}


def test_export_refuses_a_kept_modality_json_naming_a_camera_the_dataset_lost(gr00t, tmp_path, capsys):
    _, root, _ = gr00t
    kept = json.loads((root / "lola" / "modality.json").read_text())
    copy = tmp_path / "store" / "pnp"
    import shutil

    shutil.copytree(root, copy)
    kept["video"]["ego_view"]["original_key"] = "observation.images.renamed"
    (copy / "lola" / "modality.json").write_text(json.dumps(kept))
    assert main(["export", str(copy), "--format", "lerobot-v2.1", "--out", str(tmp_path / "v21")]) == 1
    line = _last_line(capsys)
    assert "lola/modality.json: video.ego_view reads 'observation.images.renamed'" in line
    assert not (tmp_path / "v21").exists()


def test_a_conversion_that_skips_episodes_exits_1_unless_skip_bad_accepts_it(tmp_path, capsys):
    src = tmp_path / "src" / "so101"
    write_lerobot(src, "v2.1_so101-round4.json", [8, 6, 7], defects={"gap": 1})
    out = tmp_path / "store"
    assert main(["convert", "lerobot", str(src), "--out", str(out), "--no-cache"]) == 1
    line = _last_line(capsys)
    assert line.startswith("lola-data: error: ") and "1 of 3 episodes skipped" in line
    assert "episode 1: frame 3 is at" in line and "--skip-bad accepts the skips" in line
    assert Store(out).open("so101").num_episodes == 2  # the others stay converted
    assert main(["convert", "lerobot", str(src), "--out", str(tmp_path / "b"), "--no-cache", "--skip-bad"]) == 0
    assert Store(tmp_path / "b").open("so101").num_episodes == 2


def test_timestamps_off_the_video_by_part_of_a_frame_skip_with_that_reason(tmp_path, capsys):
    write_gr00t(tmp_path / "src", [10, 12])
    for e, n in enumerate([10, 12]):
        path = tmp_path / f"src/data/chunk-000/episode_{e:06d}.parquet"
        _rewrite_column(path, "timestamp", (np.arange(n) + 0.5) / 20)
    assert main(["convert", "lerobot", str(tmp_path / "src"), "--out", str(tmp_path / "store"), "--skip-bad"]) == 1
    line = _last_line(capsys)
    assert "every one of the 2 episode(s) was skipped" in line
    assert f"episode 0: {CAMERA}: no frame within" in line and "start at 0.0250s, not a whole number of frames" in line


def test_a_float64_value_beyond_float32_is_a_skip_not_an_inf(tmp_path, capsys):
    expected = write_gr00t(tmp_path / "src", [10, 12])
    state = expected["episodes"][1]["observation.state"].copy()
    state[4, 2] = 1e39
    _rewrite_column(tmp_path / "src/data/chunk-000/episode_000001.parquet", "observation.state", list(state))
    assert main(["convert", "lerobot", str(tmp_path / "src"), "--out", str(tmp_path / "store"), "--no-cache"]) == 1
    assert "episode 1: observation.state: frame 4 holds 1e+39, beyond float32's range" in _last_line(capsys)


@pytest.mark.parametrize("fps, ok", [(20.0, True), (20.5, False), (True, False)])
def test_a_whole_float_fps_is_that_rate_and_any_other_is_one_line(tmp_path, capsys, fps, ok):
    write_gr00t(tmp_path / "src", [10])
    info = json.loads((tmp_path / "src/meta/info.json").read_text())
    info["fps"] = fps
    (tmp_path / "src/meta/info.json").write_text(json.dumps(info))
    rc = main(["convert", "lerobot", str(tmp_path / "src"), "--out", str(tmp_path / "store"), "--no-cache"])
    if ok:
        assert rc == 0 and Store(tmp_path / "store").open("src").fps == 20
    else:
        assert rc == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"fps {fps!r} is not a positive whole number" in err


def test_a_path_template_that_misses_the_files_is_one_line_naming_it(tmp_path, capsys):
    src = tmp_path / "src" / "so101"
    write_lerobot(src, "v2.1_so101-round4.json", [6, 5, 7, 6, 5])
    info = json.loads((src / "meta/info.json").read_text())
    info["chunks_size"] = 1  # episode e now in chunk-e; every file is in chunk-000
    (src / "meta/info.json").write_text(json.dumps(info))
    assert main(["convert", "lerobot", str(src), "--out", str(tmp_path / "store")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "info.json: data_path 'data/chunk-{episode_chunk:03d}/" in err
    assert "chunks_size 1 gives data/chunk-001/episode_000001.parquet for episode 1, which does not exist" in err
    assert "(4 of 5 episodes' files are missing)" in err and not (tmp_path / "store" / "so101").exists()
    info["chunks_size"] = 1000
    info["video_path"] = info["video_path"].replace("/episode_", "/ep_")
    (src / "meta/info.json").write_text(json.dumps(info))
    assert main(["convert", "lerobot", str(src), "--out", str(tmp_path / "store")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "info.json: video_path 'videos/chunk-{episode_chunk:03d}/{video_key}/ep_" in err
    assert "(5 of 5 episodes' files are missing)" in err and "episode_000000.mp4 is named by no episode" in err
    info["video_path"] = info["video_path"].replace("{episode_chunk", "{ep_chunk")
    (src / "meta/info.json").write_text(json.dumps(info))
    assert main(["convert", "lerobot", str(src), "--out", str(tmp_path / "store")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "names {ep_chunk}, which LeRobot v2.1 does not fill" in err
