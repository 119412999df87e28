"""Exports of store datasets into other tools' formats: `lerobot_v21` (LeRobot v2.1, read by
openpi's pinned LeRobot and, with `modality` writing `meta/modality.json`, by GR00T)."""

from lola_data.export.lerobot_v21 import export_lerobot_v21

__all__ = ["export_lerobot_v21"]
