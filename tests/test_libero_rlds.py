"""The two LIBERO routes agree: the HDF5 release through `convert libero --drop-noops --rotate-180`
and OpenVLA's no-op RLDS release through `convert oxe` land in the same canonical form."""

from __future__ import annotations

import json

import numpy as np

from converters.libero.cleaning import Cleaning
from converters.libero.convert import LiberoOptions, run_libero
from converters.libero.layout import STATE_NAMES
from converters.oxe.convert import OxeOptions, run_oxe
from converters.oxe.registry import Registry
from converters.oxe.rlds_writer import write_rlds
from libero_helpers import SIZE, no_noops_episode, no_noops_features, planted_demo, write_release
from lola_data.store import DatasetReader
from lola_data.store import layout as store_layout


def test_hdf5_and_no_noops_rlds_routes_agree(tmp_path):
    src = write_release(tmp_path / "hdf5")
    run_libero(src, tmp_path / "store", LiberoOptions(suites=["libero_spatial"], progress=False, cache=False,
                                                       cleaning=Cleaning(drop_noops=1e-4, rotate_180=True)))
    episodes = []
    for e in range(2):
        demo, text, noops = planted_demo("libero_spatial", e)
        episodes.append(no_noops_episode(demo, text, noops, f"demo_{e}"))
    write_rlds(tmp_path / "rlds", "libero_spatial_no_noops", "1.0.0", no_noops_features(SIZE), {"train": [episodes]})
    run_oxe(tmp_path / "rlds", tmp_path / "store", OxeOptions(progress=False, cache=False))

    a = DatasetReader(tmp_path / "store" / "libero_spatial")
    b = DatasetReader(tmp_path / "store" / "libero_spatial_no_noops")
    assert a.info["fps"] == b.info["fps"] == 20
    for key in ("observation.state", "action", "observation.images.primary", "observation.images.wrist"):
        assert a.features[key].shape == b.features[key].shape and a.features[key].names == b.features[key].names
    assert a.features["observation.state"].names == list(STATE_NAMES) == list(Registry().get(b.name).state_names)
    src_a, src_b = (json.loads((r.root / store_layout.SOURCE_PATH).read_text()) for r in (a, b))
    assert src_a["action_encoding"] == src_b["action_encoding"]
    assert a.num_episodes == b.num_episodes == 2
    for e in range(2):
        n = a.episode(e).length
        assert b.episode(e).length == n
        fa, fb = a.frames(e, list(range(n))), b.frames(e, list(range(n)))
        np.testing.assert_array_equal(fa["observation.state"], fb["observation.state"])
        np.testing.assert_array_equal(fa["action"], fb["action"])
        assert a.frame(e, 0)["task"] == b.frame(e, 0)["task"]
        for view in ("primary", "wrist"):
            va = a.video_frames(e, f"observation.images.{view}", [0, n - 1]).astype(float)
            vb = b.video_frames(e, f"observation.images.{view}", [0, n - 1]).astype(float)
            assert np.abs(va - vb).mean() < 4  # AV1 of the raw frames vs AV1 of their JPEGs
