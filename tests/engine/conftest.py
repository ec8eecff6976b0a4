"""The engine's tests use FMUs built here from other people's kind of sources, never the truck project.

With ``ORCHESTRATOR_ENGINE_ONLY=1`` in the environment, importing the truck core, the
application or the FMU glue fails, which shows that the engine and its tests run without
them (``test_isolation.py`` runs this folder so).
"""
from __future__ import annotations

import os
import sys

from isolation import ProjectBlocker

if os.environ.get("ORCHESTRATOR_ENGINE_ONLY") == "1":
    sys.meta_path.insert(0, ProjectBlocker())
