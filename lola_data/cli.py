"""The `lola-data` command line (see DESIGN.md). Every error is one line on stderr."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from lola_data.errors import LolaDataError, NotImplementedYet

_LATER = {
    "convert oxe": "issue #3 (Open X-Embodiment converter)",
    "convert agibot": "issue #6 (AgiBot World converter)",
    "convert franka": "issue #5 (Franka teleoperation and MCAP converter)",
    "mix": "issue #4 (mixture sampler and streaming DataLoader)",
    "train": "issue #7 (slim LoLA trainer)",
    "teleop": "issue #5 (Franka teleoperation)",
}


def _not_yet(name: str):
    def run(_args: argparse.Namespace) -> None:
        raise NotImplementedYet(f"'{name}' is not implemented yet; it is owned by {_LATER[name]}")
    return run


def _inspect(args: argparse.Namespace) -> None:
    from lola_data.store.summary import render

    print(render(Path(args.store)))


def _validate(args: argparse.Namespace) -> None:
    from lola_data.store.validate import validate_store

    for name, s in validate_store(Path(args.store)).items():
        print(f"ok  {name}: {s['episodes']} episodes, {s['frames']} frames, {s['tasks']} tasks")


def _demo(args: argparse.Namespace) -> None:
    from lola_data.demo import run

    run(Path(args.out))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lola-data", description="Robot data for LoLA-style VLA pretraining.")
    sub = p.add_subparsers(dest="command", required=True)

    conv = sub.add_parser("convert", help="convert a source format into the store").add_subparsers(
        dest="source", required=True)
    for src in ("oxe", "agibot", "franka"):
        c = conv.add_parser(src, help=f"(not yet) owned by {_LATER['convert ' + src]}")
        c.add_argument("src")
        c.add_argument("--out", required=True)
        c.set_defaults(func=_not_yet(f"convert {src}"), allow_extra=True)

    for name in ("mix", "train", "teleop"):
        s = sub.add_parser(name, help=f"(not yet) owned by {_LATER[name]}")
        s.set_defaults(func=_not_yet(name), allow_extra=True)

    s = sub.add_parser("inspect", help="a table of the datasets in a store")
    s.add_argument("store")
    s.set_defaults(func=_inspect)

    s = sub.add_parser("validate", help="check every invariant of every dataset in a store")
    s.add_argument("store")
    s.set_defaults(func=_validate)

    s = sub.add_parser("demo", help="run the whole pipeline on generated data")
    s.add_argument("--out", default="demo-out", help="folder for sources, store and reports (default: demo-out)")
    s.set_defaults(func=_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and not getattr(args, "allow_extra", False):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    try:
        args.func(args)
    except LolaDataError as exc:
        print(f"lola-data: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("lola-data: interrupted; re-run the same command to resume", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
