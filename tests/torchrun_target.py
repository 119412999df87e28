"""Run by tests/test_torchrun.py under `torchrun --nproc_per_node 2`: each rank streams its slice
with rank and world size taken from torch.distributed, and rank 0 writes what every rank saw."""

import json
import sys

import numpy as np
import torch.distributed as dist

from lola_data.stream import make_dataloader

store, spec, out = sys.argv[1:4]
dist.init_process_group("gloo")
loader = make_dataloader(store, spec, 12, num_workers=1, steps=4)
assert (loader.rank, loader.world_size) == (dist.get_rank(), dist.get_world_size())
seen = np.concatenate([b["global_index"].numpy() for b in loader]).tolist()
everyone = [None] * dist.get_world_size()
dist.all_gather_object(everyone, {"rank": dist.get_rank(), "seen": seen, "step": loader.state_dict()["step"]})
if dist.get_rank() == 0:
    with open(out, "w") as f:
        json.dump(everyone, f)
dist.destroy_process_group()
