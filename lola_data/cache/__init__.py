"""The sampling cache: frames pre-resized to the sample sizes, plus numeric columns as flat
arrays, in each dataset's `lola/cache/` sidecar. Rebuildable from the LeRobot part at any time."""

from lola_data.cache.build import build_cache, build_store_cache
from lola_data.cache.layout import CacheOptions
from lola_data.cache.read import SampleCache

__all__ = ["CacheOptions", "SampleCache", "build_cache", "build_store_cache"]
