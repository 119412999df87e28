"""Sample assembly: rows of the schedule -> one batch of LoLA samples (docs/contract.md).

Each batch is three storages carved into its tensors (images, history, the small rest; in shared
memory inside a DataLoader worker, so handing it to the main process copies no pixels), taken
from a `BatchPool` when the caller has one (reused memory: no page faults per batch, see
stream/buffers.py), and filled in place through numpy views: frames go straight from the cache
into the batch. Every field of every row is written, so a reused storage never shows an earlier
batch's values.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import torch

from lola_data.mixture.schedule import Rows
from lola_data.mixture.spec import SampleSpec
from lola_data.stream.buffers import BatchPool, Layout
from lola_data.stream.source import DatasetSource


def _mask_non_finite(values: np.ndarray, mask: np.ndarray) -> int:
    bad = ~np.isfinite(values)
    if not bad.any():
        return 0
    values[bad], mask[bad] = 0, False
    return int(bad.sum())


class Assembler:
    def __init__(self, sources: Sequence[DatasetSource], sample: SampleSpec):
        self.sources, self.sample = list(sources), sample
        self._layouts: dict[int, Layout] = {}

    def layout(self, n: int) -> Layout:
        if n not in self._layouts:
            self._layouts[n] = self._layout(n)
        return self._layouts[n]

    def _layout(self, n: int) -> Layout:
        s = self.sample
        v, hn, h = len(s.views), s.history_frames, s.action_horizon
        shapes = {
            "images": ((n, v, 3, s.image_size, s.image_size), torch.uint8),
            "image_mask": ((n, v), torch.bool),
            "history": ((n, hn, 3, s.history_size, s.history_size), torch.uint8),
            "history_mask": ((n, hn), torch.bool),
            "history_dt": ((n, hn), torch.float32),
            "state": ((n, s.state_width), torch.float32),
            "state_mask": ((n, s.state_width), torch.bool),
            "actions": ((n, h, s.action_width), torch.float32),
            "action_mask": ((n, h, s.action_width), torch.bool),
            "dataset_index": ((n,), torch.int64),
            "episode_index": ((n,), torch.int64),
            "frame_index": ((n,), torch.int64),
            "global_index": ((n,), torch.int64),
            "non_finite": ((n,), torch.int32),  # NaN/inf values of state and actions masked out (fill audit)
        }
        return Layout.of(shapes)

    def batch(self, rows: Rows, pool: BatchPool | None = None) -> dict:
        """The batch of `rows`; in storages from `pool` (their slots under "buffer_slot") or fresh ones."""
        layout = self.layout(len(rows))
        if pool is None:
            slots, out = (), layout.fresh(shared=False)
        else:
            slots, out = pool.take(layout)
        views = {k: t.numpy() for k, t in out.items()}
        out["instruction"], out["dataset"] = [], []
        for b in range(len(rows)):
            src = self.sources[int(rows.dataset[b])]
            text = self._fill(views, b, src, int(rows.episode[b]), int(rows.frame[b]))
            out["instruction"].append(text)
            out["dataset"].append(src.name)
        views["global_index"][:] = rows.global_index
        if pool is not None:
            out["buffer_slot"] = slots
        return out

    def _fill(self, o: dict, b: int, src: DatasetSource, episode: int, t: int) -> str:
        s, cache = self.sample, src.cache
        cache.verify_episode(episode)  # its state, action and task rows against their CRCs, once
        first, length = (int(x) for x in src.episodes[episode])
        row = first + t
        for v, cam in enumerate(src.slots):
            if cam is None:
                o["images"][b, v] = 0
            else:
                cache.frames(cam, s.image_size, np.array([row]), o["images"][b, v:v + 1])
            o["image_mask"][b, v] = cam is not None
        back = t - src.history_back
        if src.history_camera is None:
            o["history"][b] = 0
            o["history_mask"][b] = False
        else:
            cache.frames(src.history_camera, s.history_size, first + np.maximum(back, 0), o["history"][b])
            o["history_mask"][b] = back >= 0
        o["history_dt"][b] = src.history_dt

        ds, da = src.state_dim, src.action_dim
        o["state"][b, ds:] = 0
        o["state"][b, :ds] = src.state_norm.normalize(cache.state[row])
        o["state_mask"][b] = False
        o["state_mask"][b, :ds] = True

        n = min(src.horizon, length - t)  # real actions t .. t+n-1; the rest is padding
        o["actions"][b] = 0
        o["actions"][b, :n, :da] = src.action_norm.normalize(cache.action[row:row + n])
        o["action_mask"][b] = False
        o["action_mask"][b, :n, :da] = True if cache.commanded is None else cache.commanded[row:row + n]
        # A NaN or inf never reaches a batch: the value becomes a masked 0 and is counted.
        o["non_finite"][b] = _mask_non_finite(o["state"][b], o["state_mask"][b]) + \
            _mask_non_finite(o["actions"][b], o["action_mask"][b])

        o["dataset_index"][b], o["episode_index"][b], o["frame_index"][b] = src.index, episode, t
        return src.tasks[int(cache.task_index[row])]
