"""The demo's LIBERO step: libero.yaml's no-op filter removes exactly the no-op steps planted in
the generated release, counted here from the release's HDF5 files, not by the cleaning code."""

from __future__ import annotations

import h5py
import numpy as np

from lola_data.demo_libero import TASKS, run_libero_demo


def planted_noops(task_file) -> int:
    """Steps that move nothing (the six movement dims exactly 0) and repeat the gripper command
    of the step before (or are the first step): how the release writer plants its no-ops."""
    count = 0
    with h5py.File(task_file) as f:
        for demo in f["data"].values():
            a = demo["actions"][()]
            still = np.all(a[:, :6] == 0, axis=1)
            same_gripper = np.concatenate([[True], a[1:, 6] == a[:-1, 6]])
            count += int(np.sum(still & same_gripper))
    return count


def test_the_libero_demo_removes_exactly_the_planted_noop_anchors(tmp_path):
    (tmp_path / "reports").mkdir()
    result = run_libero_demo(tmp_path, tmp_path / "store", tmp_path / "reports", demos=2, samples=64)
    planted = {suite: planted_noops(tmp_path / "sources" / "libero" / suite / f"{stem}.hdf5")
               for suite, (stem, _) in TASKS.items()}
    assert all(n > 0 for n in planted.values()), planted
    assert result["noop_anchors_removed"] == planted
    assert result["episodes"] == 2 * len(TASKS)
