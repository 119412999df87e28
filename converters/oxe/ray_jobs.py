"""Shard jobs as Ray tasks: `lola-data convert oxe ... --ray [ADDRESS]`.

Each task stages its shard's episodes through its own DatasetWriter (staging is per episode
and atomic; several processes may stage into one dataset). Nothing is sealed by a task: the
driver seals each dataset once every task is done, so episode order is the source-key order
however tasks were scheduled. A task whose worker dies is retried by Ray; the retry skips
the episodes its first attempt staged, so nothing is duplicated or lost.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

from converters.oxe.convert import OxeOptions, ShardJob, ShardResult, convert_shard, schema_for
from converters.oxe.registry import Registry
from converters.oxe.rlds import RldsDataset
from lola_data.errors import LolaDataError
from lola_data.store import DatasetWriter

# Fault injection for the kill test: when set to a path that does not exist yet, the first task
# to stage an episode creates it and SIGKILLs its own worker process.
KILL_ONCE_ENV = "LOLA_DATA_TEST_KILL_WORKER_ONCE"


def _maybe_die() -> None:
    marker = os.environ.get(KILL_ONCE_ENV)
    if marker:
        try:
            fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return
        os.close(fd)
        os.kill(os.getpid(), signal.SIGKILL)


def _shard_task(job: ShardJob, registry_path: str | None, store: str, skip_bad: bool) -> ShardResult:
    registry = Registry(Path(registry_path) if registry_path else None)
    recipe, rlds = registry.get(job.recipe), RldsDataset(job.source)
    writer = DatasetWriter(Path(store), recipe.name, schema_for(recipe, rlds), threads=1, auto_seal=False)
    try:
        return convert_shard(job, recipe, rlds, writer, skip_bad, lambda n: _maybe_die())
    finally:
        writer.close(seal_staged=False)


def run_on_ray(jobs: list[ShardJob], registry: Registry, store: Path, opt: OxeOptions, bar) -> list[ShardResult]:
    import ray

    started = not ray.is_initialized()
    if started:
        kwargs = {"address": opt.ray_address} if opt.ray_address else {"num_cpus": opt.workers}
        ray.init(include_dashboard=False, log_to_driver=False, **kwargs)  # local workers inherit our env
    try:
        task = ray.remote(max_retries=3)(_shard_task)
        registry_path = str(opt.registry) if opt.registry else None
        pending = {task.remote(job, registry_path, str(store), opt.skip_bad): job for job in jobs}
        results: list[ShardResult] = []
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            job = pending.pop(done[0])
            try:
                res = ray.get(done[0])
            except ray.exceptions.RayTaskError as exc:  # keep our one-line errors one line
                if isinstance(getattr(exc, "cause", None), LolaDataError):
                    raise exc.cause from None
                raise
            results.append(res)
            bar.episode(res.frames, res.episodes + len(res.skipped) + res.dropped or job.limit)
    finally:
        if started:
            ray.shutdown()
    for name in sorted({j.recipe for j in jobs}):  # one seal per dataset, in source-key order
        recipe = registry.get(name)
        rlds = RldsDataset(next(j.source for j in jobs if j.recipe == name))
        DatasetWriter(store, name, schema_for(recipe, rlds)).close()
    return results
