"""`lola-data cache build`: each dataset's sampling cache, built or found fresh."""

from __future__ import annotations

import argparse
import sys

from lola_data.cli_args import add_store, check_names, comma_list, int_in, store_datasets, the_store


def _cache_build(args: argparse.Namespace) -> None:
    import time

    from lola_data.cache import CacheOptions, build_store_cache
    from lola_data.cache.layout import MANIFEST, cache_dir
    from lola_data.store.reader import Store

    store = the_store(args)
    names = store_datasets(store)
    datasets = _store_names(args.datasets, names) if args.datasets else None
    check_names("dataset", datasets or (), names, str(store))
    if args.history_cameras:
        cameras = {f.key.removeprefix("observation.images.") for n in (datasets or names)
                   for f in Store(store).open(n).features.user if f.is_visual}
        check_names("camera", args.history_cameras, cameras, "--history-cameras")
    opt = CacheOptions(image_size=args.image_size, image_format=args.image_format, history_size=args.history_size,
                       history_format=args.history_format, resize=args.resize, jpeg_quality=args.jpeg_quality,
                       history_cameras=tuple(args.history_cameras) if args.history_cameras else None)

    for name, m in build_store_cache(store, datasets, opt, force=args.force, verify=args.verify).items():
        total = sum(m["bytes"].values())
        summary = f"{m['frames']} frames, {len(m['cameras'])} cameras, {total / 2**20:.1f} MiB"
        if m.get("repaired"):
            print(f"ok  {name}: repaired episode {', '.join(map(str, m['repaired']))} in place "
                  f"(every other piece verified by its CRC)")
        elif m.get("kept"):
            manifest = cache_dir(store / name) / MANIFEST
            built = time.strftime("%Y-%m-%d %H:%M", time.localtime(manifest.stat().st_mtime))
            checked = "every byte verified by its CRC" if args.verify else "--verify reads every byte"
            print(f"ok  {name}: cache already fresh, nothing to do ({summary}, built {built}; {checked}; "
                  f"--force rebuilds it)")
        else:
            print(f"ok  {name}: {summary} ({m['build_seconds']}s), resize {opt.resize}")
        for key, n in m["non_finite"].items():
            if n:
                print(f"lola-data: warning: {name}: {n} NaN/inf values in {key}; the stream masks them "
                      "(fill audit; `mix --strict` refuses them)", file=sys.stderr)


def _store_names(requested: list[str], names: list[str]) -> list[str]:
    """Dataset names as `convert` takes them: a store name, or an OXE registry alias of one
    (`bridge` for bridge_dataset). Names that match neither are left for check_names to refuse."""
    from converters.oxe.registry import Registry

    registry = Registry()
    out = []
    for n in requested:
        recipe = None if n in names else registry.resolve(n)
        out.append(recipe.name if recipe is not None and recipe.name in names else n)
    return out


def add_cache(sub) -> None:
    group = sub.add_parser("cache", help="the sampling cache in each dataset's lola/ sidecar").add_subparsers(
        dest="cache_command", required=True)
    s = group.add_parser(
        "build", help="build (or refresh when stale) the sampling cache",
        description="Build (or refresh when stale) each dataset's sampling cache in <dataset>/lola/cache.")
    add_store(s)
    s.add_argument("--datasets", type=comma_list, metavar="A,B", help="comma-separated dataset names (default: all)")
    s.add_argument("--resize", default="stretch", choices=["stretch", "pad", "crop"],
                   help="how frames of another aspect ratio become square")
    s.add_argument("--image-size", type=int_in(16, 1024), default=224, metavar="PX",
                   help="side of the current-view rendition, 16..1024")
    s.add_argument("--history-size", type=int_in(16, 1024), default=112, metavar="PX",
                   help="side of the history rendition, 16..1024")
    s.add_argument("--image-format", default="jpeg", choices=["jpeg", "raw"], help="storage of the current views")
    s.add_argument("--history-format", default="raw", choices=["jpeg", "raw"], help="storage of the history frames")
    s.add_argument("--history-cameras", type=comma_list, metavar="CAM,CAM",
                   help="comma-separated cameras that get a history rendition (default: all)")
    s.add_argument("--jpeg-quality", type=int_in(1, 100), default=90, metavar="Q", help="JPEG quality, 1..100")
    s.add_argument("--force", action="store_true", help="rebuild even when the cache is fresh")
    s.add_argument("--verify", action="store_true",
                   help="read every byte of a fresh cache against its CRCs and re-render only the damaged episodes")
    s.set_defaults(func=_cache_build)
