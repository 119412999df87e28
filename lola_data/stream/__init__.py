"""LoLA samples from a bound mixture: per-dataset sources, sample assembly, the torch stream."""

from lola_data.stream.loader import LolaDataLoader, LolaStream, StreamPlan, make_dataloader

__all__ = ["LolaDataLoader", "LolaStream", "StreamPlan", "make_dataloader"]
