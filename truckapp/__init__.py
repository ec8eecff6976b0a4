"""truckapp: the project's application, the one place that wires the generic engine to the truck core.

- :mod:`truckapp.components`  the registry of the closed loop's components (one entry per FMU)
- :mod:`truckapp.system`      the wiring of Fig. 1, the paper's scenarios, the plain Python loop
- :mod:`truckapp.build`       builds the FMUs with pythonfmu (core and glue bundled, host shim)
- :mod:`truckapp.systems`     writes the SSP systems of ``ssp_models/`` and packs ``.ssp`` archives
- :mod:`truckapp.reference`   writes the FMUs' reference results from the core
- :mod:`truckapp.docs`        writes the variable tables of the FMU READMEs
- :mod:`truckapp.kpi`         KPIs of a run
- :mod:`truckapp.figures`     the figures of the paper's experiment (matplotlib)
- :mod:`truckapp.stability`   section g with python-control
- :mod:`truckapp.study`       statistics of the off/on, day/night study
- :mod:`truckapp.cli`         the ``orchestrator`` command: the engine's commands, the main job,
                              study, stability, build and ``--track``

Nothing here is bundled into an FMU: the FMUs carry ``truckassist`` (the core) and
``fmus/truckfmu.py`` (the glue) only, so host-side analysis is free to import
matplotlib or python-control.
"""
from orchestrator import OrchestratorError


class AppError(OrchestratorError):
    """A problem with the user's input to the application (a track, a build environment), as one line."""
