"""Checks on whole episodes: their length, copies of each other, and what LoLA's sample makes of
them (a history window mostly clamped to the first frame, an action chunk mostly past the end).

The LoLA checks use the sample's own arithmetic (`mixture.history.history_offsets`, the spec's
history frames, spacing and horizon per dataset, or the rule's defaults: the paper's 25
consecutive frames and 16-step chunk), so what they flag is what training would read.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from lola_data.doctor.findings import finding, ranges
from lola_data.doctor.inputs import DatasetInputs
from lola_data.doctor.rules import Rule
from lola_data.mixture.history import history_offsets


@dataclass(frozen=True)
class SampleWindow:
    """What a LoLA sample reads around anchor t: `back` frames before it, `horizon` steps ahead."""

    back: np.ndarray  # int64 [N]: frames back from the anchor of each history step
    horizon: int
    origin: str  # "the spec's" or "the rule's"

    @staticmethod
    def of(d: DatasetInputs, history: Rule, horizon: Rule, spec_entry=None) -> "SampleWindow":
        if spec_entry is None:
            back, _ = history_offsets(history["frames"], Fraction(d.fps), spacing_frames=int(history["spacing"]))
            return SampleWindow(back, int(horizon["horizon"]), "the rule's")
        sample, entry = spec_entry
        own = entry.history_spacing_s is not None or entry.history_spacing_frames is not None
        spacing = entry if own else sample
        back, _ = history_offsets(sample.history_frames, Fraction(str(d.rate)), spacing_s=spacing.history_spacing_s,
                                  spacing_frames=spacing.history_spacing_frames)
        return SampleWindow(back, int(entry.action_horizon or sample.action_horizon), "the spec's")


def _anchor_findings(d: DatasetInputs, r: Rule, bad: np.ndarray, what: str) -> list:
    """One finding per episode where more than `episode_fraction` of the anchors are `bad`."""
    share = np.add.reduceat(bad.astype(np.float64), d.episodes[:, 0]) / d.episodes[:, 1]
    out = []
    for e in np.nonzero(share > r["episode_fraction"])[0]:
        first, length = d.episodes[e]
        local = np.nonzero(bad[first:first + length])[0]
        out.append(finding(r, e, f"{share[e]:.0%} of its {length} anchors {what}", ranges(local)))
    return out


def history_clamped(d: DatasetInputs, r: Rule, window: SampleWindow) -> list:
    back = np.sort(window.back)
    before_start = len(back) - np.searchsorted(back, d.local, side="right")  # steps with offset > t
    bad = before_start / len(back) > r["clamped_fraction"]
    return _anchor_findings(d, r, bad, f"have more than {r['clamped_fraction']:g} of their {len(back)}-step history "
                                       f"({window.origin} spacing, up to {int(back.max())} frames back) before "
                                       "the episode start")


def horizon_past_end(d: DatasetInputs, r: Rule, window: SampleWindow) -> list:
    remaining = np.repeat(d.episodes[:, 1], d.episodes[:, 1]) - d.local  # steps t .. end inclusive
    past = np.maximum(window.horizon - remaining, 0)
    bad = past / window.horizon > r["past_fraction"]
    return _anchor_findings(d, r, bad, f"have more than {r['past_fraction']:g} of their {window.horizon}-step "
                                       f"action chunk ({window.origin}) past the episode end")


def short_episode(d: DatasetInputs, r: Rule) -> list:
    lengths = d.episodes[:, 1]
    short = (lengths / d.rate < r["min_seconds"]) | (lengths < r["min_frames"])
    return [finding(r, e, f"{lengths[e]} frames ({lengths[e] / d.rate:.2f} s)") for e in np.nonzero(short)[0]]


def duration_outlier(d: DatasetInputs, r: Rule) -> list:
    lengths = d.episodes[:, 1].astype(np.float64)
    if len(lengths) < 2 or lengths.std() == 0:
        return []
    z = (lengths - lengths.mean()) / lengths.std()
    return [finding(r, e, f"{int(lengths[e])} frames, {z[e]:+.1f} std from the mean {lengths.mean():.0f}")
            for e in np.nonzero(np.abs(z) > r["z"])[0]]


def duplicate_episode(d: DatasetInputs, r: Rule) -> list:
    """Candidates share a length and a fingerprint (first and last rows rounded to `atol`, as
    lerobot-doctor fingerprints); each candidate is then compared in full against earlier ones."""
    values = np.concatenate([d.state, d.action], axis=1)
    atol = max(float(r["atol"]), 1e-12)
    groups: dict[tuple, list[int]] = {}
    for e, (first, length) in enumerate(d.episodes.tolist()):
        ends = values[[first, first + length - 1]]
        groups.setdefault((length, *np.round(ends / atol).astype(np.int64).ravel().tolist()), []).append(e)
    out = []
    for members in groups.values():
        for k, e in enumerate(members[1:], 1):
            fe, le = d.episodes[e]
            for earlier in members[:k]:
                f0 = d.episodes[earlier][0]
                if np.allclose(values[fe:fe + le], values[f0:f0 + le], rtol=0, atol=atol):
                    out.append(finding(r, e, f"state and action equal episode {earlier}'s on all {le} frames"))
                    break
    return out


CHECKS = {"short_episode": short_episode, "duration_outlier": duration_outlier,
          "duplicate_episode": duplicate_episode}
WINDOW_CHECKS = {"history_clamped": history_clamped, "horizon_past_end": horizon_past_end}
