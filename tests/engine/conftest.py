"""The engine's tests use FMUs built here from other people's kind of sources, never the truck project.

With ``ORCHESTRATOR_ENGINE_ONLY=1`` in the environment, importing the truck core, the
application or the FMU glue fails, which shows that the engine and its tests run without
them (``test_isolation.py`` runs this folder so).
"""
from __future__ import annotations

import importlib.abc
import os
import sys

PROJECT_PACKAGES = ("truckassist", "truckapp", "truckfmu", "fmus")


class _ProjectBlocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in PROJECT_PACKAGES:
            raise ImportError(f"{name}: the engine's tests run without the truck project")
        return None


if os.environ.get("ORCHESTRATOR_ENGINE_ONLY") == "1":
    sys.meta_path.insert(0, _ProjectBlocker())
