"""`lola-data convert oxe`: RLDS datasets -> store datasets, resumably, in-process or on Ray.

Work is cut into shard jobs (one tfrecord shard of one dataset, optionally truncated by
--max-episodes). Each episode's source key is `<split>/<shard>/<record>`, so a re-run skips
what is already in the store or staged, and the store's episode order is the source order
whatever ran the jobs.
"""

from __future__ import annotations

import time
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from converters.oxe.action_encodings import ACTION_ENCODINGS
from converters.oxe.registry import Recipe, Registry, RegistryError
from converters.oxe.rlds import DecodeError, RldsDataset, RldsError, Shard, is_dataset_dir, missing_metadata
from converters.oxe.standardize import EpisodeError, standardize
from converters.oxe.tfrecord import RecordError
from converters.report import write_report
from lola_data.cache import build_store_cache
from lola_data.store import DatasetSchema, DatasetWriter, FeatureSet
from lola_data.store.layout import INFO_PATH
from lola_data.store.metadata import read_info


@dataclass
class OxeOptions:
    datasets: list[str] | None = None
    split: str = "train"
    max_episodes: int | None = None
    skip_bad: bool = False
    registry: Path | None = None  # YAML overriding registry entries
    ray: bool = False
    ray_address: str | None = None
    workers: int = 2
    progress: bool = True
    cache: bool = True  # build the sampling cache after writing


@dataclass(frozen=True)
class ShardJob:
    recipe: str
    source: Path  # the dataset's version folder
    shard: Shard
    limit: int  # records of this shard to convert (a prefix)


@dataclass
class ShardResult:
    episodes: int = 0
    frames: int = 0
    dropped: int = 0  # episodes a recipe's keep_if removed
    skipped: list[dict] = field(default_factory=list)
    gripper_clipped: list[dict] = field(default_factory=list)  # episodes whose gripper was clipped to [0, 1]


def _latest_version(folder: Path) -> Path | None:
    versions = [p for p in folder.iterdir() if p.is_dir() and is_dataset_dir(p)]
    return max(versions, key=lambda p: tuple(int(x) if x.isdigit() else 0 for x in p.name.split(".")), default=None)


def find_sources(src: Path, registry: Registry, names: list[str] | None) -> list[tuple[Recipe, Path]]:
    """(recipe, version folder) of every dataset to convert."""
    if not src.exists():
        raise RldsError(f"{src}: no such folder")
    if is_dataset_dir(src) or (src / "dataset_info.json").exists() or (src / "features.json").exists():
        RldsDataset(src)  # a half dataset folder gets its own error
        found = {src.parent.name: src}
    elif (v := _latest_version(src)) is not None:  # one dataset's name folder (<name>/<version>/)
        found = {src.name: v}
    else:
        found = {p.name: v for p in sorted(src.iterdir()) if p.is_dir() and (v := _latest_version(p))}
        if not found:
            half = (missing_metadata(p) for p in (src, *src.glob("*"), *src.glob("*/*")) if p.is_dir())
            problem = next((h for h in half if h), None)
            if problem:  # a version folder whose download stopped half way: say which file it lacks
                raise RldsError(problem)
            raise RldsError(f"{src}: neither a TFDS data_dir (<name>/<version>/dataset_info.json) nor a dataset folder")
    by_recipe: dict[str, tuple[Recipe, Path]] = {}
    for dirname, path in found.items():
        recipe = registry.resolve(dirname) or registry.resolve(RldsDataset(path).name)
        if recipe is None:
            if names is None:
                continue  # a folder the registry does not know is left alone unless asked for
            raise RegistryError(f"{path}: {dirname!r} is not in the OXE registry (pass --registry to add it)")
        by_recipe[recipe.name] = (recipe, path)
    if names is None:
        if not by_recipe:
            raise RegistryError(f"{src}: none of {', '.join(found)} is an OXE dataset of the registry")
        return sorted(by_recipe.values(), key=lambda rp: rp[0].name)
    out = []
    for n in names:
        recipe = registry.get(n)  # unknown names: error with close matches
        if recipe.name not in by_recipe:
            raise RldsError(f"{src}: dataset {n!r} not found (looked for {', '.join((recipe.name, *recipe.aliases))}; "
                            f"found {', '.join(found)})")
        out.append(by_recipe[recipe.name])
    return out


