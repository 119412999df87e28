"""One mixture member bound to its store dataset and sampling cache: everything the sample
assembler needs per dataset, precomputed once (view slots, history offsets, normalizers)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lola_data.cache import SampleCache
from lola_data.errors import StoreError
from lola_data.mixture.bind import Member
from lola_data.mixture.history import history_offsets, timebase_fps
from lola_data.mixture.spec import SampleSpec
from lola_data.store import metadata as md
from lola_data.stream.normalize import Normalizer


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
