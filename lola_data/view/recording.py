"""Where a view goes: an `.rrd` file, written atomically (a partial file never has the final
name), or a Rerun viewer spawned for it."""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from lola_data.view import require_rerun

APPLICATION_ID = "lola-data"


@contextmanager
def recording(recording_id: str, out: Path | None) -> Iterator:
    """A Rerun `RecordingStream` named `recording_id` writing `out`, or a spawned viewer when
    `out` is None.

    The file is written as `out.tmp` and renamed once the stream is flushed and closed, so an
    interrupted view leaves no `.rrd` that looks whole; re-running writes it again from the
    start (a view costs about what the mix it shows costs, so there is nothing worth resuming)."""
    rr = require_rerun()
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    tmp = None if out is None else Path(out).with_name(Path(out).name + ".tmp")
    if tmp is None:
        rec.spawn()
    else:
        rec.save(tmp)
    try:
        yield rec
        rec.flush()
    except BaseException:
        rec.disconnect()
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise
    rec.disconnect()
    if tmp is not None:
        os.replace(tmp, out)
