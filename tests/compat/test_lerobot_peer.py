"""The benchmark's LeRobot peer runs LeRobot as its users do and reports what really ran: the
video backend LeRobot resolved (its default, torchcodec, once the system FFmpeg libraries
are installed: `make compat` installs them) and its DataLoader workers."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from lola_data.cache import build_store_cache
from lola_data.stream import StreamPlan
from lola_data.stream.peer_config import anchor_rows, peer_config
from stream_helpers import spec_text, write_indexed

PEER = Path(__file__).parents[2] / "lola_data" / "stream" / "lerobot_peer.py"


@pytest.fixture(scope="module")
def plan(tmp_path_factory) -> StreamPlan:
    tmp = tmp_path_factory.mktemp("peer")
    store = tmp / "store"
    write_indexed(store, "bench_arm", [20, 12], ("primary", "secondary", "wrist"), fps=10)
    build_store_cache(store, progress=False)
    spec = tmp / "spec.yaml"
    spec.write_text(spec_text([{"name": "bench_arm", "weight": 1}], action_horizon=4))
    return StreamPlan(store, spec)


def _run(plan: StreamPlan, tmp_path: Path, **kw) -> dict:
    cfg = peer_config(plan, anchor_rows(plan, 0, 1), anchor_rows(plan, 1, 2), **kw)
    config, out = tmp_path / "config.json", tmp_path / "out.json"
    config.write_text(json.dumps(cfg))
    proc = subprocess.run([os.environ["LEROBOT_PYTHON"], str(PEER), str(config), str(out)], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(out.read_text())


def test_peer_left_on_lerobots_default_decodes_with_torchcodec_through_dataloader_workers(plan, tmp_path):
    res = _run(plan, tmp_path, workers=2)
    assert res["video_backend_asked"] is None
    assert res["video_backend"] == "torchcodec"  # LeRobot 0.6.1's documented default where torchcodec loads
    assert res["versions"]["torchcodec"]
    assert (res["workers"], res["sample_processes"], res["built_in_this_process"]) == (2, 2, False)
    assert res["samples"] == 2 * plan.global_batch


def test_peer_reports_the_backend_lerobot_resolved_not_a_constant(plan, tmp_path):
    res = _run(plan, tmp_path, video_backend="pyav")
    assert (res["video_backend_asked"], res["video_backend"]) == ("pyav", "pyav")
    assert (res["workers"], res["sample_processes"], res["built_in_this_process"]) == (0, 1, True)
