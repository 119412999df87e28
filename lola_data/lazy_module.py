"""A module imported on first attribute access, for heavy imports that most commands never use
(PyAV: `mix` and `train` read the sampling cache and never decode video).

Thread-safe: the cache build's decoding threads may all reach for the module at once, and a
thread must never see it half-initialized (which `importlib.util.LazyLoader` allows on 3.11).
"""

from __future__ import annotations

import importlib
import threading
from types import ModuleType


class _LazyModule(ModuleType):
    def __init__(self, name: str):
        super().__init__(name)
        self._lock = threading.Lock()
        self._module: ModuleType | None = None

    def __getattr__(self, attr: str):
        module = self._module
        if module is None:
            with self._lock:
                if self._module is None:
                    self._module = importlib.import_module(self.__name__)
                module = self._module
        return getattr(module, attr)


def lazy_module(name: str) -> ModuleType:
    return _LazyModule(name)
