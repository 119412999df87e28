"""Camera checks on the sampling cache's small renditions: no video is decoded.

Every frame of every camera is already in the cache, resized (112 px raw by default, 224 px
JPEG). The doctor reads the smallest raw rendition through its memory map on a 1-in-`stride`
pixel grid (about 28 x 28 per frame) of the green plane only, or, for a camera with only JPEG
renditions, decodes each JPEG at 1/8 scale (libjpeg's DCT scaling, no full decode). Reading is
the cost (a 112 px frame is 37 KB, its green plane 12.5 KB), so one plane is read, not three: a
black, blown-out, flat or repeated frame is that in green too. Per frame it keeps three numbers:
mean brightness, pixel standard deviation, and the mean absolute difference from the frame
before; every camera check is a rule on those. A full-resolution decode of the mp4 files, as
the peers do on sampled windows, was rejected: it costs more than every other check together
and still sees only the windows it samples.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from lola_data.cache import layout
from lola_data.doctor.findings import NotApplicable, from_mask, runs
from lola_data.doctor.inputs import DatasetInputs
from lola_data.doctor.rules import Rule

GRID = 28  # pixels per side that the statistics are taken on
GREEN = 1  # the one channel read: the plane nearest luminance (0.59 of Rec. 601 luma), a third of the bytes
CHUNK = 4096  # frames per read


@dataclass(frozen=True)
class CameraStats:
    camera: str
    source: str  # the rendition read: "112 raw" or "224 jpeg at 1/8"
    mean: np.ndarray  # float64 [F], in [0, 1]
    std: np.ndarray  # float64 [F]
    diff: np.ndarray  # float64 [F]: mean |frame - previous frame|; 0 on each episode's first frame


def _grid_stats(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact integer sums on the pixels as they are (cheaper than converting them to floats)."""
    x = frames.reshape(len(frames), -1)
    n = x.shape[1]
    total = x.sum(axis=1, dtype=np.int64)
    small = x.astype(np.int16)
    squares = np.square(small, dtype=np.int32).sum(axis=1, dtype=np.int64)
    mean = total / (255.0 * n)
    std = np.sqrt(np.maximum(squares / n - (total / n) ** 2, 0)) / 255.0
    diff = np.zeros(len(frames))
    diff[1:] = np.abs(small[1:] - small[:-1]).sum(axis=1, dtype=np.int64) / (255.0 * n)
    return mean, std, diff


