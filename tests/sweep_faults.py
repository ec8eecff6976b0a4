"""Metrics functions for sweep tests: one that counts, some that say what they were given (of those they name or of
all), one with a bug, and two that make the worker running them die, as a killed or out-of-memory worker would
(imported by the workers, so they live in a module on the tests' path)."""
import os

from orchestrator.sweep import _worker_main   # the real one, also in a forked worker where a test put these in its place

MARKER = "SWEEP_FAULT_MARKER"


def samples(result):
    return {"samples": float(len(result))}


def columns(result):
    """The columns of the result the run recorded."""
    return {"columns": ",".join(result.dtype.names)}


def columns_of_twice(result):
    return columns(result)


columns_of_twice.variables = ("C.twice",)   # what the sweep records for it (besides the statistics' variables)


def reads_nothing(result):
    return {}


reads_nothing.variables = ["C.nothing"]


def names_as_text(result):
    return {}


names_as_text.variables = "C.y"


def broken(result):
    return {"per_sample": 1 / 0}


def die_once(result):
    """The first call in a sweep kills its worker (a marker file says it happened); later calls report.

    The marker is created exclusively: two workers that reach here at once must not both see it missing."""
    try:
        os.close(os.open(os.environ[MARKER], os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return samples(result)
    os._exit(9)


def always_die(result):
    os._exit(9)


STARTS = "SWEEP_FAULT_STARTS"   # a folder: one file per worker started, named by its number


def _start_number() -> int:
    """This worker's number in the order the workers started (1, 2, ...), from files created exclusively."""
    number = 1
    while True:
        try:
            os.close(os.open(os.path.join(os.environ[STARTS], str(number)), os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            return number
        except FileExistsError:
            number += 1


def exit_before_start(connection, spec, inherited):
    """In place of a sweep's worker: exits before it says it started, as one whose import of the main script
    fails does."""
    _start_number()
    os._exit(1)


def start_every_third(connection, spec, inherited):
    """In place of a sweep's worker: workers 1, 2, 4, 5, ... exit before they start; 3, 6, ... run as usual."""
    if _start_number() % 3:
        os._exit(1)
    _worker_main(connection, spec, inherited)
