"""Open X-Embodiment (RLDS/TFDS folders) -> store datasets, without TensorFlow.

`tfrecord` (framing + CRCs), `rlds` (a TFDS folder via tensorflow-datasets), `registry` +
`registry.yaml` (the 26 datasets as data), `standardize` (episode -> columns), `convert`
(shard jobs, in-process), `ray_jobs` (the same jobs on Ray), `rlds_writer` (writing RLDS
fixtures the real way). Docs: docs/oxe.md.
"""