def camera_stats(d: DatasetInputs, camera: str) -> CameraStats:
    cache = d.cache
    renditions = {int(s): fmt for s, fmt in cache.manifest["cameras"][camera]["renditions"].items()}
    raw = sorted(s for s, fmt in renditions.items() if fmt == "raw")
    parts = []
    if raw:
        size = raw[0]
        arr = np.load(layout.raw_path(cache.dir, camera, size), mmap_mode="r")
        step = max(1, size // GRID)
        for start in range(0, d.frames, CHUNK):
            # the previous frame rides along so each chunk's first difference is real
            lo = max(0, start - 1)
            parts.append((start - lo, _grid_stats(np.ascontiguousarray(arr[lo:start + CHUNK, GREEN, ::step, ::step]))))
        source = f"{size} raw"
    else:
        size = min(renditions)
        blob, idx = layout.jpeg_paths(cache.dir, camera, size)
        offsets = np.load(idx)
        data = np.fromfile(blob, np.uint8)
        small = np.stack([cv2.imdecode(data[offsets[i]:offsets[i + 1]], cv2.IMREAD_REDUCED_COLOR_8)[..., GREEN]
                          for i in range(d.frames)]) if d.frames else np.zeros((0, 1, 1), np.uint8)
        parts.append((0, _grid_stats(small)))
        source = f"{size} jpeg at 1/8"
    mean = np.concatenate([p[1][0][p[0]:] for p in parts])
    std = np.concatenate([p[1][1][p[0]:] for p in parts])
    diff = np.concatenate([p[1][2][p[0]:] for p in parts])
    diff[d.first] = 0
    return CameraStats(camera, source, mean, std, diff)


def _cameras(d: DatasetInputs, stats: dict[str, CameraStats]) -> list[CameraStats]:
    if not stats:
        raise NotApplicable("the dataset has no cameras")
    return list(stats.values())


def _per_frame(d: DatasetInputs, r: Rule, stats: dict[str, CameraStats], test, what: str) -> list:
    """Findings per camera and episode where `test(cam)` flags frames; error only when at least
    `error_share` of the episode's frames are flagged, else a warning (a hand before a wrist
    camera darkens a few frames of a good episode)."""
    out = []
    for cam in _cameras(d, stats):
        mask = test(cam)
        share_needed = r.params.get("error_share")
        for f in from_mask(r, mask, d.episode_of, d.local,
                           lambda e, rows: f"camera {cam.camera}: {len(rows)} of {d.episodes[e, 1]} frames {what} "
                                           f"({cam.source})"):
            length = int(d.episodes[f.episode, 1])
            if share_needed is not None and f.frame_count(length) < share_needed * length:
                f = replace(f, severity="warning")
            out.append(f)
    return out


def camera_black(d, r, stats):
    return _per_frame(d, r, stats, lambda c: c.mean < r["max_mean"], f"darker than {r['max_mean']:.3f} mean")


def camera_overexposed(d, r, stats):
    return _per_frame(d, r, stats, lambda c: c.mean > r["min_mean"], f"brighter than {r['min_mean']:.3f} mean")


def camera_flat(d, r, stats):
    dark, bright = 10 / 255, 245 / 255  # black and blown-out frames are the brightness checks'
    return _per_frame(d, r, stats, lambda c: (c.std < r["max_std"]) & (c.mean >= dark) & (c.mean <= bright),
                      f"nearly uniform (pixel std < {r['max_std']:.3f})")


def camera_frozen(d: DatasetInputs, r: Rule, stats: dict[str, CameraStats]) -> list:
    """A hung camera repeats its last frame while the scene goes on; a still scene looks the same
    to every camera, so another camera's change (or, with one camera, the state's) is the witness
    that the scene did go on. Without it, a rendered scene at rest would read as frozen."""
    state_moved = np.zeros(d.frames, bool)
    values = d.state if d.state.shape[1] else d.action
    state_moved[1:] = np.any(values[1:] != values[:-1], axis=1)
    state_moved &= ~d.first
    cams = _cameras(d, stats)
    out = []
    for cam in cams:
        others = [c for c in cams if c is not cam]
        moved = np.any([c.diff >= r["max_diff"] for c in others], axis=0) if others else state_moved
        # a repeated frame re-encoded (keyframes every 2 frames) still differs by ~1-2/255, so
        # "unchanged" is relative to how much this camera's frames change in general
        typical = np.median(cam.diff[~d.first]) if (~d.first).any() else 0.0
        still = (cam.diff < max(r["max_diff"], r["relative"] * typical)) & moved & ~d.first
        starts, lengths = runs(still, d.first)
        mask = np.zeros(d.frames, bool)
        least = max(r["min_frames"], r["min_seconds"] * d.rate)
        for s, n in zip(starts.tolist(), lengths.tolist()):
            if n + 1 >= least:
                mask[s - 1:s + n] = True
        witness = "the other cameras change" if others else "the state moves"
        out += from_mask(r, mask, d.episode_of, d.local,
                         lambda e, rows, c=cam, w=witness: f"camera {c.camera}: {len(rows)} frames unchanged while {w} "
                                                           f"({c.source})")
    return out


CHECKS = {"camera_black": camera_black, "camera_overexposed": camera_overexposed, "camera_flat": camera_flat,
          "camera_frozen": camera_frozen}