def schema_for(recipe: Recipe, rlds: RldsDataset) -> DatasetSchema:
    obs = rlds.features["steps"].feature["observation"]
    spec: dict = {}
    if recipe.state_names:
        spec["observation.state"] = {"dtype": "float32", "shape": [len(recipe.state_names)],
                                     "names": list(recipe.state_names)}
    encoding = ACTION_ENCODINGS[recipe.action_encoding]
    spec["action"] = {"dtype": "float32", "shape": [7], "names": list(encoding.names)}
    for slot, key in recipe.cameras.items():
        spec[f"observation.images.{slot}"] = {"dtype": "video", "shape": list(obs[key].shape)}
    source = {"converter": "converters.oxe", "dataset": recipe.name, "tfds_name": rlds.name, "version": rlds.version,
              "source_path": str(rlds.path), "cameras": recipe.cameras, "depth_not_converted": list(recipe.depth),
              "action_encoding": recipe.action_encoding, "action_encoding_meaning": encoding.meaning,
              "registry_entry": recipe.raw, "doubt": recipe.doubt}
    if recipe.fps != recipe.store_fps:
        source["true_fps"] = recipe.fps  # frames kept as recorded; the sampler's seconds use this rate
    return DatasetSchema(fps=recipe.store_fps, features=FeatureSet.from_dict(spec), robot_type=recipe.name,
                         source=source)


def shard_jobs(sources: list[tuple[Recipe, Path]], split: str, max_episodes: int | None) -> list[ShardJob]:
    jobs = []
    for recipe, path in sources:
        left = max_episodes
        for shard in RldsDataset(path).shards(split):
            take = shard.episodes if left is None else min(shard.episodes, left)
            if take > 0:
                jobs.append(ShardJob(recipe.name, path, shard, take))
            if left is not None:
                left -= take
    return jobs


def _other_splits(sources: list[tuple[Recipe, Path]], split: str) -> dict[str, dict[str, int]]:
    """Per dataset, the splits other than the one converted, with their episode counts."""
    out = {}
    for recipe, path in sources:
        info = RldsDataset(path).info.splits
        others = {name: int(info[name].num_examples) for name in info.keys() if name != split}
        if others:
            out[recipe.name] = others
    return out


def episode_key(shard: Shard, record: int) -> str:
    return f"{shard.split}/{shard.index:05d}/{record:09d}"


def convert_shard(job: ShardJob, recipe: Recipe, rlds: RldsDataset, writer: DatasetWriter, skip_bad: bool,
                  on_episode=None) -> ShardResult:
    """Convert one shard's first `job.limit` records into `writer` (skipping keys already done)."""
    res = ShardResult()
    keys = [episode_key(job.shard, r) for r in range(job.limit)]
    if all(writer.done(k) for k in keys):
        return res  # finished by an earlier run: not even read
    try:
        for record, payload in rlds.records(job.shard):
            if record >= job.limit:
                break
            key = keys[record]
            if writer.done(key):
                continue
            where = f"{job.shard.path}: record {record}"
            try:
                std = standardize(recipe, rlds.decode(job.shard, record, payload), where)
            except (EpisodeError, DecodeError) as exc:
                if not skip_bad:
                    raise
                res.skipped.append({"dataset": recipe.name, "shard": str(job.shard.path), "record": record,
                                    "error": str(exc), "episodes_lost": 1})
                continue
            if std is None:
                res.dropped += 1
                continue
            writer.add_episode(key, std.columns, std.tasks)
            if std.gripper_clipped:
                res.gripper_clipped.append({"dataset": recipe.name, "episode": key, "frames": std.gripper_clipped})
            res.episodes += 1
            res.frames += std.length
            if on_episode:
                on_episode(std.length)
    except RecordError as exc:  # framing or decoding broke: the rest of this shard cannot be trusted
        if not skip_bad:
            raise
        lost = sum(1 for k in keys[exc.record:] if not writer.done(k))  # this record and every later one
        res.skipped.append({"dataset": recipe.name, "shard": str(exc.path), "record": exc.record, "error": str(exc),
                            "episodes_lost": lost})
    return res


class Progress(tqdm):
    """Episodes with a frames-per-second figure beside them."""

    def __init__(self, total: int, enabled: bool):
        super().__init__(total=total, desc="oxe", unit="ep", disable=not enabled)
        self.frames, self.t0 = 0, time.perf_counter()

    def episode(self, frames: int, episodes: int = 1) -> None:
        self.frames += frames
        self.update(episodes)
        self.set_postfix_str(f"{self.frames / max(time.perf_counter() - self.t0, 1e-9):.0f} frames/s")


