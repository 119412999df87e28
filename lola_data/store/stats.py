"""Per-episode and global feature statistics in LeRobot's layout.

Every feature gets min, max, mean, std, count and the quantiles q01, q10, q50, q90, q99.
Vectors give arrays of length D. Images give per-channel arrays shaped (3, 1, 1) over pixels
scaled to [0, 1], computed in float64 (LeRobot before 0.6.0 computed them on uint8 and got
std = 0). Image quantiles are exact: uint8 pixels have 256 values, so a histogram per channel
holds everything np.quantile would need. Frames are subsampled per episode as LeRobot does.

Global stats merge the episodes as LeRobot 0.6.1 does: count-weighted means, pooled variance,
min of mins, max of maxes, and count-weighted quantiles (an approximation: quantiles have no
exact merge).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
QUANTILE_KEYS = tuple(f"q{int(round(q * 100)):02d}" for q in QUANTILES)
STAT_KEYS = ("min", "max", "mean", "std", "count") + QUANTILE_KEYS

Stats = dict[str, np.ndarray]


def sample_indices(length: int) -> np.ndarray:
    """Frames used for image stats: about length**0.75, at least 100 (or all), at most 10k."""
    low = min(100, length)
    num = max(low, min(int(length ** 0.75), 10_000))
    return np.round(np.linspace(0, length - 1, num)).astype(int)


def _downsample(frames: np.ndarray, target: int = 150, threshold: int = 300) -> np.ndarray:
    h, w = frames.shape[1:3]
    if max(h, w) < threshold:
        return frames
    step = max(1, int(max(h, w) / target))
    return frames[:, ::step, ::step]


def _quantiles_from_histogram(hist: np.ndarray, qs: Sequence[float]) -> np.ndarray:
    """np.quantile's 'linear' method on data given as counts of the values 0..len(hist)-1."""
    cum = np.cumsum(hist)
    n = cum[-1]
    out = []
    for q in qs:
        pos = (n - 1) * q
        lo, frac = int(np.floor(pos)), pos - np.floor(pos)
        v_lo = int(np.searchsorted(cum, lo, side="right"))
        v_hi = int(np.searchsorted(cum, min(lo + 1, n - 1), side="right"))
        out.append(v_lo + frac * (v_hi - v_lo))
    return np.asarray(out, dtype=np.float64)


def image_stats(frames: np.ndarray) -> Stats:
    """frames: uint8 [T, H, W, 3]. Returns per-channel stats shaped (3, 1, 1) in [0, 1]."""
    return sampled_image_stats(frames[sample_indices(len(frames))])


def sampled_image_stats(sampled: np.ndarray) -> Stats:
    """`image_stats` of an episode given only its frames at `sample_indices(T)` (a video that is
    not decoded whole)."""
    picked = _downsample(sampled)
    pixels = picked.reshape(-1, 3)
    hists = np.stack([np.bincount(pixels[:, c], minlength=256) for c in range(3)])
    values = np.arange(256, dtype=np.float64)
    n = hists.sum(axis=1)
    mean = hists @ values / n
    var = hists @ (values ** 2) / n - mean ** 2
    nonzero = hists > 0
    stats = {
        "min": np.array([values[nz].min() for nz in nonzero]),
        "max": np.array([values[nz].max() for nz in nonzero]),
        "mean": mean,
        "std": np.sqrt(np.maximum(var, 0.0)),
    }
    qv = np.stack([_quantiles_from_histogram(h, QUANTILES) for h in hists], axis=1)  # [5, 3]
    out = {k: (v / 255.0).reshape(3, 1, 1) for k, v in stats.items()}
    for key, row in zip(QUANTILE_KEYS, qv):
        out[key] = (row / 255.0).reshape(3, 1, 1)
    out["count"] = np.array([len(picked)], dtype=np.int64)
    return out


def vector_stats(values: np.ndarray) -> Stats:
    """values: [T] or [T, D] numbers. Returns arrays of length D (1 for scalars)."""
    x = np.asarray(values, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    out = {
        "min": x.min(axis=0), "max": x.max(axis=0),
        "mean": x.mean(axis=0), "std": x.std(axis=0),
        "count": np.array([len(x)], dtype=np.int64),
    }
    for key, q in zip(QUANTILE_KEYS, np.quantile(x, QUANTILES, axis=0)):
        out[key] = q
    return out


def aggregate(per_episode: Sequence[Stats]) -> Stats:
    """Merge one feature's stats over episodes (or over already merged groups)."""
    means = np.stack([s["mean"] for s in per_episode])
    counts = np.array([float(s["count"].reshape(-1)[0]) for s in per_episode])
    w = counts.reshape((-1,) + (1,) * (means.ndim - 1))
    total = counts.sum()
    mean = (means * w).sum(axis=0) / total
    variances = np.stack([s["std"] ** 2 for s in per_episode])
    var = ((variances + (means - mean) ** 2) * w).sum(axis=0) / total
    out = {
        "min": np.min(np.stack([s["min"] for s in per_episode]), axis=0),
        "max": np.max(np.stack([s["max"] for s in per_episode]), axis=0),
        "mean": mean,
        "std": np.sqrt(np.maximum(var, 0.0)),
        "count": np.array([int(total)], dtype=np.int64),
    }
    for key in QUANTILE_KEYS:
        out[key] = (np.stack([s[key] for s in per_episode]) * w).sum(axis=0) / total
    return out


def aggregate_all(per_episode: Sequence[Mapping[str, Stats]]) -> dict[str, Stats]:
    keys = list(per_episode[0]) if per_episode else []
    return {k: aggregate([ep[k] for ep in per_episode]) for k in keys}


def to_json(stats: Mapping[str, Stats]) -> dict:
    return {k: {s: np.asarray(v).tolist() for s, v in st.items()} for k, st in stats.items()}


def from_json(blob: Mapping) -> dict[str, Stats]:
    return {k: {s: np.asarray(v, dtype=np.int64 if s == "count" else np.float64) for s, v in st.items()}
            for k, st in blob.items()}
