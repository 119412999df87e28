"""Argument checking for every `lola-data` verb: typed argparse `type=` callables, a parser
whose errors are one line, and a help formatter that shows every default.

A `type=` callable raises `argparse.ArgumentTypeError`; argparse names the flag, so a bad value
reads `lola-data mix: error: argument --samples: must be an integer >= 1, got '0'`.
"""

from __future__ import annotations

import argparse
import difflib
import os
import sys
import tempfile
from pathlib import Path
from typing import Callable, Iterable, NoReturn

from lola_data.errors import LolaDataError, UsageError

USAGE_EXIT = 2  # a malformed command line, as argparse and POSIX tools use


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr, with a pointer to --help."""

    def error(self, message: str) -> NoReturn:
        self.exit(USAGE_EXIT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """Appends `(default: X)` to every option with a real default (not None, not a flag's False)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if "%(default)" in text or default is None or default is argparse.SUPPRESS or action.nargs == 0:
            return text
        shown = " ".join(map(str, default)) if isinstance(default, (list, tuple)) else "%(default)s"
        return f"{text} (default: {shown})"


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None


def int_at_least(low: int) -> Callable[[str], int]:
    def check(text: str) -> int:
        v = _integer(text)
        if v < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}")
        return v
    check.__name__ = f"integer >= {low}"
    return check


positive_int = int_at_least(1)
nonneg_int = int_at_least(0)


def int_in(low: int, high: int) -> Callable[[str], int]:
    def check(text: str) -> int:
        v = _integer(text)
        if not low <= v <= high:
            raise argparse.ArgumentTypeError(f"must be an integer from {low} to {high}, got {text!r}")
        return v
    check.__name__ = f"integer {low}..{high}"
    return check


def positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not v > 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return v


def _existing(text: str, folder: bool) -> Path:
    p = Path(text)
    kind, other = ("folder", "file") if folder else ("file", "folder")
    if not p.exists():
        raise argparse.ArgumentTypeError(f"{text}: no such {kind}")
    if p.is_dir() != folder:
        raise argparse.ArgumentTypeError(f"{text}: is a {other}, not a {kind}")
    return p


def existing_dir(text: str) -> Path:
    return _existing(text, folder=True)


def existing_file(text: str) -> Path:
    return _existing(text, folder=False)


def _writable(text: str, folder: Path) -> None:
    """Files can be created in `folder`, tried by creating one: `os.access` answers yes for root on
    a read-only or immutable folder, where the real write then fails after the work is done."""
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".lola-write-probe-")
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"{text}: cannot write into {folder} ({exc.strerror.lower()})") from None
    os.close(fd)
    os.unlink(probe)


def output_dir(text: str) -> Path:
    """A folder to create or add to: not a file, under a folder that exists or can be made, and
    writable (checked before any work, not found out when the first file is written)."""
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a file, not a folder")
    parent = next((a for a in (p.absolute(), *p.absolute().parents) if a.exists()), None)
    if parent is not None and not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: {parent} is a file, not a folder")
    if parent is not None:
        _writable(text, parent)
    return p


def output_file(text: str) -> Path:
    """A file to write: its folder must exist and be writable, and it must not be a folder itself."""
    p = Path(text)
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a folder, not a file")
    if not p.absolute().parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: the folder {p.parent} does not exist")
    _writable(text, p.absolute().parent)
    return p


def comma_list(text: str) -> list[str]:
    items = [t.strip() for t in text.split(",")]
    if not text.strip() or any(not t for t in items):
        raise argparse.ArgumentTypeError(f"must be comma-separated names without blanks, got {text!r}")
    return items


def comma_ints(text: str) -> list[int]:
    try:
        return [int(t) for t in comma_list(text)]
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be comma-separated integers, got {text!r}") from None


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """` (did you mean 'x'?)`, or the list of choices when nothing is close."""
    choices = sorted(set(choices))
    close = difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    if close:
        return f" (did you mean {close[0]!r}?)"
    return f" (known: {', '.join(choices)})" if choices else " (none known)"


def check_names(what: str, names: Iterable[str], known: Iterable[str], where: str) -> None:
    """Every name is known, or a one-line error with the closest known one."""
    known = list(known)
    for n in names:
        if n not in known:
            raise LolaDataError(f"{where}: no {what} {n!r}{did_you_mean(n, known)}")


def store_datasets(store: Path) -> list[str]:
    """The datasets of a store folder; an empty folder or one dataset's folder is an error."""
    from lola_data.store.reader import Store

    names = Store(store).dataset_names()
    if names:
        return names
    if (store / "meta" / "info.json").exists():
        raise LolaDataError(f"{store}: is one dataset's folder, not a store; pass the folder above it "
                            f"({store.absolute().parent})")
    raise LolaDataError(f"{store}: no datasets here (a store holds <dataset>/meta/info.json folders; "
                        f"`lola-data convert` writes them)")


def add_store(parser: argparse.ArgumentParser) -> None:
    """`--store STORE`, the spelling of every verb, and the positional `STORE` kept beside it."""
    parser.add_argument("store_arg", nargs="?", type=existing_dir, metavar="STORE",
                        help="the store (a folder of datasets); the same as --store")
    parser.add_argument("--store", type=existing_dir, help="the store (a folder of datasets)")


def the_store(args: argparse.Namespace) -> Path:
    """The store of a verb that takes both spellings: one of them, or both naming one folder."""
    given = [p for p in (args.store, args.store_arg) if p is not None]
    if not given:
        raise UsageError("the store is required: --store STORE (or STORE as the first argument)")
    if len(given) == 2 and given[0].resolve() != given[1].resolve():
        raise UsageError(f"two stores given: --store {given[0]} and {given[1]}; pass one")
    return given[0]


def dataset_folder(text: str, store: Path | None = None) -> Path:
    """One dataset of a store, as STORE/DATASET or as a name in `store`; a store where a dataset
    belongs, or a name the store lacks, is one line with the fix."""
    from lola_data.store.reader import Store

    path = store / text if store is not None else Path(text)
    parent = path.parent
    if not path.exists():
        known = Store(parent).dataset_names() if parent.is_dir() else []
        if known:
            raise UsageError(f"{path}: no dataset {path.name!r} in {parent}{did_you_mean(path.name, known)}")
        raise UsageError(f"{path}: no such folder")
    if not path.is_dir():
        raise UsageError(f"{path}: is a file, not a folder")
    if not (path / "meta" / "info.json").exists():
        inside = Store(path).dataset_names()
        if inside:
            raise UsageError(f"{path}: is a store, not a dataset; name one of its datasets: {path}/{inside[0]}"
                             f"{' (datasets: ' + ', '.join(inside) + ')' if len(inside) > 1 else ''}")
        raise UsageError(f"{path}: not a dataset (no meta/info.json)")
    return path


def deprecated_alias(new: str) -> type[argparse.Action]:
    """An option kept for one release: stores into `new`'s destination and says so on stderr."""

    class Alias(argparse.Action):
        def __call__(self, parser, namespace, values, option_string=None):
            print(f"lola-data: warning: {option_string} is deprecated; use {new}", file=sys.stderr)
            setattr(namespace, self.dest, values)

    return Alias


def required_options(parser: argparse.ArgumentParser):
    """The group that lists a verb's required options apart from the optional ones in --help."""
    return parser.add_argument_group("required options")
