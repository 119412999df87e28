"""Bind a mixture spec to a store: find each dataset (by name or alias), weigh it, and turn
the weights into exact target fractions over the datasets present."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from lola_data.errors import SpecError, StoreError
from lola_data.mixture.spec import DatasetEntry, MixtureSpec
from lola_data.store import metadata as md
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
        raise SpecError(spec.path, None, "datasets", f"none of the spec's datasets is in {s.root} "
                        f"(store has: {', '.join(sorted(names)) or 'nothing'})")
    if missing and not allow_missing:
        raise SpecError(spec.path, next(d.line for d, n in found if n is None), "datasets",
                        f"{len(missing)} of {len(found)} datasets are not in {s.root}: {', '.join(missing)} "
                        "(pass --allow-missing to renormalize over the ones present)")
    sizes = {}
    for d, n in found:
        if n is not None:
            info = md.read_info(s.root / n)
            if info["total_episodes"] < 1:
                raise StoreError(f"{s.root / n}: dataset has no episodes")
            sizes[n] = (int(info["total_frames"]), int(info["total_episodes"]))
    raw = {n: _weight(d) * (sizes[n][0] if spec.weighting == "size_scaled" else 1) for d, n in found if n}
    total = sum(raw.values())
    members = tuple(Member(d, n, *sizes[n], raw[n] / total) if n else Member(d, None) for d, n in found)
    warning = None
    if missing:
        kept = sum(_weight(d) for d, n in found if n)
        warning = (f"{len(missing)} of {len(found)} datasets of {spec.path} are not in {s.root} "
                   f"({', '.join(missing)}); targets renormalized over the {len(found) - len(missing)} present "
                   f"(they hold {float(kept / sum(_weight(d) for d, _ in found)):.1%} of the spec's weight)")
    return BoundMixture(spec, s.root, members, warning)
