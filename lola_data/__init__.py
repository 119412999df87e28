"""lola-data: robot data for LoLA-style long-horizon vision-language-action pretraining.

The store (`lola_data.store`) is a folder of LeRobotDataset v3.0 datasets that the real
`lerobot` package opens unchanged; see README.md and docs/contract.md for the whole pipeline.
"""

__version__ = "0.1.0"
