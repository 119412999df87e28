"""Which (episode, frame) a dataset's j-th sample is anchored at.

Every frame of every episode is an anchor. A dataset's samples walk a seeded permutation of
its anchors; pass p (samples p*F .. (p+1)*F - 1, F = frames) uses its own permutation, so
each pass visits every anchor exactly once and in a new order. Memory is the episode length
table, O(episodes); no frame-sized array is ever built.
"""

from __future__ import annotations

import numpy as np

from lola_data.mixture.permutation import Permutation


class Anchors:
    def __init__(self, lengths: np.ndarray, key: tuple[int, ...]):
        lengths = np.asarray(lengths, dtype=np.int64)
        if lengths.size == 0 or lengths.min() < 1:
            raise ValueError("every dataset needs at least one episode, and episodes at least one frame")
        self.starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        self.frames = int(lengths.sum())
        self.key = key
        self._perms: dict[int, Permutation] = {}

    def _perm(self, p: int) -> Permutation:
        if p not in self._perms:
            if len(self._perms) > 4:
                self._perms.clear()
            self._perms[p] = Permutation(self.frames, self.key + (p,))
        return self._perms[p]

    def locate(self, ordinals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(episode_index, frame_index) arrays for the given sample ordinals of this dataset."""
        ordinals = np.asarray(ordinals, dtype=np.int64)
        passes, pos = np.divmod(ordinals, self.frames)
        rows = np.empty_like(ordinals)
        for p in np.unique(passes):
            sel = passes == p
            rows[sel] = self._perm(int(p)).apply(pos[sel])
        episode = np.searchsorted(self.starts, rows, side="right") - 1
        return episode, rows - self.starts[episode]
