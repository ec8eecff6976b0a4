"""orchestrator: a generic SSP/FMI 2.0 co-simulation master on fmpy, and the project's CLI.

- :mod:`orchestrator.ssp`         typed object model of SSD/SSV/SSM files, and their reader
- :mod:`orchestrator.ssp_writer`  SSD/SSV/SSM files written back, .ssp archives packed, flat SSDs
- :mod:`orchestrator.structure`   a system of systems flattened: components, routes, start values
- :mod:`orchestrator.units`       SSP and FMI unit definitions and conversions
- :mod:`orchestrator.experiment`  start, stop and step of a run, resolved once
- :mod:`orchestrator.instance`    FMU models (a file, loaded once) and instances (batched exchange)
- :mod:`orchestrator.algorithm`   Jacobi, delayed Jacobi (libcosim's) and Gauss-Seidel stepping
- :mod:`orchestrator.execution`   one run of a system: parameters, initialization, the time loop
- :mod:`orchestrator.observer`    observers of a run; the Recorder
- :mod:`orchestrator.sweep`       many runs in processes or on a Dask cluster, into a resumable store
- :mod:`orchestrator.compliance`  FMI compliance checks of any FMU
- :mod:`orchestrator.single`      simulate one FMU alone
- :mod:`orchestrator.results`     structured arrays and cross-check CSV files
- :mod:`orchestrator.crosscheck`  the cross-check pass criterion
- :mod:`orchestrator.messages`    what FMUs log, for one-line errors
- :mod:`orchestrator.values`      typed values from text
- :mod:`orchestrator.cli`         the engine's command line (``python -m orchestrator``), and the
                                  pieces an application extends it with

Nothing here imports the truck project: the engine runs anyone's FMUs.
"""


class OrchestratorError(Exception):
    """A problem with the user's input, reported as one line naming what is at fault."""


class RunFailed(OrchestratorError):
    """A run that started and then failed (an FMU call, a value, the disk), as one line; what was recorded
    until then is kept."""
