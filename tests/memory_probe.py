"""What a process tree holds in memory, read from the kernel (for tests/test_batch_pool.py and
benchmarks/bench_mix_memory.py).

Two parts, counted without overlap:
- private: the sum of `Pss_Anon` over the tree (heap, stacks, torch's ordinary tensors).
- shared: every shared-memory object the tree holds open (a memfd, a `/dev/shm` file, deleted
  or not), once per object however many processes map it, at the pages the kernel has really
  allocated to it (`st_blocks`). Torch keeps a descriptor open for every shared storage on both
  sides of a hand-over, so this sees batches that no process has touched since they were
  filled. Resident-set figures (RSS, even `Pss_Shmem`) would not: a page counts there only
  while a process maps and has touched it, so a batch the main process holds but never read
  is invisible to them, and one mapped by two processes is counted twice by RSS.
Page-cache pages of memory-mapped files (the sampling cache) are neither: the kernel reclaims
them under pressure; `file` reports them apart.
"""

from __future__ import annotations

import os
import stat

SHARED_PREFIXES = ("/memfd:", "/dev/shm/")


def tree(pid: int) -> list[int]:
    """`pid` and all its descendants alive now."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        try:
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as f:
                    todo += [int(c) for c in f.read().split()]
        except OSError:  # it ended meanwhile
            continue
    return out


def _rollup(pid: int) -> dict[str, int]:
    out = {}
    try:
        with open(f"/proc/{pid}/smaps_rollup") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key in ("Pss_Anon", "Pss_File", "Rss"):
                    out[key] = int(value.split()[0]) * 1024
    except OSError:
        pass
    return out


def shared_objects(pids: list[int]) -> dict[tuple[int, int], int]:
    """(device, inode) -> allocated bytes of every shared-memory object the processes hold open."""
    out = {}
    for pid in pids:
        try:
            fds = os.listdir(f"/proc/{pid}/fd")
        except OSError:
            continue
        for fd in fds:
            path = f"/proc/{pid}/fd/{fd}"
            try:
                if not os.readlink(path).startswith(SHARED_PREFIXES):
                    continue
                st = os.stat(path)
            except OSError:
                continue
            if stat.S_ISREG(st.st_mode):
                out[(st.st_dev, st.st_ino)] = st.st_blocks * 512
    return out


def usage(pid: int) -> dict[str, int]:
    """Bytes the tree of `pid` holds now: private, shared, their total, and file-backed (page cache)."""
    pids = tree(pid)
    rollups = [_rollup(p) for p in pids]
    private = sum(r.get("Pss_Anon", 0) for r in rollups)
    shared = sum(shared_objects(pids).values())
    return {"private": private, "shared": shared, "total": private + shared,
            "file": sum(r.get("Pss_File", 0) for r in rollups), "rss_sum": sum(r.get("Rss", 0) for r in rollups),
            "processes": len(pids)}
