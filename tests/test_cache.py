"""The sampling cache: built from the store's real videos, equal to them resized, refused when stale."""

from __future__ import annotations

import json

import numpy as np
import pytest

from helpers import FPS, psnr, small_episode, small_features, write_dataset
from lola_data.cache import CacheOptions, SampleCache, build_cache
from lola_data.cache.read import copy_rows, to_planes
from lola_data.cache.resize import fit
from lola_data.cli import main
from lola_data.errors import StoreError
from lola_data.store import DatasetReader, DatasetSchema, DatasetWriter, episode_key
from lola_data.stream.normalize import Normalizer


@pytest.fixture()
def dataset(tmp_path):
    schema = DatasetSchema(fps=FPS, features=small_features(size=64))
    write_dataset(tmp_path / "store", "ds", schema, [12, 7, 9])
    return tmp_path / "store" / "ds", schema


def test_cache_frames_equal_the_decoded_store_frames_resized(dataset):
    root, _ = dataset
    m = build_cache(root, progress=False)
    assert m["frames"] == 28 and set(m["cameras"]) == {"primary", "wrist"}
    reader, cache = DatasetReader(root), SampleCache(root)
    for e in range(3):
        first, n = (int(x) for x in cache.episodes[e])
        video = reader.video_frames(e, "observation.images.primary", np.arange(n))
        image = reader.frames(e, columns=["observation.images.wrist"])["observation.images.wrist"]  # PNG feature
        for size in (224, 112):
            for cam, src in (("primary", video), ("wrist", image)):
                got = np.empty((n, 3, size, size), np.uint8)
                cache.frames(cam, size, np.arange(first, first + n), got)
                want = np.stack([fit(f, size, "stretch") for f in src]).transpose(0, 3, 1, 2)
                floor = 40 if cache.format(cam, size) == "jpeg" else float("inf")  # raw is exact
                assert psnr(got, want) >= floor, (cam, size)
        cols = reader.frames(e, columns=["observation.state", "action", "task_index"])
        assert np.array_equal(cache.state[first:first + n], cols["observation.state"])
        assert np.array_equal(cache.action[first:first + n], cols["action"])
        assert np.array_equal(cache.task_index[first:first + n], cols["task_index"])


def test_history_cameras_limit_the_small_rendition_and_the_stream_says_so(dataset):
    root, _ = dataset
    m = build_cache(root, CacheOptions(history_cameras=("wrist",)), progress=False)
    assert m["cameras"]["primary"]["renditions"] == {"224": "jpeg"}
    assert m["cameras"]["wrist"]["renditions"] == {"224": "jpeg", "112": "raw"}
    cache = SampleCache(root)
    assert cache.has("wrist", 112) and not cache.has("primary", 112)
    with pytest.raises(StoreError, match="no 112x112 rendition of camera 'primary'"):
        cache.frames("primary", 112, np.array([0]), np.empty((1, 3, 112, 112), np.uint8))


def test_bad_cache_options_are_refused(dataset):
    root, _ = dataset
    for opt, msg in ((CacheOptions(image_format="png"), "format 'png'"), (CacheOptions(history_size=224), "differ"),
                     (CacheOptions(resize="fill"), "resize policy")):
        with pytest.raises(StoreError, match=msg):
            build_cache(root, opt, progress=False)


def test_repeated_rows_are_decoded_once_and_all_filled(dataset):
    root, _ = dataset
    build_cache(root, progress=False)
    cache = SampleCache(root)
    out = np.zeros((4, 3, 224, 224), np.uint8)
    cache.frames("primary", 224, np.array([0, 0, 0, 5]), out)
    assert np.array_equal(out[0], out[2]) and not np.array_equal(out[0], out[3])


