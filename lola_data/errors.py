"""The one exception hierarchy behind lola-data's one-line CLI errors.

Every error a user can cause (bad input, a broken store, a bad spec) is a `LolaDataError`
whose message already names the file, episode, frame or field at fault. The CLI prints
`lola-data: error: <message>` and exits non-zero; nothing else is caught there.
"""

from __future__ import annotations


class LolaDataError(Exception):
    """Base of every error lola-data raises on purpose."""

    exit_code = 1


class UsageError(LolaDataError):
    """A command line that parses but names something that is not there (a missing config file,
    a store where a dataset belongs): exit status 2, as argparse's own usage errors."""

    exit_code = 2


def rebuilt(cls: type[LolaDataError], message: str) -> LolaDataError:
    """An error of class `cls` carrying `message`, made without its constructor (which may take
    parts, not a message): how an error crosses from a DataLoader worker to the main process."""
    exc = cls.__new__(cls)
    Exception.__init__(exc, message)
    return exc


class StoreError(LolaDataError):
    """The store on disk is missing, unreadable or inconsistent."""


class ValidationError(StoreError):
    """`validate` found a violated invariant (the message names the first one)."""


class FrameError(LolaDataError):
    """An episode handed to the writer does not match the dataset's features."""

    def __init__(self, episode: str, feature: str, problem: str, frame: int | None = None):
        where = f"episode {episode!r}"
        if frame is not None:
            where += f", frame {frame}"
        super().__init__(f"{where}, feature {feature!r}: {problem}")
        self.episode, self.frame, self.feature = episode, frame, feature


class SchemaMismatchError(StoreError):
    """A writer's features or fps differ from those of the dataset it appends to."""


class SpecError(LolaDataError):
    """A mixture spec is malformed; the message is `file:line: field: problem`."""

    def __init__(self, path: str, line: int | None, field: str, problem: str):
        where = f"{path}:{line}" if line else str(path)
        super().__init__(f"{where}: {field}: {problem}" if field else f"{where}: {problem}")
        self.path, self.line, self.field = path, line, field


class WorkerDied(LolaDataError):
    """A DataLoader worker process ended without finishing (killed, or out of memory)."""
