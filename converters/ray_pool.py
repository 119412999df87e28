"""Converter jobs as Ray tasks, shared by every converter's `--ray`.

A job stages episodes through its own DatasetWriter and never seals; the caller seals each
dataset once all jobs are done, so the store's episode order is the source-key order however
Ray scheduled the work. A task whose worker dies is retried (up to 3 times) and skips what
its first attempt staged. Our one-line errors stay one line across the Ray boundary.
"""

from __future__ import annotations

import os
import signal
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable

from lola_data.errors import LolaDataError

# Fault injection for the kill tests: when set to a path that does not exist yet, the first task
# to stage an episode creates it and SIGKILLs its own worker process.
KILL_ONCE_ENV = "LOLA_DATA_TEST_KILL_WORKER_ONCE"
# For the node-loss test: the first task to stage an episode writes its Ray node id into this path
# and stops there, so the test can remove that node while the task is mid-shard.
HOLD_ONCE_ENV = "LOLA_DATA_TEST_HOLD_WORKER_ONCE"
HOLD_SECONDS = 300


def _first(marker: str) -> int | None:
    try:
        return os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return None


@dataclass
class RunOptions:
    """How a converter runs: in-process or on Ray, with a progress bar, then the sampling cache."""

    ray: bool = False
    ray_address: str | None = None
    workers: int = 2
    progress: bool = True
    cache: bool = True


def maybe_die(*_: Any) -> None:
    marker = os.environ.get(KILL_ONCE_ENV)
    if marker and (fd := _first(marker)) is not None:
        os.close(fd)
        os.kill(os.getpid(), signal.SIGKILL)
    marker = os.environ.get(HOLD_ONCE_ENV)
    if marker and (fd := _first(marker + ".claim")) is not None:
        import ray

        os.close(fd)
        tmp = marker + ".tmp"
        with open(tmp, "w") as f:
            f.write(ray.get_runtime_context().get_node_id())
        os.replace(tmp, marker)  # the test reads a whole node id or nothing
        time.sleep(HOLD_SECONDS)


def run_on_ray(fn: Callable, jobs: Iterable[tuple], *, address: str | None, workers: int,
               on_result: Callable[[Any, Any], None]) -> None:
    """Run `fn(*args)` for every args tuple in `jobs`; `on_result(args, result)` as each finishes."""
    import ray

    started = not ray.is_initialized()
    if started:  # a local cluster's workers inherit our environment
        ray.init(include_dashboard=False, log_to_driver=False,
                 **({"address": address} if address else {"num_cpus": workers}))
    try:
        task = ray.remote(max_retries=3)(fn)
        pending = {task.remote(*args): args for args in jobs}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            args = pending.pop(done[0])
            try:
                result = ray.get(done[0])
            except ray.exceptions.RayTaskError as exc:
                if isinstance(getattr(exc, "cause", None), LolaDataError):
                    raise exc.cause from None
                raise
            on_result(args, result)
    finally:
        if started:
            ray.shutdown()
