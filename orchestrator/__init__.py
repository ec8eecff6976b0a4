"""orchestrator: a generic FMI 2.0 co-simulation master on fmpy, and the project's CLI.

- :mod:`orchestrator.single`      simulate one FMU alone (any FMU)
- :mod:`orchestrator.results`     structured arrays and cross-check CSV files
- :mod:`orchestrator.crosscheck`  the cross-check pass criterion
- :mod:`orchestrator.cli`         the ``orchestrator`` command: the one place that wires
                                  this generic master to the truck project

Everything but ``cli`` runs anyone's FMUs and imports neither the truck core nor the
FMU scripts.
"""


class OrchestratorError(Exception):
    """A problem with the user's input, reported as one line naming what is at fault."""
