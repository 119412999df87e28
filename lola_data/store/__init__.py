"""The store: LeRobot v3.0 datasets written atomically and read with random access.

Modules, one concern each: `layout` (paths), `features` (schema as data), `stats`, `video`,
`video_copy` (an episode's stream cut out of any LeRobot mp4 by packet copy), `staging` (durable
episodes), `seal` (atomic commit), `metadata` (meta/ files), `writer`, `reader`, `validate`,
`summary` (inspect).
"""

from lola_data.store.features import Feature, FeatureSet
from lola_data.store.reader import DatasetReader, Store
from lola_data.store.seal import DatasetSchema
from lola_data.store.validate import validate_dataset, validate_store
from lola_data.store.video import VideoEncoding
from lola_data.store.writer import DatasetWriter, episode_key

__all__ = ["DatasetReader", "DatasetSchema", "DatasetWriter", "Feature", "FeatureSet", "Store", "VideoEncoding",
           "episode_key", "validate_dataset", "validate_store"]
