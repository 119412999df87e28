"""What the cache freshness check costs at every open (docs/stream.md, docs/reliability.md).

    .venv/bin/python benchmarks/bench_freshness.py [--files 500 5000 20000] [--out build/freshness]

A paper-scale store (1.1 M episodes, 62 M frames, 3 cameras) in LeRobot v3.0's default file
sizes (100 MB data files, 200 MB video files, episode metadata in 100 MB files) has about
5,000 data, video and metadata files across its 27 datasets. This lays out dataset folders with
that many files (empty data and video files: the check reads none of their bytes; real-sized
metadata files, which it digests) and times `identity` + `first_change`, cold (after dropping
the folder from page cache with posix_fadvise) and warm, as a `SampleCache` open does.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from lola_data.cache import freshness


def _layout(root: Path, files: int) -> None:
    (root / "meta/episodes/chunk-000").mkdir(parents=True, exist_ok=True)
    (root / "meta/info.json").write_text(json.dumps({"features": {f"k{i}": {"shape": [7]} for i in range(40)}}))
    (root / "meta/stats.json").write_bytes(os.urandom(200_000))  # stats with image quantiles are this large
    (root / "meta/tasks.parquet").write_bytes(os.urandom(50_000))
    for i in range(files):
        kind = i % 10
        if kind == 0:
            p = root / f"data/chunk-{i // 10000:03d}/file-{i:05d}.parquet"
        elif kind == 1:
            p = root / f"meta/episodes/chunk-000/file-{i:05d}.parquet"
        else:
            p = root / f"videos/observation.images.cam{kind % 3}/chunk-{i // 10000:03d}/file-{i:05d}.mp4"
        p.parent.mkdir(parents=True, exist_ok=True)
        p.touch()


def _drop_page_cache(root: Path) -> None:
    for p in root.rglob("*"):
        if p.is_file():
            fd = os.open(p, os.O_RDONLY)
            os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
            os.close(fd)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--files", type=int, nargs="+", default=[500, 5000, 20000])
    ap.add_argument("--out", default="build/freshness")
    args = ap.parse_args()
    for n in args.files:
        root = Path(args.out) / f"ds-{n}"
        if not root.exists():
            _layout(root, n)
        recorded = freshness.identity(root)
        _drop_page_cache(root)
        t0 = time.perf_counter()
        assert freshness.first_change(recorded, freshness.identity(root)) is None
        cold = time.perf_counter() - t0
        runs = []
        for _ in range(5):
            t0 = time.perf_counter()
            freshness.first_change(recorded, freshness.identity(root))
            runs.append(time.perf_counter() - t0)
        print(f"{len(recorded):>6} files: check {sorted(runs)[2] * 1e3:7.1f} ms warm (median of 5), "
              f"{cold * 1e3:7.1f} ms after dropping page cache; {cold / len(recorded) * 1e6:.1f} us/file cold")


if __name__ == "__main__":
    main()
