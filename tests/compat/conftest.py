"""The compatibility suite needs the LeRobot 0.6.1 venv; `make compat` builds it and sets LEROBOT_PYTHON."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parents[1]))  # tests/conftest.py helpers

SIDE = Path(__file__).with_name("lerobot_side.py")


@pytest.fixture(scope="session")
def lerobot():
    """Call lerobot_side.py in the LeRobot venv; returns the .npz it wrote."""
    python = os.environ.get("LEROBOT_PYTHON")
    if not python or not Path(python).exists():
        pytest.fail("LEROBOT_PYTHON is not set to the LeRobot 0.6.1 venv's python: run `make compat`")

    def call(*args: str, out: Path) -> dict:
        proc = subprocess.run([python, str(SIDE), *args], capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-4000:]
        with np.load(out, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}

    return call
