"""Named instants inside store changes where a test can kill the process or see it pass.

`LOLA_DATA_CRASH_AT=name:n` SIGKILLs the process the n-th time it reaches `crash_point(name)`
(n counts from 1), so a kill test can aim inside a seal or a cleanup instead of hoping a random
instant lands there. `LOLA_DATA_CRASH_TRACE=FILE` appends each point's name to FILE as it is
reached, so a random kill can be attributed to the phase it interrupted. Both are unset in
normal runs, where a crash point costs one dictionary lookup.
"""

from __future__ import annotations

import os
import signal

CRASH_AT_ENV = "LOLA_DATA_CRASH_AT"
TRACE_ENV = "LOLA_DATA_CRASH_TRACE"
_reached: dict[str, int] = {}


def crash_point(name: str) -> None:
    trace = os.environ.get(TRACE_ENV)
    if trace:
        with open(trace, "a") as fh:
            fh.write(name + "\n")
    target = os.environ.get(CRASH_AT_ENV)
    if not target:
        return
    want, _, nth = target.rpartition(":")
    if want != name:
        return
    _reached[name] = _reached.get(name, 0) + 1
    if _reached[name] == int(nth):
        os.kill(os.getpid(), signal.SIGKILL)
