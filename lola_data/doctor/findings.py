"""A finding: one check's verdict on one episode, with the frames it concerns.

Frames are half-open ranges `[start, stop)` of the episode's own frame numbers; `None` means the
whole episode (a property of the episode, such as its instruction or its length, has no frames
of its own). Checks build findings from flat per-frame masks with `from_mask`, so a check never
loops over frames in Python.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lola_data.doctor.rules import SEVERITIES, Rule


@dataclass(frozen=True)
class Finding:
    check: str
    klass: str
    severity: str
    episode: int
    frames: tuple[tuple[int, int], ...] | None  # None: the whole episode
    message: str

    @property
    def rank(self) -> int:
        return SEVERITIES.index(self.severity)

    def frame_count(self, length: int) -> int:
        return length if self.frames is None else sum(b - a for a, b in self.frames)

    def to_json(self) -> dict:
        return {"check": self.check, "class": self.klass, "severity": self.severity, "episode": self.episode,
                "frames": None if self.frames is None else [list(r) for r in self.frames],
                "message": self.message}


def finding(rule: Rule, episode: int, message: str, frames=None, severity: str | None = None) -> Finding:
    return Finding(rule.id, rule.klass, severity or rule.severity, int(episode),
                   None if frames is None else tuple((int(a), int(b)) for a, b in frames), message)


def ranges(local: np.ndarray) -> list[tuple[int, int]]:
    """Sorted frame numbers -> half-open ranges of consecutive ones."""
    if len(local) == 0:
        return []
    breaks = np.nonzero(np.diff(local) != 1)[0]
    starts = np.concatenate([[local[0]], local[breaks + 1]])
    stops = np.concatenate([local[breaks], [local[-1]]]) + 1
    return list(zip(starts.tolist(), stops.tolist()))


def runs(mask: np.ndarray, first: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Runs of True in a flat per-frame mask that never cross an episode start (`first`):
    (start rows, lengths)."""
    prev = np.concatenate([[False], mask[:-1]]) & ~first
    after = np.concatenate([mask[1:], [False]]) & ~np.concatenate([first[1:], [True]])
    starts, stops = np.nonzero(mask & ~prev)[0], np.nonzero(mask & ~after)[0] + 1
    return starts, stops - starts


class NotApplicable(Exception):
    """A check that cannot run on this dataset; the message says why, and the report shows it."""


def from_mask(rule: Rule, mask: np.ndarray, episode_of: np.ndarray, local: np.ndarray,
              describe) -> list[Finding]:
    """One finding per episode with a flagged frame; `describe(episode, rows)` says what was seen."""
    rows = np.nonzero(mask)[0]
    if len(rows) == 0:
        return []
    eps = episode_of[rows]
    cuts = np.nonzero(np.diff(eps))[0] + 1
    out = []
    for group in np.split(rows, cuts):
        e = int(episode_of[group[0]])
        out.append(finding(rule, e, describe(e, group), ranges(local[group])))
    return out
