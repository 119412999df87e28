"""Global sample index -> (dataset, episode, frame): the whole order as a pure function.

Global batch `s` holds samples s*G .. s*G + G - 1. Its per-dataset counts come from the
carry-over quota; the G slots are dealt to datasets in a seeded order (so every rank's slice
is a mix) by the project's own keyed permutation; a dataset's m-th slot in the batch is its sample number `C_k(s) + m`, located by
`Anchors`. Ranks take contiguous slices of the global batch; DataLoader workers take whole
steps round-robin. Any layout therefore reproduces the single-process sequence, and resuming
needs only the step number.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Sequence

import numpy as np

from lola_data.mixture.anchors import Anchors
from lola_data.mixture.permutation import Permutation
from lola_data.mixture.quota import Quota

_DEAL = 0x5107  # keys the per-batch slot deal apart from the anchor permutations


@dataclass(frozen=True)
class Rows:
    """Where each sample of a (slice of a) global batch comes from."""

    global_index: np.ndarray  # int64
    dataset: np.ndarray  # index into the bound mixture's present datasets
    episode: np.ndarray
    frame: np.ndarray

    def __len__(self) -> int:
        return len(self.global_index)


class Schedule:
    def __init__(self, episode_lengths: Sequence[np.ndarray], weights: Sequence[Fraction], global_batch: int,
                 seed: int, kept: Sequence[np.ndarray | None] | None = None):
        """`kept`: per dataset, the anchor rows its frame filters kept (None: every frame)."""
        if len(episode_lengths) != len(weights):
            raise ValueError("one weight per dataset")
        kept = [None] * len(weights) if kept is None else list(kept)
        self.global_batch = global_batch
        self.seed = seed
        self.quota = Quota(weights, global_batch)
        self.anchors = [Anchors(lengths, (seed, k), keep)
                        for k, (lengths, keep) in enumerate(zip(episode_lengths, kept))]

    def labels(self, step: int) -> tuple[np.ndarray, np.ndarray]:
        """(dataset, ordinal within dataset) of every slot of global batch `step`."""
        counts = self.quota.step_counts(step)
        before = self.quota.counts_before(step)
        labels = np.repeat(np.arange(len(counts)), counts)
        labels = labels[Permutation(self.global_batch, (self.seed, step, _DEAL)).apply(np.arange(self.global_batch))]
        order = np.argsort(labels, kind="stable")
        first = np.concatenate([[0], np.cumsum(counts)[:-1]])
        nth = np.empty(self.global_batch, np.int64)
        nth[order] = np.arange(self.global_batch) - first[labels[order]]
        return labels, before[labels] + nth

    def rows(self, step: int, rank: int = 0, world_size: int = 1) -> Rows:
        """This rank's contiguous slice of global batch `step`."""
        if self.global_batch % world_size:
            raise ValueError(f"global batch {self.global_batch} does not divide by world size {world_size}")
        if not 0 <= rank < world_size:
            raise ValueError(f"rank {rank} is outside world size {world_size}")
        per = self.global_batch // world_size
        lo, hi = rank * per, (rank + 1) * per
        labels, ordinals = self.labels(step)
        labels, ordinals = labels[lo:hi], ordinals[lo:hi]
        episode = np.empty(per, np.int64)
        frame = np.empty(per, np.int64)
        for k in np.unique(labels):
            sel = labels == k
            episode[sel], frame[sel] = self.anchors[k].locate(ordinals[sel])
        return Rows(step * self.global_batch + np.arange(lo, hi), labels, episode, frame)

    def sample(self, global_index: int) -> tuple[int, int, int]:
        """(dataset, episode, frame) of one global sample index."""
        step, pos = divmod(int(global_index), self.global_batch)
        labels, ordinals = self.labels(step)
        e, f = self.anchors[labels[pos]].locate(ordinals[pos:pos + 1])
        return int(labels[pos]), int(e[0]), int(f[0])
