"""convert libero: the release's HDF5 layout (written with h5py, values planted) -> the store."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from converters.libero.cleaning import Cleaning, noop_mask
from converters.libero.convert import LiberoOptions, run_libero
from converters.libero.layout import STATE_NAMES
from libero_helpers import SIZE, planted_demo, write_release
from lola_data.cli import main
from lola_data.store import DatasetReader, validate_store


@pytest.fixture(scope="module")
def converted(tmp_path_factory):
    root = tmp_path_factory.mktemp("libero")
    src = write_release(root / "src")
    opt = LiberoOptions(cleaning=Cleaning(drop_noops=1e-4, rotate_180=True), progress=False)
    return src, root / "store", run_libero(src, root / "store", opt)


def test_suites_become_datasets_with_canonical_views(converted):
    _, store, report = converted
    validate_store(store)
    r = DatasetReader(store / "libero_spatial")
    assert r.info["fps"] == 20
    assert sorted(r.features.video_keys) == ["observation.images.primary", "observation.images.wrist"]
    assert r.features["observation.state"].names == list(STATE_NAMES)
    assert report["suites"]["libero_spatial"]["episodes"] == 2
    assert report["suites"]["libero_goal"]["episodes"] == 1


def test_noops_dropped_exactly_and_values_kept(converted):
    _, store, report = converted
    assert report["suites"]["libero_spatial"]["noops_dropped"] == 3  # planted: steps 0 and 5, then 9
    assert report["suites"]["libero_goal"]["noops_dropped"] == 0
    r = DatasetReader(store / "libero_spatial")
    for e in range(2):
        demo, text, noops = planted_demo("libero_spatial", e)
        keep = np.setdiff1d(np.arange(len(demo.actions)), noops)
        assert r.episode(e).length == len(keep)
        got = r.frames(e, list(range(len(keep))))
        state = np.concatenate([demo.ee_pos, demo.ee_ori, demo.gripper_states, demo.joint_states], 1)[keep]
        np.testing.assert_allclose(got["observation.state"], state.astype(np.float32))
        np.testing.assert_allclose(got["action"][:, :6], demo.actions[keep, :6])
        np.testing.assert_array_equal(got["action"][:, 6], (demo.actions[keep, 6] < 0).astype(np.float32))
        assert r.frame(e, 0)["task"] == text


def test_images_are_rotated_right_way_up(converted):
    _, store, _ = converted
    r = DatasetReader(store / "libero_spatial")
    demo, _, noops = planted_demo("libero_spatial", 1)
    keep = np.setdiff1d(np.arange(len(demo.actions)), noops)
    got = r.video_frames(1, "observation.images.primary", [0, 3]).astype(float)
    upright = demo.agentview_rgb[keep][[0, 3], ::-1, ::-1].astype(float)
    as_stored = demo.agentview_rgb[keep][[0, 3]].astype(float)
    assert got.shape == (2, SIZE, SIZE, 3)
    assert np.abs(got - upright).mean() < 6 < np.abs(got - as_stored).mean()


def test_noop_rule_compares_with_the_last_kept_step():
    a = np.zeros((5, 7))
    a[:, 6] = [-1, -1, 1, 1, -1]
    a[1, :6] = 0.5  # moves
    # step 0: no movement, first step -> no-op; 2: gripper changes vs kept step 1 -> kept;
    # 3: same gripper as 2 -> no-op; 4: gripper changes vs kept step 2 -> kept
    np.testing.assert_array_equal(noop_mask(a, 1e-4), [True, False, False, True, False])


def test_rerun_resumes_and_other_cleaning_is_refused(converted, capsys):
    src, store, _ = converted
    again = run_libero(src, store, LiberoOptions(cleaning=Cleaning(drop_noops=1e-4, rotate_180=True), progress=False,
                                                 cache=False))
    assert again["suites"]["libero_spatial"]["resumed"] == 2 and again["suites"]["libero_spatial"]["episodes"] == 0
    assert main(["convert", "libero", str(src), "--out", str(store), "--no-cache"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "was converted with cleaning" in err[0]


def test_resize_and_bad_file_one_line(tmp_path, capsys):
    src = write_release(tmp_path / "src")
    report = run_libero(src, tmp_path / "store", LiberoOptions(suites=["libero_goal"], cleaning=Cleaning(resize=32),
                                                                 progress=False, cache=False))
    assert report["suites"]["libero_goal"]["frames"] == 10
    assert DatasetReader(tmp_path / "store" / "libero_goal").features["observation.images.wrist"].shape[:2] == (32, 32)
    path = src / "libero_spatial" / "pick_up_the_black_bowl_on_the_plate_demo.hdf5"
    with h5py.File(path, "a") as f:
        del f["data"].attrs["problem_info"]
    assert main(["convert", "libero", str(src / "libero_spatial"), "--out", str(tmp_path / "s2"), "--no-cache"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "problem_info" in err[0]


def test_ray_conversion_survives_a_killed_worker_and_matches_in_process(tmp_path, monkeypatch):
    from converters.ray_pool import KILL_ONCE_ENV
    from converters.libero.release_writer import synthetic_demo, write_task_file

    src = tmp_path / "src"
    for k in range(2):  # two task files: two Ray jobs
        write_task_file(src / "libero_object" / f"task_{k}_demo.hdf5", f"task {k}",
                        [synthetic_demo(20 + 2 * k + d, 9, 32, (4,)) for d in range(2)])
    cleaning = Cleaning(drop_noops=1e-4, rotate_180=True)
    local = run_libero(src, tmp_path / "local", LiberoOptions(cleaning=cleaning, progress=False, cache=False))
    marker = tmp_path / "killed"
    monkeypatch.setenv(KILL_ONCE_ENV, str(marker))
    ray = run_libero(src, tmp_path / "ray", LiberoOptions(cleaning=cleaning, progress=False, cache=False, ray=True))
    assert marker.exists()  # a worker really died after staging a demo
    assert ray["suites"]["libero_object"]["noops_dropped"] == local["suites"]["libero_object"]["noops_dropped"] == 4
    validate_store(tmp_path / "ray")
    a, b = DatasetReader(tmp_path / "local" / "libero_object"), DatasetReader(tmp_path / "ray" / "libero_object")
    assert a.num_episodes == b.num_episodes == 4
    for e in range(4):
        np.testing.assert_array_equal(a.frames(e, [0, 7])["action"], b.frames(e, [0, 7])["action"])
        assert a.frame(e, 0)["task"] == b.frame(e, 0)["task"]
