"""Every converter's conversion report: `STORE/.reports/convert-<kind>-<time>.json`, and the
outcome of one episode that goes into it."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from lola_data.store.atomic import atomic_write_json


def write_report(store: Path, kind: str, report: dict) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S") + f"-{time.time_ns() % 1_000_000_000 // 1000:06d}"
    path = store / ".reports" / f"convert-{kind}-{stamp}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, report)
    return path


@dataclass
class EpisodeResult:
    """One source episode's outcome: written (frames), skipped (the reason) or already done."""

    key: str
    frames: int = 0
    skipped: str | None = None
    notes: list[str] = field(default_factory=list)
