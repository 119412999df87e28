"""LeRobot 0.6.1's `delta_timestamps` and our stream build the same LoLA sample from one store:
the same history frames (clamped and padded alike), the same current views, state, action
chunk and instruction. This is the sample definition `lola-data bench` times both on."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np

from lola_data.mixture.schedule import Rows
from lola_data.cache import build_store_cache
from lola_data.stream import StreamPlan
from lola_data.stream.peer_config import peer_config
from stream_helpers import decode, spec_text, write_indexed

PEER = Path(__file__).parents[2] / "lola_data" / "stream" / "lerobot_peer.py"


def test_lerobot_delta_timestamps_give_our_sample(tmp_path):
    store = tmp_path / "store"
    lengths = [30, 5, 20]
    write_indexed(store, "bench_arm", lengths, ("primary", "secondary", "wrist"), fps=10)
    build_store_cache(store, progress=False)
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text([{"name": "bench_arm", "weight": 1}], action_horizon=16, state_width=32,
                              action_width=32))
    anchors = [(0, 0), (0, 3), (0, 29), (1, 2), (1, 4), (2, 10), (2, 19)]
    starts = np.cumsum([0] + lengths)
    rows = [int(starts[e] + f) for e, f in anchors]
    out, dump, config = tmp_path / "peer.json", tmp_path / "peer.npz", tmp_path / "peer-config.json"
    plan = StreamPlan(store, spec)
    config.write_text(json.dumps(peer_config(plan, rows[:1], rows)))
    proc = subprocess.run([os.environ["LEROBOT_PYTHON"], str(PEER), str(config), str(out), str(dump)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    theirs = dict(np.load(dump))
    e, f = np.array(anchors).T
    ours = plan.assembler.batch(Rows(np.arange(len(e)), np.zeros(len(e), np.int64), e, f))
    for i in range(len(anchors)):
        assert [decode(x) for x in ours["history"][i].numpy()] == [decode(x) for x in theirs["history"][i]]
        assert [decode(x) for x in ours["images"][i].numpy()] == [decode(x) for x in theirs["images"][i]]
    assert (ours["history_mask"].numpy() == theirs["history_mask"]).all()
    assert np.allclose(ours["state"].numpy(), theirs["state"], atol=1e-4)
    real = ours["action_mask"].numpy()[:, :, 0]
    assert (real == theirs["action_mask"]).all()
    assert np.allclose(ours["actions"].numpy()[real], theirs["actions"][real], atol=1e-4)
    assert list(ours["instruction"]) == theirs["instruction"].tolist()
