"""``python -m orchestrator``: the engine's generic command line (:mod:`orchestrator.cli`)."""
from .cli import exit_with, main

exit_with(main(handle_signals=True))
