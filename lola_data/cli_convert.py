"""`lola-data convert <source>`: one subparser per converter, with the arguments they share."""

from __future__ import annotations

import argparse
from pathlib import Path

from lola_data.cli_args import (check_names, comma_ints, comma_list, deprecated_alias, existing_dir, existing_file,
                                output_dir, positive_float, positive_int, required_options)
from lola_data.errors import LolaDataError


def add_convert(sub) -> None:
    conv = sub.add_parser("convert", help="convert a source format into the store").add_subparsers(
        dest="source", required=True, metavar="SOURCE")
    _add_convert_oxe(conv)
    _add_convert_agibot(conv)
    _add_convert_franka(conv)
    _add_convert_lerobot(conv)
    _add_convert_libero(conv)


def _convert_oxe(args: argparse.Namespace) -> None:
    from converters.oxe.convert import OxeOptions, run_oxe

    opt = OxeOptions(datasets=args.datasets, split=args.split,
                     max_episodes=args.max_episodes, skip_bad=args.skip_bad, registry=args.registry,
                     ray=args.ray is not None, ray_address=args.ray or None, workers=args.ray_cpus,
                     cache=not args.no_cache)
    run_oxe(args.src, args.out, opt)


def _converter(conv, name: str, help: str, src_help: str, jobs: str | None, src_type=existing_dir):
    """A `convert <name>` parser with the arguments every converter shares."""
    c = conv.add_parser(name, help=help, description=help)
    c.add_argument("src", metavar="SRC", type=src_type, help=src_help)
    required_options(c).add_argument("--out", required=True, type=output_dir, metavar="STORE",
                              help="the store to write into (created if absent; datasets already there are resumed)")
    if jobs:
        c.add_argument("--ray", nargs="?", const="", metavar="ADDRESS",
                       help=f"run {jobs} jobs on Ray (a local cluster when no address is given)")
        c.add_argument("--ray-cpus", type=positive_int, default=2, metavar="N",
                       help="CPUs of the local Ray cluster started by --ray")
        c.add_argument("--workers", dest="ray_cpus", type=positive_int, action=deprecated_alias("--ray-cpus"),
                       help=argparse.SUPPRESS)
    c.add_argument("--no-cache", action="store_true", help="do not build the sampling cache afterwards")
    c.set_defaults(resumes=True)  # episodes are committed atomically; a re-run skips those done
    return c


def _add_convert_oxe(conv) -> None:
    c = _converter(conv, "oxe", "Open X-Embodiment RLDS (TFDS folders) -> store, no TensorFlow",
                   "a TFDS data_dir (<name>/<version>/...), one dataset's <name> folder or its <version> folder",
                   "shard")
    c.add_argument("--datasets", type=comma_list, metavar="A,B",
                   help="comma-separated names or aliases (default: every registry dataset in SRC)")
    c.add_argument("--split", default="train", help="TFDS split to convert")
    c.add_argument("--max-episodes", type=positive_int, metavar="N",
                   help="at most this many episodes per dataset, the first ones (default: all)")
    c.add_argument("--skip-bad", action="store_true", help="skip corrupt shards/episodes, list them in the report")
    c.add_argument("--registry", type=existing_file, metavar="YAML",
                   help="YAML overriding or adding registry entries (see converters/oxe/registry.yaml)")
    c.set_defaults(func=_convert_oxe)


def _convert_agibot(args: argparse.Namespace) -> None:
    from converters.agibot.convert import AgibotOptions, run_agibot
    from converters.agibot.layout import CAMERAS, DEFAULT_CAMERAS

    cameras = tuple(args.cameras) if args.cameras else DEFAULT_CAMERAS
    check_names("AgiBot camera", cameras, CAMERAS, "--cameras")
    run_agibot(args.src, args.out, AgibotOptions(tasks=args.tasks, cameras=cameras, ray=args.ray is not None,
                                                 ray_address=args.ray or None, workers=args.ray_cpus,
                                                 cache=not args.no_cache, skip_bad=args.skip_bad))


def _add_convert_agibot(conv) -> None:
    c = _converter(conv, "agibot", "AgiBot World raw release (task JSON + h5 + mp4) -> store",
                   "the release root (task_info/, observations/, proprio_stats/, parameters/)", "episode")
    c.add_argument("--tasks", type=comma_ints, metavar="ID,ID", help="comma-separated task ids (default: all)")
    c.add_argument("--cameras", type=comma_list, metavar="CAM,CAM",
                   help="comma-separated cameras (default: head,hand_left,hand_right; fisheye opt-in)")
    c.add_argument("--skip-bad", action="store_true",
                   help="accept skipped episodes (listed in the report); a run that skips every one still fails")
    c.set_defaults(func=_convert_agibot)