def test_a_seal_makes_the_cache_stale_and_a_rebuild_fixes_it(dataset):
    root, schema = dataset
    build_cache(root, progress=False)
    with DatasetWriter(root.parent, "ds", schema) as w:
        cols, tasks = small_episode(schema.features, 0, 3, 6)
        w.add_episode(episode_key(3), cols, tasks)
    with pytest.raises(StoreError, match="stale sampling cache: .* since it was built; run .lola-data cache build"):
        SampleCache(root)
    assert build_cache(root, progress=False)["frames"] == 34
    assert SampleCache(root).episodes.shape == (4, 2)


def test_missing_cache_is_a_one_line_error_and_cli_builds_it(dataset, capsys):
    root, _ = dataset
    with pytest.raises(StoreError, match="no sampling cache; run `lola-data cache build"):
        SampleCache(root)
    assert main(["cache", "build", str(root.parent), "--resize", "pad"]) == 0
    assert "ok  ds: 28 frames" in capsys.readouterr().out
    assert json.loads((root / "lola/cache/manifest.json").read_text())["options"]["resize"] == "pad"
    assert main(["cache", "build", str(root.parent), "--datasets", "nope"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("lola-data: error:") and "nope" in err and "\n" not in err


@pytest.mark.parametrize("policy", ["stretch", "pad", "crop"])
def test_resize_policies_give_squares_and_keep_content_where_promised(policy):
    img = np.zeros((60, 120, 3), np.uint8)
    img[:, 30:90] = 200  # a centred square
    out = fit(img, 112, policy)
    assert out.shape == (112, 112, 3)
    if policy == "crop":
        assert out.min() >= 199  # the centre square is all that is kept
    if policy == "pad":
        assert not out[:20].any() and out[56, 56].min() >= 199  # letterboxed top, content in the middle


@pytest.mark.parametrize("mode", ["mean_std", "q01_q99"])
def test_normalization_round_trips_and_maps_quantiles_to_unit_range(mode):
    rng = np.random.default_rng(0)
    x = rng.normal(3, 2, size=(1000, 4)).astype(np.float32)
    x[:, 3] = 7.0  # a constant dimension stays finite
    stats = {"mean": x.mean(0), "std": x.std(0), "q01": np.quantile(x, 0.01, 0), "q99": np.quantile(x, 0.99, 0)}
    n = Normalizer.from_stats(stats, mode, "test")
    y = n.normalize(x)
    assert np.isfinite(y).all()
    assert np.allclose(n.denormalize(y), x, atol=1e-5)
    if mode == "q01_q99":
        assert np.allclose(n.normalize(stats["q99"])[:3], 1, atol=1e-5)
        assert np.allclose(n.normalize(stats["q01"])[:3], -1, atol=1e-5)
    else:
        assert np.allclose(y[:, :3].mean(0), 0, atol=1e-5) and np.allclose(y[:, :3].std(0), 1, atol=1e-4)
    with pytest.raises(StoreError, match="q01"):
        Normalizer.from_stats({"mean": 0}, "q01_q99", "where")


@pytest.mark.parametrize("rows", [[5, 6, 7, 8], [3, 3, 3, 4, 5], [0, 0, 0, 0], [9], [2, 4, 5, 5, 1, 2], [7, 6, 5]])
def test_copy_rows_equals_a_gather_for_runs_repeats_and_jumps(rows):
    src = np.random.default_rng(0).integers(0, 255, (10, 3, 4, 4), dtype=np.uint8)
    out = np.zeros((len(rows), 3, 4, 4), np.uint8)
    copy_rows(src, rows, out)
    np.testing.assert_array_equal(out, src[rows])


def test_to_planes_writes_channel_first_in_place_even_into_a_strided_array():
    img = np.random.default_rng(1).integers(0, 255, (6, 5, 3), dtype=np.uint8)
    dense = np.zeros((3, 6, 5), np.uint8)
    to_planes(img, dense)
    np.testing.assert_array_equal(dense, img.transpose(2, 0, 1))
    strided = np.zeros((3, 6, 10), np.uint8)[:, :, ::2]  # cv2.split would write elsewhere: the fallback copies
    to_planes(img, strided)
    np.testing.assert_array_equal(strided, img.transpose(2, 0, 1))