def _in_process(jobs: list[ShardJob], registry: Registry, store: Path, opt: OxeOptions, bar) -> list[ShardResult]:
    results = []
    writers: dict[str, DatasetWriter] = {}
    with ExitStack() as stack:  # a writer seals on a clean exit; on an error its episodes stay staged
        for job in jobs:
            recipe, rlds = registry.get(job.recipe), RldsDataset(job.source)
            if job.recipe not in writers:
                writers[job.recipe] = stack.enter_context(DatasetWriter(store, recipe.name, schema_for(recipe, rlds)))
            results.append(convert_shard(job, recipe, rlds, writers[job.recipe], opt.skip_bad, bar.episode))
    return results


def run_oxe(src: str | Path, store: str | Path, opt: OxeOptions) -> dict:
    src, store = Path(src), Path(store)
    registry = Registry(opt.registry)
    sources = find_sources(src, registry, opt.datasets)
    jobs = shard_jobs(sources, opt.split, opt.max_episodes)
    total = sum(j.limit for j in jobs)
    names = [r.name for r, _ in sources]
    other_splits = _other_splits(sources, opt.split)
    for name, splits in other_splits.items():  # a TFDS dataset has several; say which ones stay behind
        left = ", ".join(f"{split} ({n} episodes)" for split, n in splits.items())
        print(f"{name}: converting split {opt.split!r}; not converted: {left} (--split NAME converts another)")
    print(f"converting {len(names)} dataset(s) ({', '.join(names)}): {total} episodes in {len(jobs)} shard(s)"
          f"{' on Ray' if opt.ray else ''}")
    t0 = time.perf_counter()
    with Progress(total, opt.progress) as bar:
        if opt.ray:
            from converters.oxe.ray_jobs import run_jobs_on_ray

            results = run_jobs_on_ray(jobs, registry, store, opt, bar)
        else:
            results = _in_process(jobs, registry, store, opt, bar)
    seconds = time.perf_counter() - t0
    report = {"src": str(src), "store": str(store), "datasets": names, "split": opt.split,
              "splits_not_converted": other_splits, "ray": opt.ray,
              "seconds": round(seconds, 3), "episodes": sum(r.episodes for r in results),
              "frames": sum(r.frames for r in results), "dropped_by_keep_if": sum(r.dropped for r in results),
              "skipped": [s for r in results for s in r.skipped],
              "gripper_clipped": [c for r in results for c in r.gripper_clipped]}
    report["episodes_per_second"] = round(report["episodes"] / seconds, 2) if seconds else None
    report["frames_per_second"] = round(report["frames"] / seconds, 1) if seconds else None
    written = [n for n in names if (store / n / INFO_PATH).exists()]
    report["store_episodes"] = {n: read_info(store / n)["total_episodes"] for n in written}
    if opt.cache and written:
        build_store_cache(store, written, progress=opt.progress)
    path = write_report(store, "oxe", report)
    report["report_path"] = str(path)
    lost = sum(s["episodes_lost"] for s in report["skipped"])
    if report["episodes"] == 0 and not report["skipped"] and written == names:
        held = ", ".join(f"{n}: {k} episodes" for n, k in report["store_episodes"].items())
        print(f"already complete: the store holds every episode asked for ({held}); nothing converted; "
              f"report: {path}")
    else:
        print(f"{report['episodes']} episodes, {report['frames']} frames in {seconds:.1f}s "
              f"({report['episodes_per_second']} episodes/s, {report['frames_per_second']} frames/s); "
              f"{len(report['skipped'])} skipped{f' ({lost} episodes lost)' if lost else ''}; report: {path}")
    for s in report["skipped"]:
        print(f"  skipped: {s['error']} ({s['episodes_lost']} episodes lost: "
              f"{'this record' if s['episodes_lost'] == 1 else 'this record and the rest of its shard'})")
    for name in names:
        clipped = [c["frames"] for c in report["gripper_clipped"] if c["dataset"] == name]
        if clipped:
            print(f"  {name}: gripper outside [0, 1] clipped in {sum(clipped)} frame(s) of {len(clipped)} episode(s)")
    return report

