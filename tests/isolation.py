"""What the engine must run without: the truck project's packages, and a blocker that makes importing them fail."""
from __future__ import annotations

import importlib.abc

PROJECT_PACKAGES = ("truckassist", "truckapp", "truckfmu", "fmus")


class ProjectBlocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in PROJECT_PACKAGES:
            raise ImportError(f"{name}: the engine's tests run without the truck project")
        return None
