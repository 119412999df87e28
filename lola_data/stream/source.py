"""One mixture member bound to its store dataset and sampling cache: everything the sample
assembler needs per dataset, precomputed once (view slots, history offsets, normalizers)."""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

import numpy as np

from lola_data.cache import SampleCache
from lola_data.errors import StoreError
from lola_data.mixture.bind import Member
from lola_data.mixture.spec import SampleSpec
from lola_data.store import layout
from lola_data.store import metadata as md
from lola_data.stream.normalize import Normalizer


def timebase_fps(root: Path, fps: int) -> Fraction:
    """The true frame rate, exactly: `lola/source.json` records it where the source's nominal rate
    is not an integer (DobbE, 3.75 Hz, is stored at fps 4 with every frame kept)."""
    path = root / layout.SOURCE_PATH
    rate = md.read_json(path).get("true_fps", fps) if path.exists() else fps
    return Fraction(str(rate))  # the decimal as written, so 3.75 is 15/4


def history_offsets(frames: int, rate: Fraction, *, spacing_s: float | None = None,
                    spacing_frames: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(frame offsets back from t, oldest first; seconds relative to t) of the history window.

    With spacing in frames, history step j is `j * spacing_frames` frames back. With spacing in
    seconds, it is the frame nearest to `t - j * spacing_s`, ties going to the older frame:
    `floor(j * spacing_s * rate + 1/2)` frames back, in exact rational arithmetic (no binary
    rounding of 0.1 or 3.75, no half-to-even). The seconds returned are those of the frames
    used, so a model sees the true spacing where the rate cannot give the asked one.
    """
    if (spacing_s is None) == (spacing_frames is None):
        raise ValueError("give exactly one of spacing_s and spacing_frames")
    steps = range(frames - 1, -1, -1)
    if spacing_frames is not None:
        back = [j * spacing_frames for j in steps]
    else:
        per_step = Fraction(str(spacing_s)) * rate
        back = [math.floor(j * per_step + Fraction(1, 2)) for j in steps]
    back = np.array(back, np.int64)
    return back, np.array([float(-Fraction(int(b)) / rate) for b in back], np.float32)


class DatasetSource:
    def __init__(self, store: Path, member: Member, index: int, sample: SampleSpec):
        root = store / member.store_name
        self.name, self.index, self.root = member.entry.name, index, root
        info = md.read_info(root)
        self.cache = SampleCache(root)
        where = str(root)
        built = self.cache.options
        if built["resize"] != sample.resize:
            raise StoreError(f"{where}: cache was built with resize {built['resize']!r}, the spec asks for "
                             f"{sample.resize!r}; run `lola-data cache build {store} --resize {sample.resize}`")
        views = member.entry.views
        self.explicit_empty = tuple(slot for slot, cam in views.items() if cam is None)
        self.slots = [self._camera(views.get(slot, slot), sample.image_size, where) for slot in sample.views]
        self.history_camera = self._camera(views.get(sample.history_view, sample.history_view), sample.history_size,
                                           where)
        entry = member.entry
        own = entry.history_spacing_s is not None or entry.history_spacing_frames is not None
        spacing = (entry if own else sample)
        self.history_back, self.history_dt = history_offsets(
            sample.history_frames, timebase_fps(root, info["fps"]), spacing_s=spacing.history_spacing_s,
            spacing_frames=spacing.history_spacing_frames)
        self.horizon = member.entry.action_horizon or sample.action_horizon
        stats = self.cache.stats  # frozen with the cached arrays; the cache is stale if stats.json changed
        self.state_norm = self._normalizer(stats, "observation.state", sample.state_width, sample, where)
        self.action_norm = self._normalizer(stats, "action", sample.action_width, sample, where)
        self.tasks = md.read_tasks(root)
        self.episodes = self.cache.episodes  # [E, 2]: first row, length

    def _camera(self, name: str | None, size: int, where: str) -> str | None:
        """The camera for a slot, None when the dataset has none; an error when the cache lacks its size."""
        if name is None or name not in self.cache.cameras:
            return None
        if not self.cache.has(name, size):
            raise StoreError(f"{where}: the cache has no {size}x{size} rendition of camera {name!r}; rebuild it with "
                             f"matching --image-size/--history-size/--history-cameras")
        return name

    def _normalizer(self, stats: dict, key: str, width: int, sample: SampleSpec, where: str) -> Normalizer:
        dim = (self.cache.state if key == "observation.state" else self.cache.action).shape[1]
        if dim > width:
            field = "state_width" if key == "observation.state" else "action_width"
            raise StoreError(f"{where}: {key} has {dim} dimensions, more than the spec's {field} ({width})")
        if dim == 0:
            return Normalizer.identity(0)
        if key not in stats:
            raise StoreError(f"{where}: meta/stats.json has no {key!r}")
        return Normalizer.from_stats(stats[key], sample.normalization, f"{where} {key}")

    @property
    def state_dim(self) -> int:
        return self.state_norm.offset.shape[0]

    @property
    def action_dim(self) -> int:
        return self.action_norm.offset.shape[0]
