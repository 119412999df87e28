"""Every converter's conversion report: `STORE/.reports/convert-<kind>-<time>.json`."""

from __future__ import annotations

import time
from pathlib import Path

from lola_data.store.atomic import atomic_write_json


def write_report(store: Path, kind: str, report: dict) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S") + f"-{time.time_ns() % 1_000_000_000 // 1000:06d}"
    path = store / ".reports" / f"convert-{kind}-{stamp}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, report)
    return path
