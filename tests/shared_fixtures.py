"""Where the project's shared fixtures (`../shared/fixtures`, real data nobody on the team wrote)
are, for the tests and the benchmarks: never copied into the repository.

Looked up in order: `$LOLA_DATA_SHARED`; `../shared` next to this checkout; `../shared` next to
the repository this one was cloned from (a scratch clone of a local checkout)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _origin() -> Path | None:
    try:
        url = subprocess.run(["git", "-C", str(ROOT), "remote", "get-url", "origin"], capture_output=True,
                             text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    url = url.removeprefix("file://")
    if not url or "://" in url:  # a remote origin has no shared folder beside it
        return None
    return Path(url) if Path(url).is_dir() else None


def shared_fixtures() -> Path:
    candidates = [Path(os.environ["LOLA_DATA_SHARED"])] if os.environ.get("LOLA_DATA_SHARED") else []
    candidates.append(ROOT.parent / "shared")
    origin = _origin()
    if origin is not None:
        candidates.append(origin.resolve().parent / "shared")
    for c in candidates:
        if (c / "fixtures").is_dir():
            return c / "fixtures"
    tried = ", ".join(str(c) for c in candidates)
    raise FileNotFoundError(f"the shared fixtures are not found (tried {tried}); set LOLA_DATA_SHARED")


FIXTURES = shared_fixtures()
