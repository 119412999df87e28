"""The lazily imported module loads once, on first use, safely from many threads at once."""

from __future__ import annotations

import subprocess
import sys


def test_mix_path_does_not_import_pyav_and_threads_see_a_whole_module():
    code = """
import sys
from concurrent.futures import ThreadPoolExecutor
import lola_data.stream.run, lola_data.store.video as video
assert "av" not in sys.modules, "importing the stream loaded PyAV"
with ThreadPoolExecutor(8) as pool:
    errors = list(pool.map(lambda _: video.av.FFmpegError, range(64)))
assert "av" in sys.modules and all(e is sys.modules["av"].FFmpegError for e in errors)
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
