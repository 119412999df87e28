"""Stats are computed correctly: images per channel in [0, 1] in float, merges equal pooled stats."""

from __future__ import annotations

import numpy as np

from lola_data.store import stats as st


def test_image_stats_match_numpy_on_float_pixels():
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (20, 16, 24, 3), dtype=np.uint8)
    frames[..., 2] //= 4  # give channels different distributions
    s = st.image_stats(frames)
    px = frames.reshape(-1, 3).astype(np.float64) / 255.0
    for key, ref in [("mean", px.mean(0)), ("std", px.std(0)), ("min", px.min(0)), ("max", px.max(0))]:
        assert s[key].shape == (3, 1, 1)
        np.testing.assert_allclose(s[key].ravel(), ref, rtol=1e-9, atol=1e-12)
    for key, q in zip(st.QUANTILE_KEYS, st.QUANTILES):
        np.testing.assert_allclose(s[key].ravel(), np.quantile(px, q, axis=0), rtol=1e-9, atol=1e-12)
    assert s["std"].min() > 0.05  # the pre-0.6.0 LeRobot bug gave exactly 0
    assert s["count"].tolist() == [20]


def test_vector_stats_and_merge_equal_the_pooled_data():
    rng = np.random.default_rng(1)
    parts = [rng.normal(i, 1 + i, size=(n, 4)) for i, n in enumerate([5, 17, 9])]
    merged = st.aggregate([st.vector_stats(p) for p in parts])
    pooled = np.concatenate(parts)
    np.testing.assert_allclose(merged["mean"], pooled.mean(0))
    np.testing.assert_allclose(merged["std"], pooled.std(0))
    np.testing.assert_allclose(merged["min"], pooled.min(0))
    np.testing.assert_allclose(merged["max"], pooled.max(0))
    assert merged["count"].tolist() == [31]
    # Merged quantiles are LeRobot's count-weighted average: bounded by the parts' values.
    q = np.stack([st.vector_stats(p)["q50"] for p in parts])
    assert np.all(merged["q50"] >= q.min(0)) and np.all(merged["q50"] <= q.max(0))


def test_image_frames_are_subsampled_like_lerobot():
    assert len(st.sample_indices(50)) == 50
    idx = st.sample_indices(5000)
    assert len(idx) == int(5000 ** 0.75) and idx[0] == 0 and idx[-1] == 4999
