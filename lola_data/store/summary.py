"""`lola-data inspect`: one readable table of what a store holds."""

from __future__ import annotations

import os
from pathlib import Path

from lola_data.store.reader import Store


def _bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    raise AssertionError


def _du(path: Path) -> int:
    return sum(os.path.getsize(os.path.join(d, f)) for d, _, files in os.walk(path) for f in files)


def _dims(reader, key: str) -> str:
    return str(reader.features[key].shape[0]) if key in reader.features else "-"


def describe(root: Path) -> list[dict]:
    store = Store(root)
    rows = []
    for name in store.dataset_names():
        r = store.open(name)
        cams = [f"{f.key.removeprefix('observation.images.')} {f.shape[1]}x{f.shape[0]}"
                + ("" if f.is_video else " png") for f in r.features.user if f.is_visual]
        rows.append({"dataset": name, "episodes": r.num_episodes, "frames": r.num_frames, "fps": r.fps,
                     "cameras": ", ".join(cams) or "-", "state": _dims(r, "observation.state"),
                     "action": _dims(r, "action"), "tasks": len(r.tasks), "bytes": _du(r.root)})
    return rows


def render(root: Path) -> str:
    rows = describe(root)
    cols = ["dataset", "episodes", "frames", "fps", "cameras", "state", "action", "tasks", "on disk"]
    cells = [[str(r["dataset"]), str(r["episodes"]), str(r["frames"]), str(r["fps"]), r["cameras"], r["state"],
              r["action"], str(r["tasks"]), _bytes(r["bytes"])] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) if cells else len(c) for i, c in enumerate(cols)]

    def line(vals: list[str]) -> str:  # text columns left-aligned, numbers right-aligned
        return "  ".join(v.ljust(w) if i in (0, 4) else v.rjust(w) for i, (v, w) in enumerate(zip(vals, widths)))

    out = [f"store {root}", line(cols), line(["-" * w for w in widths])] + [line(c) for c in cells]
    if rows:
        out.append(f"{len(rows)} dataset(s), {sum(r['episodes'] for r in rows)} episodes, "
                   f"{sum(r['frames'] for r in rows)} frames, {_bytes(sum(r['bytes'] for r in rows))}")
    staged = {k: v for k, v in Store(root).staged_counts().items() if v}
    for name, n in sorted(staged.items()):
        out.append(f"note: {name} has {n} staged episode(s) not yet sealed (re-run the conversion to finish it)")
    return "\n".join(out)