def _convert_franka(args: argparse.Namespace) -> None:
    from converters.franka.convert import FrankaOptions, run_franka

    run_franka(args.src, args.out, FrankaOptions(topics=args.topics, fps=args.fps, instruction=args.instruction,
                                                 cameras=args.cameras or "map", skip_bad=args.skip_bad,
                                                 cache=not args.no_cache))


def _add_convert_franka(conv) -> None:
    c = _converter(conv, "franka", "Franka teleop logs (.mcap files, folders of them, rosbag2 folders) -> store",
                   "an .mcap/.db3 file, a rosbag2 folder, or a folder of them", None, Path)
    c.add_argument("--topics", type=existing_file, metavar="YAML",
                   help="topic map YAML (roles -> topics, joint names, tolerances; see docs/teleop.md)")
    c.add_argument("--cameras", choices=["auto", "none"],
                   help="auto: a view per image topic, named from the topic; none: a dataset without cameras "
                        "(default: the topic map's views)")
    c.add_argument("--skip-bad", action="store_true", help="skip logs that cannot convert, list them in the report")
    c.add_argument("--fps", type=positive_int, default=20, help="frame rate the logs are resampled to")
    c.add_argument("--instruction", help="instruction for logs without our episode metadata")
    c.set_defaults(func=_convert_franka)


def _convert_lerobot(args: argparse.Namespace) -> None:
    from converters.lerobot.convert import LeRobotOptions, run_lerobot

    run_lerobot(args.src, args.out, LeRobotOptions(name=args.name, views=args.views, reencode=args.reencode,
                                                   episodes=args.episodes, skip_bad=args.skip_bad,
                                                   ray=args.ray is not None, ray_address=args.ray or None,
                                                   workers=args.ray_cpus, cache=not args.no_cache))


def _add_convert_lerobot(conv) -> None:
    c = _converter(conv, "lerobot", "LeRobot datasets (v2.0, v2.1, v3.0) -> store, videos packet-copied where possible",
                   "a LeRobot dataset folder (meta/info.json) or a folder of them", "episode")
    c.add_argument("--name", help="store dataset name (one dataset only; default: the folder's name)")
    c.add_argument("--views", type=existing_file, metavar="YAML",
                   help="YAML: camera key -> view name, or null to drop (see docs/lerobot.md)")
    c.add_argument("--reencode", action="store_true", help="re-encode every video instead of copying packets")
    c.add_argument("--episodes", type=comma_ints, metavar="I,J", help="comma-separated source episode indices (default: all)")
    c.add_argument("--skip-bad", action="store_true",
                   help="accept skipped episodes (listed in the report); a run that skips every one still fails")
    c.set_defaults(func=_convert_lerobot)


def _convert_libero(args: argparse.Namespace) -> None:
    from converters.libero.cleaning import OPENVLA_NOOP_THRESHOLD, Cleaning
    from converters.libero.convert import LiberoOptions, run_libero

    if args.openvla and (args.drop_noops is not None or args.rotate_180 or args.resize is not None):
        raise LolaDataError("--openvla sets --drop-noops 1e-4 --rotate-180 --resize 256; give it alone")
    if args.openvla:
        cleaning = Cleaning(OPENVLA_NOOP_THRESHOLD, True, 256)
    else:
        cleaning = Cleaning(args.drop_noops, args.rotate_180, args.resize)
    run_libero(args.src, args.out, LiberoOptions(suites=args.suites, cleaning=cleaning, ray=args.ray is not None,
                                                 ray_address=args.ray or None, workers=args.ray_cpus,
                                                 cache=not args.no_cache))


def _add_convert_libero(conv) -> None:
    c = _converter(conv, "libero", "LIBERO HDF5 release (one file per task) -> one dataset per suite",
                   "the LIBERO datasets folder (libero_spatial/, libero_object/, ...) or one suite's folder", "file")
    c.add_argument("--suites", type=comma_list, metavar="S,S", help="comma-separated suites (default: every suite folder in SRC)")
    c.add_argument("--drop-noops", nargs="?", type=positive_float, const=1e-4, metavar="THRESHOLD",
                   help="drop no-op steps: movement norm < THRESHOLD (default 1e-4) and gripper unchanged")
    c.add_argument("--rotate-180", action="store_true", help="rotate images 180 degrees (the release is upside down)")
    c.add_argument("--resize", type=positive_int, metavar="N", help="resize images to N x N")
    c.add_argument("--openvla", action="store_true", help="OpenVLA's cleaning: --drop-noops --rotate-180 --resize 256")
    c.set_defaults(func=_convert_libero)
