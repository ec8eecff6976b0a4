"""Metrics functions for sweep tests: one that counts, one with a bug, and two that make the worker running them
die, as a killed or out-of-memory worker would (imported by the workers, so they live in a module on the tests'
path)."""
import os

MARKER = "SWEEP_FAULT_MARKER"


def samples(result):
    return {"samples": float(len(result))}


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
