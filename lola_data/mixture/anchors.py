"""Which (episode, frame) a dataset's j-th sample is anchored at.

Every frame of every episode is an anchor, unless the spec's frame filters (filters.py) keep
only some. A dataset's samples walk a seeded permutation of its anchors; pass p (samples
p*F .. (p+1)*F - 1, F = anchors) uses its own permutation, so each pass visits every anchor
exactly once and in a new order. Memory is the episode length table, O(episodes), plus the
kept rows when filters removed some.
"""

from __future__ import annotations

import numpy as np

from lola_data.mixture.permutation import Permutation


class Anchors:
    def __init__(self, lengths: np.ndarray, key: tuple[int, ...], kept: np.ndarray | None = None):
        """`kept`: sorted global frame rows that may be anchors (None: every frame)."""
        lengths = np.asarray(lengths, dtype=np.int64)
        if lengths.size == 0 or lengths.min() < 1:
            raise ValueError("every dataset needs at least one episode, and episodes at least one frame")
        self.starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        self.kept = None if kept is None else np.asarray(kept, dtype=np.int64)
        if self.kept is not None and (self.kept.size == 0 or self.kept[-1] >= lengths.sum()):
            raise ValueError("kept anchors must be a non-empty list of the dataset's frame rows")
        self.frames = int(lengths.sum()) if self.kept is None else int(self.kept.size)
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
        if self.kept is not None:
            rows = self.kept[rows]
        episode = np.searchsorted(self.starts, rows, side="right") - 1
        return episode, rows - self.starts[episode]
