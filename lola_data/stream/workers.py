"""A DataLoader worker that dies (killed, or ended by the kernel's out-of-memory killer) is one
line naming it and how it ended, never torch's traceback, wherever the main process is when it
happens.

Torch learns of the death in one of three ways: its SIGCHLD handler raises a RuntimeError in the
main thread at whatever line that thread is running (inside the consumer's own loop body, where
no `except` of ours can see it); the next batch's wait finds the worker gone and raises a
RuntimeError; or the hand-over of a batch in flight fails with the dead worker's socket reset.
`surviving` therefore keeps torch's SIGCHLD handler from raising (it records the death) and
turns the other two into `WorkerDied` at the next batch. The rejected alternative, catching
torch's RuntimeError wherever it lands, would need every consumer to wrap its loop, and a raise
from a signal can land inside an import and hang the process (see `_HeldSigchld`). Cost: a
death is reported at most torch's 5 s status poll after it.
The worker's batch memory is an anonymous memfd (stream/buffers.py): the kernel has freed it
already, and nothing is left in /dev/shm.
"""

from __future__ import annotations

import signal
import threading
import time
from typing import Iterator

from torch.utils.data import DataLoader

from lola_data.errors import WorkerDied

TORCH_PREFIX = "DataLoader worker"  # how torch's worker-death messages begin


def surviving(loader: DataLoader) -> Iterator[dict]:
    """The loader's batches; a worker's death becomes `WorkerDied` at the next batch."""
    it, held = None, _HeldSigchld()
    try:
        while True:
            try:
                if it is None:
                    it = iter(loader)  # installs torch's SIGCHLD handler (once per process)
                    if loader.num_workers:
                        held.install()
                if held.death:  # noticed while the consumer ran
                    raise RuntimeError(held.death)
                batch = next(it)
            except StopIteration:
                return
            except (RuntimeError, ConnectionError, EOFError) as exc:
                dead = _dead_workers(it)
                if not dead and not str(exc).startswith(TORCH_PREFIX):
                    raise
                # torch's shutdown, now: it unregisters the workers from its SIGCHLD check before
                # the handler is restored (the iterator itself lives on in the traceback)
                getattr(it, "_shutdown_workers", lambda: None)()
                what = ", ".join(f"pid {pid} {how}" for pid, how in dead) or str(exc).strip().splitlines()[0]
                raise WorkerDied(f"DataLoader worker ({what}) ended mid-stream; the kernel's out-of-memory killer "
                                 f"ends a process this way (see dmesg): re-run with fewer workers (--workers) or a "
                                 f"smaller batch") from None
            yield batch
    finally:
        held.restore()


class _HeldSigchld:
    """Wraps the SIGCHLD handler (torch's) so that its worker-death RuntimeError is recorded, never
    raised from the signal: a raise lands at whatever line the main thread runs, and one that
    lands inside an import leaves the module half-initialised and the next import of it waiting
    forever (seen: torch's lazy logging import inside `DataLoader.__next__`). Torch's own status
    poll (every 5 s while a batch is awaited) raises the same error from ordinary code instead.
    Off the main thread torch installs none, and nothing is wrapped."""

    def __init__(self):
        self.previous, self.death = None, None

    def install(self) -> None:
        previous = signal.getsignal(signal.SIGCHLD)
        if threading.current_thread() is not threading.main_thread() or not callable(previous):
            return

        def handler(signum, frame):
            try:
                previous(signum, frame)
            except RuntimeError as exc:
                if not str(exc).startswith(TORCH_PREFIX):
                    raise
                self.death = str(exc)

        self.previous = previous
        signal.signal(signal.SIGCHLD, handler)

    def restore(self) -> None:
        if self.previous is not None:
            signal.signal(signal.SIGCHLD, self.previous)
            self.previous = None


def _dead_workers(it, wait_s: float = 2.0) -> list[tuple[int, str]]:
    """(pid, how it ended) of the iterator's workers that have exited, waiting up to `wait_s` for
    one that is still being torn down."""
    workers = getattr(it, "_workers", [])  # torch's worker processes (multiprocessing.Process)
    deadline = time.monotonic() + wait_s
    while True:
        dead = [w for w in workers if not w.is_alive()]
        if dead or not workers or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    return [(w.pid, f"killed by signal {-w.exitcode}" if w.exitcode and w.exitcode < 0 else f"exit code {w.exitcode}")
            for w in dead]


def quiet_hand_over(worker_id: int) -> None:
    """`worker_init_fn`: a batch hand-over that the main process cut off while tearing the stream
    down (after another worker died, or an error) ends the worker's hand-over thread without the
    traceback Python would print for it; the main process reports the cause in one line."""
    default = threading.excepthook

    def hook(args) -> None:
        tb, in_sharer = args.exc_traceback, False
        while tb is not None:
            in_sharer |= tb.tb_frame.f_code.co_filename.endswith("resource_sharer.py")
            tb = tb.tb_next
        if not (in_sharer and issubclass(args.exc_type, (ConnectionError, EOFError))):
            default(args)

    threading.excepthook = hook
