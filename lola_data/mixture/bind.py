"""Bind a mixture spec to a store: find each dataset (by name or alias), weigh it, and turn
the weights into exact target fractions over the datasets present."""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from lola_data.cache.layout import camera_name
from lola_data.errors import SpecError, StoreError
from lola_data.mixture.spec import DatasetEntry, MixtureSpec
from lola_data.store import metadata as md
from lola_data.store.features import FeatureSet
from lola_data.store.reader import Store


@dataclass(frozen=True)
class Member:
    entry: DatasetEntry
    store_name: str | None  # None: not in the store
    frames: int = 0
    episodes: int = 0
    target: Fraction = Fraction(0)

    @property
    def present(self) -> bool:
        return self.store_name is not None


@dataclass(frozen=True)
class BoundMixture:
    spec: MixtureSpec
    store: Path
    members: tuple[Member, ...]  # every enabled spec entry, in spec order
    warning: str | None  # set when datasets were missing and targets renormalized

    @property
    def present(self) -> list[Member]:
        return [m for m in self.members if m.present]

    @property
    def missing(self) -> list[str]:
        return [m.entry.name for m in self.members if not m.present]

    def episode_lengths(self) -> list[np.ndarray]:
        """Episode lengths of each present dataset: the only per-dataset table the sampler keeps."""
        out = []
        for m in self.present:
            root = self.store / m.store_name
            lengths = pq.read_table(md.episode_files(root), columns=["episode_index", "length"])
            order = np.argsort(lengths.column("episode_index").to_numpy())
            out.append(lengths.column("length").to_numpy()[order].astype(np.int64))
        return out


def dataset_cameras(root: Path) -> list[str]:
    """The camera names of a store dataset (`observation.images.<name>` and other visual keys)."""
    features = FeatureSet.from_dict(md.read_info(root)["features"])
    return [camera_name(f.key) for f in features.user if f.is_visual]


def _did_you_mean(name: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(name, choices, n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def check_views(spec: MixtureSpec, present: list[tuple[DatasetEntry, list[str]]], *, partial: bool = False) -> list[str]:
    """Every camera a spec names exists; every slot is filled by some dataset; every dataset fills
    some slot. A slot mapped to null is empty on purpose and passes. With `partial` (datasets of
    the spec missing from the store) an unfilled slot may be filled by a missing dataset: it is
    returned as a warning instead."""
    sample = spec.sample
    slots = list(dict.fromkeys([*sample.views, sample.history_view]))
    filled: dict[str, list[str]] = {slot: [] for slot in slots}
    for d, cams in present:
        i = spec.datasets.index(d)
        for slot in slots:
            cam = d.views.get(slot, slot)
            if cam in cams:
                filled[slot].append(d.name)
            elif cam is not None and slot in d.views:
                raise SpecError(spec.path, d.view_lines.get(slot, d.line), f"datasets[{i}].views.{slot}",
                                f"dataset {d.name!r} has no camera {cam!r} (it has: {', '.join(cams) or 'none'}"
                                f"{_did_you_mean(cam, cams)})")
        if not any(d.name in who for who in filled.values()) and any(d.views.get(x, x) is not None for x in slots):
            raise SpecError(spec.path, d.line, f"datasets[{i}].views",
                            f"dataset {d.name!r} fills no view slot and no history (its cameras: "
                            f"{', '.join(cams) or 'none'}); map them, e.g. views: {{{slots[0]}: "
                            f"{cams[0] if cams else 'null'}}}, or map every slot to null to train it without images")
    cameras = sorted({c for _, cams in present for c in cams})
    warnings = []
    for slot, who in filled.items():
        if not who and any(d.views.get(slot, slot) is not None for d, _ in present):
            at = ("sample", "history", "view") if slot == sample.history_view and slot not in sample.views \
                else ("sample", "views")
            problem = (f"view slot {slot!r} is filled by no dataset {'present' if partial else 'of the spec'} "
                       f"(their cameras: {', '.join(cameras) or 'none'}{_did_you_mean(slot, cameras)})")
            if partial:
                warnings.append(f"{problem}: it is empty in every sample")
                continue
            raise SpecError(spec.path, spec.line_of(*at), ".".join(at),
                            f"{problem}; map a camera to it in a dataset's views, or map it to null in every dataset")
    return warnings


def _weight(entry: DatasetEntry) -> Fraction:
    return Fraction(str(entry.weight))  # the decimal as written, not its binary approximation


def bind(spec: MixtureSpec, store: str | Path, *, allow_missing: bool = False) -> BoundMixture:
    s = Store(store)
    names = set(s.dataset_names())
    found: list[tuple[DatasetEntry, str | None]] = []
    for d in spec.enabled:
        found.append((d, next((n for n in (d.name, *d.aliases) if n in names), None)))
    missing = [d.name for d, n in found if n is None]
    if len(missing) == len(found):
        close = next((f"; did you mean {c[0]!r} for {m!r}?" for m in missing
                      if (c := difflib.get_close_matches(m, sorted(names), n=1))), "")
        raise SpecError(spec.path, None, "datasets", f"none of the spec's datasets is in {s.root} "
                        f"(store has: {', '.join(sorted(names)) or 'nothing'}){close}")
    if missing and not allow_missing:
        first = next(d for d, n in found if n is None)
        close = difflib.get_close_matches(first.name, sorted(names - {n for _, n in found if n}), n=1)
        hint = f"did you mean {close[0]!r}? or " if close else ""
        others = f" ({len(missing)} of {len(found)} datasets are not in the store: {', '.join(missing)})" \
            if len(missing) > 1 else ""
        raise SpecError(spec.path, spec.line_of("datasets", spec.datasets.index(first), "name"),
                        f"datasets[{spec.datasets.index(first)}].name",
                        f"{first.name!r} is not in {s.root}{others}; {hint}pass --allow-missing to renormalize "
                        "over the datasets present")
    sizes = {}
    for d, n in found:
        if n is not None:
            info = md.read_info(s.root / n)
            if info["total_episodes"] < 1:
                raise StoreError(f"{s.root / n}: dataset has no episodes")
            sizes[n] = (int(info["total_frames"]), int(info["total_episodes"]))
    empty_slots = check_views(spec, [(d, dataset_cameras(s.root / n)) for d, n in found if n], partial=bool(missing))
    raw = {n: _weight(d) * (sizes[n][0] if spec.weighting == "size_scaled" else 1) for d, n in found if n}
    total = sum(raw.values())
    members = tuple(Member(d, n, *sizes[n], raw[n] / total) if n else Member(d, None) for d, n in found)
    warning = None
    if missing:
        kept = sum(_weight(d) for d, n in found if n)
        warning = (f"{len(missing)} of {len(found)} datasets of {spec.path} are not in {s.root} "
                   f"({', '.join(missing)}); targets renormalized over the {len(found) - len(missing)} present "
                   f"(they hold {float(kept / sum(_weight(d) for d, _ in found)):.1%} of the spec's weight)")
        warning = "; ".join([warning, *empty_slots])
    return BoundMixture(spec, s.root, members, warning)
