"""The checks that run the FMU, in a child process (``python -m orchestrator.compliance.runtime``).

Each check reports findings as JSON lines on stdout, after a line naming the check it is in,
so that the parent (:func:`orchestrator.compliance.check_fmu`) knows where an FMU that
crashes the process did so, and can start another child for the checks after it.

:data:`CHECKS` run in order; each is a function of a :class:`Context` and catches what its
own FMI calls raise, so that one failing check does not stop the others. :data:`PROBES` call
functions in a state where the standard does not allow them (undefined behaviour); each runs
alone in a child of its own, only when asked (``--strict``).
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import traceback
from dataclasses import asdict
from pathlib import Path

from ..instance import left_by_python
from .findings import Finding, cite, error, info, warning
from .slaves import CheckedSlave, Terminated, same_rows

__all__ = ["CHECKS", "PROBES", "MARK", "API_STEPS"]

MARK = "@@compliance "   # prefix of the lines the parent reads
API_STEPS = 50           # communication steps of the runs the API checks compare


def _emit(item: dict) -> None:
    print(MARK + json.dumps(item), flush=True)


class Context:
    """What the checks share: the FMU, its description, where it is unpacked, the step, the
    reference, and the first run (the baseline the later checks compare with)."""

    def __init__(self, path: Path, md, unzip_dir: str, step: float, reference: dict | None):
        self.path, self.md, self.unzip_dir, self.step, self.reference = path, md, unzip_dir, step, reference
        self.version = md.fmiVersion
        self.cs = md.coSimulation
        self.baseline: list | None = None
        self.stopped_at: float | None = None
        self.instances = 0
        self.messages: list[str] = []   # what every instance of the checks logged, in order
        self.check_began = 0            # where in it the check under way began

    def slave(self) -> CheckedSlave:
        self.instances += 1
        return CheckedSlave(self.md, self.unzip_dir, f"check{self.instances}", self.step, self.messages)

    def report(self, finding: Finding) -> None:
        _emit({"finding": asdict(finding)})

    def call_failed(self, what: str, e: Exception, topic: str = "status") -> None:
        """An error for a call that failed, with the last message the FMU logged in this check, if any."""
        logged = f"; the FMU logged: {self.messages[-1]}" if len(self.messages) > self.check_began else ""
        cause = left_by_python(e)
        said = str(e).rstrip('.') if cause is None else \
            f"in the FMU's Python code ({type(cause).__name__}: {cause})"
        self.report(error(f"{what}: {said}{logged}", cite(topic, self.version)))

    def difference(self, rows, stopped_at) -> str | None:
        """How a run differs from the baseline (None: it does not)."""
        return difference(self.baseline, self.stopped_at, rows, stopped_at, self.step)

    def function(self, name: str) -> str:
        return f"fmi{self.version[0]}{name}"


def difference(rows_a, stop_a, rows_b, stop_b, step: float) -> str | None:
    """Where two runs (rows of outputs after each step, the time each stopped at) part, or None."""
    if same_rows(rows_a, rows_b) and stop_a == stop_b:
        return None
    for k, (a, b) in enumerate(zip(rows_a, rows_b)):
        if not same_rows([a], [b]):
            return f"the outputs first differ after step {k + 1} (t = {(k + 1) * step:g} s from the start)"
    end_a = f"t = {stop_a:g} s (asked to terminate)" if stop_a is not None else f"{len(rows_a)} steps"
    end_b = f"t = {stop_b:g} s (asked to terminate)" if stop_b is not None else f"{len(rows_b)} steps"
    return f"the first run went on to {end_a}, this one to {end_b}"


# -- the checks ---------------------------------------------------------------------------

def life_cycle(c: Context) -> None:
    """Instantiate, initialize, step, terminate and free: the baseline run."""
    slave = c.slave()
    try:
        slave.instantiate()
    except Exception as e:
        c.call_failed("instantiation failed", e, "instantiate")
        return
    try:
        slave.initialize()
    except Exception as e:
        c.call_failed("initialization failed", e, "initialize")
        _abandon(slave, e)
        return
    try:
        rows, stopped_at = slave.run(API_STEPS)
    except Exception as e:
        c.call_failed(f"stepping failed at t = {slave.time(slave.k):g} s", e, "do step")
        _abandon(slave, e)
        return
    if stopped_at is not None:
        c.report(info(f"the FMU asked to terminate at t = {stopped_at:g} s; the runs compared end there",
                      cite("terminate request", c.version)))
    for j, label in enumerate(slave.output_labels):   # the first output that is not a finite number, if any
        bad = next((k for k, row in enumerate(rows) if isinstance(row[j], float) and not math.isfinite(row[j])), None)
        if bad is not None:
            c.report(warning(f"output '{label}' became {rows[bad][j]} at t = {slave.time(bad + 1):g} s: importers "
                             f"stop at it"))
            break
    try:
        slave.terminate()
    except Exception as e:
        c.call_failed("terminating the instance failed", e, "initialize")
        _abandon(slave, e)
        return
    slave.free()
    c.baseline, c.stopped_at = rows, stopped_at


def _fresh_run(c: Context, slave: CheckedSlave | None = None):
    slave = slave or c.slave().start()
    rows, stopped_at = slave.run(API_STEPS)
    return slave, rows, stopped_at


def _against_the_first_run(c: Context, slaves, rows, stopped_at, finding) -> None:
    """Report ``finding(how it differs)`` when a run differs from the first one; then end the instances."""
    differs = c.difference(rows, stopped_at)
    if differs:
        c.report(finding(differs))
    for slave in slaves:
        slave.terminate()
        slave.free()


def rerun(c: Context) -> None:
    slave, rows, stopped_at = _fresh_run(c)
    _against_the_first_run(c, [slave], rows, stopped_at, lambda differs: warning(
        f"a second run in a fresh instance differs from the first ({differs}): the FMU is not deterministic"))


def reset(c: Context) -> None:
    slave, _, _ = _fresh_run(c)
    slave.terminate()
    slave.reset()
    slave.initialize()
    rows, stopped_at = slave.run(API_STEPS)
    _against_the_first_run(c, [slave], rows, stopped_at, lambda differs: error(
        f"after {c.function('Reset')} the run differs from the first ({differs}): reset does not return the "
        f"instance to the state right after instantiation", cite("reset", c.version)))


def two_instances(c: Context) -> None:
    if c.cs.canBeInstantiatedOnlyOncePerProcess:
        c.report(info("canBeInstantiatedOnlyOncePerProcess: two instances in one process are not checked",
                      cite("capabilities", c.version)))
        return
    ahead = c.slave().start()
    ahead.run(17)   # one instance ahead; a fresh second one must not notice
    slave, rows, stopped_at = _fresh_run(c)
    _against_the_first_run(c, [ahead, slave], rows, stopped_at, lambda differs: error(
        f"two instances in one process do not keep separate state ({differs}), and the FMU does not claim "
        f"canBeInstantiatedOnlyOncePerProcess", cite("capabilities", c.version)))


def fmu_state(c: Context) -> None:
    if not c.cs.canGetAndSetFMUstate:
        c.report(info("no canGetAndSetFMUstate: FMU state is not checked", cite("capabilities", c.version)))
        return
    slave = c.slave().start()
    slave.run(20)
    state, k = slave.get_state(), slave.k
    ahead, stopped_ahead = slave.run(30)
    slave.set_state(state)
    slave.k = k
    try:
        again, stopped_again = slave.run(30)
    except Exception as e:
        c.call_failed("after setting a state got earlier, the run fails", e, "state")
        _abandon(slave, e)
        return
    differs = difference(ahead, stopped_ahead, again, stopped_again, c.step)
    if differs:
        c.report(error(f"after setting a state got earlier, the run does not continue as it did from there "
                       f"({differs})", cite("state", c.version)))
    slave.free_state(state)
    slave.terminate()
    slave.free()


def serialized_state(c: Context) -> None:
    if not (c.cs.canGetAndSetFMUstate and c.cs.canSerializeFMUstate):
        c.report(info("no canSerializeFMUstate: serialized FMU state is not checked", cite("capabilities", c.version)))
        return
    slave = c.slave().start()
    slave.run(20)
    state, k = slave.get_state(), slave.k
    ahead, stopped_ahead = slave.run(30)
    blob = slave.serialize(state)
    slave.free_state(state)
    if c.cs.canBeInstantiatedOnlyOncePerProcess:   # into the same instance, reset, instead of a second one
        where = "the same instance after reset"
        slave.terminate()
        slave.reset()
        other = slave
        other.initialize()
    else:
        where = "a fresh instance"
        other = c.slave().start()
    restored = other.deserialize(blob)
    other.set_state(restored)
    other.k = k
    try:
        again, stopped_again = other.run(30)
    except Exception as e:
        c.call_failed(f"after restoring a serialized state into {where}, the run fails", e, "state")
        _abandon(other, e)
        return
    differs = difference(ahead, stopped_ahead, again, stopped_again, c.step)
    if differs:
        c.report(error(f"a serialized state restored into {where} does not continue as the original did "
                       f"({differs})", cite("state", c.version)))
    other.free_state(restored)
    for s in {id(slave): slave, id(other): other}.values():
        s.terminate()
        s.free()


def variable_step(c: Context) -> None:
    if not c.cs.canHandleVariableCommunicationStepSize:
        c.report(info("no canHandleVariableCommunicationStepSize: the FMU is only stepped at a constant step",
                      cite("capabilities", c.version)))
        return
    slave = c.slave().start()
    t = slave.start_time
    for h in [c.step * f for f in (0.5, 1.0, 0.25, 1.5, 0.75) * 4]:
        try:
            slave.do_step(t, h)
        except Terminated:
            break
        except Exception as e:
            c.call_failed(f"a step of {h:g} s at t = {t:g} s, after steps of other sizes, failed, though the FMU "
                          f"claims canHandleVariableCommunicationStepSize", e, "capabilities")
            _abandon(slave, e)
            return
        t += h
    slave.terminate()
    slave.free()


def _abandon(slave: CheckedSlave, failure: Exception) -> None:
    """Free an instance whose call failed, as the standard allows after fmi2Error: without terminating it (and
    after fmi2Fatal, not at all)."""
    if getattr(failure, "status", None) != 4:
        slave.free()


def reload(c: Context) -> None:
    slave, _, _ = _fresh_run(c)
    slave.terminate()
    slave.free()
    slave, rows, stopped_at = _fresh_run(c)
    _against_the_first_run(c, [slave], rows, stopped_at, lambda differs: warning(
        f"after an instance was freed and the FMU loaded again, the run differs from the first ({differs})"))


def reference(c: Context) -> None:
    from .references import compare_with_reference

    if c.reference is None:
        return
    for finding in compare_with_reference(c.path, c.md, c.reference, c.unzip_dir, c.slave):
        c.report(finding)


CHECKS = [("life cycle", life_cycle, False), ("rerun", rerun, True), ("reset", reset, True),
          ("two instances", two_instances, True), ("FMU state", fmu_state, False),
          ("serialized FMU state", serialized_state, False), ("variable step size", variable_step, False),
          ("load, free and load again", reload, True), ("reference result", reference, False)]
"""(name, check, whether it compares with the baseline run)."""


# -- calls in a wrong state (undefined behaviour), each in its own process --------------------

def _probe(c: Context, prepare, call: str, act) -> None:
    slave = c.slave()
    try:
        slave.instantiate()
        prepare(slave)
    except Exception:
        return   # the way there fails: the other checks say why
    try:
        act(slave)
    except Exception:
        return   # an error status: what a robust FMU answers
    c.report(warning(f"{call} returned OK: the standard does not allow the call in that state, and an error status "
                     f"would tell the importer so", cite("state machine", c.version)))


def _step_now(slave: CheckedSlave) -> None:
    slave.do_step(slave.start_time, slave.step)


def _function(c: Context, name: str) -> str:
    return f"fmi{c.version[0]}{name}"


PROBES = {
    "doStep before initialization": lambda c: _probe(
        c, lambda s: None, f"{_function(c, 'DoStep')} before initialization", _step_now),
    "exit initialization before entering it": lambda c: _probe(
        c, lambda s: None, f"{_function(c, 'ExitInitializationMode')} before {_function(c, 'EnterInitializationMode')}",
        lambda s: s.fmu.exitInitializationMode()),
    "doStep after terminate": lambda c: _probe(
        c, lambda s: (s.initialize(), s.terminate()), f"{_function(c, 'DoStep')} after {_function(c, 'Terminate')}",
        _step_now),
}


def main(argv=None) -> int:
    import fmpy

    from .slaves import check_step

    parser = argparse.ArgumentParser()
    parser.add_argument("fmu")
    parser.add_argument("--after", help="start with the check after this one (a child before crashed in it)")
    parser.add_argument("--reference", help="JSON of the reference to compare with")
    parser.add_argument("--probe", choices=list(PROBES))
    args = parser.parse_args(argv)
    path = Path(args.fmu)
    md = fmpy.read_model_description(str(path), validate=False)
    unzip_dir = fmpy.extract(str(path))
    context = Context(path, md, unzip_dir, check_step(md), json.loads(args.reference) if args.reference else None)
    try:
        try:
            CheckedSlave(md, unzip_dir, "exports", context.step)   # fmpy binds every function of the API here
        except AttributeError as e:
            missing = str(e).rsplit(": ", 1)[-1]
            context.report(error(f"the binary does not export {missing}, which every co-simulation FMU of FMI "
                                 f"{context.version} provides", cite("exports", context.version)))
            _emit({"done": True})
            return 0
        if args.probe:
            _emit({"step": args.probe})
            PROBES[args.probe](context)
            _emit({"done": True})
            return 0
        names = [name for name, _, _ in CHECKS]
        first = names.index(args.after) + 1 if args.after else 0
        if first > 0 and any(compares for _, _, compares in CHECKS[first:]):
            _emit({"step": "life cycle (again, for the baseline)"})
            quiet = context.report
            context.report = lambda finding: None
            life_cycle(context)
            context.report = quiet
        for name, check, compares in CHECKS[first:]:
            _emit({"step": name})
            if compares and context.baseline is None:
                context.report(info(f"{name}: not checked, the first run did not complete"))
                continue
            context.check_began = len(context.messages)
            try:
                check(context)
            except Exception as e:   # an FMI call failing where the sequence is legal
                context.call_failed(f"{name}: an FMI call failed", e)
        _emit({"done": True})
        return 0
    except Exception:
        _emit({"finding": asdict(error(f"the checker failed: {traceback.format_exc(limit=1).strip().splitlines()[-1]}"))})
        _emit({"done": True})
        return 0
    finally:
        shutil.rmtree(unzip_dir, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
