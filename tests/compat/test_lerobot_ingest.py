"""LeRobot 0.6.1 as the oracle for `convert lerobot` and `export --format lerobot-v2.1`.

The same v2.1 dataset (generated from real info.json structures) is converted by LeRobot's own
`convert_dataset_v21_to_v30` script and by our ingest; LeRobot then loads both, and they must
hold the same frames and values. Our v2.1 export, converted back by that script, must load
in LeRobot exactly as the store dataset it was exported from."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from lerobot_fixtures import write_lerobot
from converters.lerobot.convert import LeRobotOptions, run_lerobot
from lola_data.export import export_lerobot_v21
from lola_data.store import Store

LENGTHS = [9, 6, 8]
CAMERAS = {  # structure -> (their camera key -> our camera key)
    "v2.1_so101-round4.json": {"observation.images.global": "observation.images.primary",
                               "observation.images.wrist": "observation.images.wrist"},
    "v2.1_piper-pi05.json": {"image": "observation.images.primary", "wrist_image": "observation.images.wrist"},
}
RENAMED = {"state": "observation.state", "actions": "action"}


def _same_frames(theirs: dict, ours: dict, cameras: dict[str, str], values: tuple[str, ...]) -> None:
    assert int(theirs["num_frames"]) == int(ours["num_frames"]) == sum(LENGTHS)
    for key in ("episode_index", "frame_index", "index", "timestamp", "task_index"):
        np.testing.assert_array_equal(theirs[key], ours[key], err_msg=key)
    assert theirs["task"].tolist() == ours["task"].tolist()
    for key in values:
        np.testing.assert_array_equal(theirs[key], ours[RENAMED.get(key, key)], err_msg=key)
    for their_key, our_key in cameras.items():
        a, b = theirs[their_key], ours[our_key]
        if a.dtype != np.uint8:  # a camera key outside observation.images.: LeRobot's float CHW in [0, 1]
            a = np.clip(np.round(np.moveaxis(a, -3, -1) * 255.0), 0, 255).astype(np.uint8)
        np.testing.assert_array_equal(a, b, err_msg=their_key)  # copied packets: the same decoded frames


@pytest.mark.parametrize("structure", sorted(CAMERAS))
def test_our_ingest_holds_what_lerobots_converter_holds(tmp_path, lerobot, structure):
    src = tmp_path / "src"
    write_lerobot(src, structure, LENGTHS, size=(48, 64))
    theirs_root = tmp_path / "by_lerobot"
    shutil.copytree(src, theirs_root)
    theirs = lerobot("convert21", str(theirs_root), str(tmp_path / "theirs.npz"), out=tmp_path / "theirs.npz")

    store = tmp_path / "store"
    run_lerobot(src, store, LeRobotOptions(name="ours", progress=False, cache=False))
    ours = lerobot("load", str(store / "ours"), str(tmp_path / "ours.npz"), "{}", out=tmp_path / "ours.npz")
    assert ours["warnings"].tolist() == []
    values = ("observation.state", "action") if "so101" in structure else ("state", "actions")
    _same_frames(theirs, ours, CAMERAS[structure], values)

    # Our v3.0 path on LeRobot's own v3.0 output gives the dataset our v2.1 path gave.
    run_lerobot(theirs_root, store, LeRobotOptions(name="via_lerobot", progress=False, cache=False))
    a, b = Store(store).open("ours"), Store(store).open("via_lerobot")
    assert a.tasks == b.tasks and a.num_episodes == b.num_episodes == len(LENGTHS)
    for e, n in enumerate(LENGTHS):
        fa, fb = a.frames(e), b.frames(e)
        for key in fa:
            np.testing.assert_array_equal(fa[key], fb[key], err_msg=key)
        for key in a.features.video_keys:
            np.testing.assert_array_equal(a.video_frames(e, key, np.arange(n)), b.video_frames(e, key, np.arange(n)))


def test_our_v21_export_converted_back_by_lerobot_equals_the_store_dataset(tmp_path, lerobot):
    src = tmp_path / "src"
    write_lerobot(src, "v2.1_so101-round4.json", LENGTHS, size=(48, 64))
    store = tmp_path / "store"
    run_lerobot(src, store, LeRobotOptions(name="ds", progress=False, cache=False))
    exported = tmp_path / "exported"
    export_lerobot_v21(store / "ds", exported)
    assert (exported / "meta" / "modality.json").exists()
    back = lerobot("convert21", str(exported), str(tmp_path / "back.npz"), out=tmp_path / "back.npz")
    direct = lerobot("load", str(store / "ds"), str(tmp_path / "direct.npz"), "{}", out=tmp_path / "direct.npz")
    cameras = {k: k for k in ("observation.images.primary", "observation.images.wrist")}
    _same_frames(back, direct, cameras, ("observation.state", "action"))
