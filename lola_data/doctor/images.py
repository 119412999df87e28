"""Camera checks on per-frame statistics the sampling cache's build stored: no video is decoded,
and no rendition is read.

Per frame and camera the cache holds three numbers (cache/frame_stats.py): mean brightness,
pixel standard deviation, and the mean absolute difference from the frame before, taken by the
build on the camera's smallest raw rendition (a 28 x 28 grid of its green plane) as it wrote it.
Every camera check is a rule on those. Reading them is 24 bytes a frame and camera.

Rejected: taking the numbers from the stored renditions at doctor time (the first version): 12.5 KB
read per frame and camera, 74 CPU-ms per 10,000 frames per camera, twice the doctor's budget.
And a full-resolution decode of the mp4 files, as the peers do on sampled windows: it costs more
than every other check together and still sees only the windows it samples.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from lola_data.doctor.findings import NotApplicable, from_mask, runs
from lola_data.doctor.inputs import DatasetInputs
from lola_data.doctor.rules import Rule


@dataclass(frozen=True)
class CameraStats:
    camera: str
    source: str  # the rendition the build measured: "112 raw", or "224 px before JPEG" without a raw one
    mean: np.ndarray  # float64 [F], in [0, 1]
    std: np.ndarray  # float64 [F]
    diff: np.ndarray  # float64 [F]: mean |frame - previous frame|; 0 on each episode's first frame


def camera_stats(d: DatasetInputs, camera: str) -> CameraStats:
    """The cache's statistics of one camera, checked against their CRCs as they are read."""
    arr = d.cache.frame_stats(camera)
    return CameraStats(camera, d.cache.manifest["cameras"][camera]["stats"]["source"],
                       arr[:, 0], arr[:, 1], arr[:, 2])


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
