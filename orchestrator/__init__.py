"""orchestrator: a generic SSP/FMI 2.0 co-simulation master on fmpy, and the project's CLI.

- :mod:`orchestrator.ssp`         typed object model of SSD/SSV files: read, validate, write, pack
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
- :mod:`orchestrator.cli`         the ``orchestrator`` command: the one place that wires
                                  this generic master to the truck project

Everything but ``cli`` runs anyone's FMUs and imports neither the truck core nor the
FMU scripts.
"""


class OrchestratorError(Exception):
    """A problem with the user's input, reported as one line naming what is at fault."""
