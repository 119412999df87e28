"""`lola-data export` and `lola-data edit`: a store dataset written in another format, or changed in place."""

from __future__ import annotations

import argparse
from pathlib import Path

from lola_data.cli_args import comma_ints, dataset_folder, existing_dir, output_dir, positive_float, required_options
from lola_data.errors import LolaDataError


def _export(args: argparse.Namespace) -> None:
    from lola_data.export import export_lerobot_v21

    r = export_lerobot_v21(dataset_folder(args.dataset, args.store), args.out)
    print(f"exported {r['episodes']} episodes, {r['frames']} frames, {r['videos']} videos as LeRobot v2.1 "
          f"(+ meta/modality.json) -> {r['out']}")


def add_export(sub) -> None:
    s = sub.add_parser("export", help="write a store dataset in another format (LeRobot v2.1 for openpi and GR00T)")
    s.add_argument("dataset", metavar="DATASET", help="the store dataset to export: STORE/DATASET, or its name with --store")
    s.add_argument("--store", type=existing_dir, help="the store the DATASET name is in")
    required = required_options(s)
    required.add_argument("--format", required=True, choices=["lerobot-v2.1"], help="the format to write")
    required.add_argument("--out", required=True, type=output_dir, metavar="DIR", help="a new folder")
    s.set_defaults(func=_export)


def _edit(args: argparse.Namespace) -> None:
    from lola_data import edit

    root = dataset_folder(args.dataset, args.store)
    if args.op == "delete-episodes":
        r = edit.delete_episodes(root, args.episodes)
    elif args.op == "recompute-stats":
        r = edit.recompute_stats(root)
    elif args.op == "rename-view":
        r = edit.rename_view(root, args.old, args.new)
    elif args.op == "split":
        names = tuple(args.names.split(",")) if args.names else None
        if names is not None and len(names) != 2:
            raise LolaDataError(f"split --names takes two names, got {args.names!r}")
        r = edit.split(root, fraction=args.fraction, names=names,
                       episodes=args.episodes)
    else:
        r = edit.merge([root] + [Path(p) for p in args.others], args.into)
    print(" ".join(f"{k}={v}" for k, v in r.items()))
    if args.op not in ("split", "merge"):
        print("the edited dataset has no sampling cache now: `lola-data cache build STORE` rebuilds it")


def add_edit(sub) -> None:
    s = sub.add_parser("edit", help="change a store dataset atomically (delete, split, merge, stats, views)")
    s.add_argument("dataset", metavar="DATASET", help="the store dataset to change: STORE/DATASET, or its name with --store")
    s.add_argument("--store", type=existing_dir, help="the store the DATASET name is in")
    ops = s.add_subparsers(dest="op", required=True)
    o = ops.add_parser("delete-episodes", help="remove episodes (indices renumbered)")
    o.add_argument("episodes", type=comma_ints, help="comma-separated episode indices")
    ops.add_parser("recompute-stats", help="re-derive every per-episode and global stat from the frames")
    o = ops.add_parser("rename-view", help="rename a camera (observation.images.OLD -> NEW)")
    o.add_argument("old", help="the camera's current name")
    o.add_argument("new", help="its new name")
    o = ops.add_parser("split", help="two new datasets: the first fraction (or listed) episodes, and the rest")
    o.add_argument("--fraction", type=positive_float, help="the share of episodes in the first part (0 < F < 1)")
    o.add_argument("--episodes", type=comma_ints, help="comma-separated indices for the first part")
    o.add_argument("--names", help="the two new datasets' names (default <dataset>_a,<dataset>_b)")
    o = ops.add_parser("merge", help="a new dataset with every episode of this and the others (same schema)")
    o.add_argument("others", nargs="+", type=existing_dir, help="STORE/<dataset> ...")
    o.add_argument("--into", required=True, help="the new dataset's name")
    s.set_defaults(func=_edit)
