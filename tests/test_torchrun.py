"""Under torchrun, make_dataloader takes rank and world size from torch.distributed and the ranks
together stream exactly the single-process sequence."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from lola_data.stream import make_dataloader
from stream_helpers import spec_text, two_dataset_store


def test_two_rank_torchrun_streams_the_single_process_sequence(tmp_path):
    store = two_dataset_store(tmp_path)
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text([{"name": "arm", "weight": 2}, {"name": "duo", "weight": 1}]))
    out = tmp_path / "ranks.json"
    target = Path(__file__).with_name("torchrun_target.py")
    proc = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port",
                           "29517", str(target), str(store), str(spec), str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    ranks = sorted(json.loads(out.read_text()), key=lambda r: r["rank"])
    assert [r["step"] for r in ranks] == [4, 4]
    single = np.concatenate([b["global_index"].numpy() for b in make_dataloader(store, spec, 12, rank=0, world_size=1,
                                                                                 steps=4)])
    interleaved = np.stack([np.array(r["seen"]).reshape(4, 6) for r in ranks], 1).reshape(-1)
    assert (interleaved == single).all()
