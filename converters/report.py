"""Every converter's conversion report: `STORE/.reports/convert-<kind>-<time>.json`, the
outcome of one episode that goes into it, and the skip gate: a run that skipped episodes fails
(exit 1) with the reasons, unless `--skip-bad` accepts them; a run that skipped every episode
fails either way. The converted episodes stay in the store in both cases, so a re-run after a
fix only adds the skipped ones."""

from __future__ import annotations

import re
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from lola_data.errors import LolaDataError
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


def skip_summary(skipped: list[dict]) -> str:
    """The skip reasons grouped by kind (episode ids and counts folded), most frequent first."""
    kinds = Counter(re.sub(r"\b\d+\b", "N", s["reason"].split(": ", 1)[-1]) for s in skipped)
    shown = [f"{n} x {kind}" for kind, n in kinds.most_common(3)]
    more = len(kinds) - len(shown)
    return "; ".join(shown) + (f"; {more} more kind(s)" if more > 0 else "")


def fail_on_skips(where: str | Path, skipped: list[dict], total: int, *, skip_bad: bool, report: Path,
                  error: type[LolaDataError] = LolaDataError) -> None:
    """Raise `error` (one line naming `where`) unless nothing was skipped or `skip_bad` accepts it."""
    if not skipped or (skip_bad and len(skipped) < total):
        return
    if len(skipped) == total:
        raise error(f"{where}: every one of the {total} episode(s) was skipped, nothing converted "
                    f"({skip_summary(skipped)}; first: {skipped[0]['reason']}; report: {report})")
    raise error(f"{where}: {len(skipped)} of {total} episodes skipped ({skip_summary(skipped)}; first: "
                f"{skipped[0]['reason']}); the others are converted; --skip-bad accepts the skips "
                f"(report: {report})")
