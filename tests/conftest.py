"""Fixtures shared by the unit tests; the builders themselves are in helpers.py."""

from __future__ import annotations

import pytest

from helpers import FPS, small_features
from lola_data.store import DatasetSchema


@pytest.fixture
def schema() -> DatasetSchema:
    return DatasetSchema(fps=FPS, features=small_features(), robot_type="test_arm")
