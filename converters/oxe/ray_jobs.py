"""OXE shard jobs as Ray tasks (`convert oxe --ray`); the pool itself is converters/ray_pool.py."""

from __future__ import annotations

from pathlib import Path

from converters.oxe.convert import OxeOptions, ShardJob, ShardResult, convert_shard, schema_for
from converters.oxe.registry import Registry
from converters.oxe.rlds import RldsDataset
from converters.ray_pool import maybe_die, run_on_ray
from lola_data.store import DatasetWriter
from lola_data.store.seal import seal


def _shard_task(job: ShardJob, registry_path: str | None, store: str, skip_bad: bool) -> ShardResult:
    registry = Registry(Path(registry_path) if registry_path else None)
    recipe, rlds = registry.get(job.recipe), RldsDataset(job.source)
    writer = DatasetWriter(Path(store), recipe.name, schema_for(recipe, rlds), threads=1, auto_seal=False)
    try:
        return convert_shard(job, recipe, rlds, writer, skip_bad, maybe_die)
    finally:
        writer.close(seal_staged=False)


def run_jobs_on_ray(jobs: list[ShardJob], registry: Registry, store: Path, opt: OxeOptions, bar) -> list[ShardResult]:
    results: list[ShardResult] = []

    def collect(args: tuple, res: ShardResult) -> None:
        results.append(res)
        bar.episode(res.frames, res.episodes + len(res.skipped) + res.dropped or args[0].limit)

    registry_path = str(opt.registry) if opt.registry else None
    run_on_ray(_shard_task, [(j, registry_path, str(store), opt.skip_bad) for j in jobs], address=opt.ray_address,
               workers=opt.workers, on_result=collect)
    for name in sorted({j.recipe for j in jobs}):  # one seal per dataset, in source-key order
        seal(store, name, schema_for(registry.get(name), RldsDataset(next(j.source for j in jobs if j.recipe == name))))
    return results
