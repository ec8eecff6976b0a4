"""One instance of an FMI 2.0 or 3.0 co-simulation FMU, driven through fmpy, as the checks need it.

:class:`CheckedSlave` hides the differences between the versions that do not matter to the
checks (fmi2SetupExperiment against the arguments of fmi3EnterInitializationMode, a discarded
step that asks to terminate against fmi3DoStep's terminateSimulation, the names of the state
functions) and reads every output of every type, arrays flattened, so that two runs can be
compared value for value.
"""
from __future__ import annotations

import math

__all__ = ["CheckedSlave", "Terminated", "VALUE_TYPES", "same_rows", "check_step", "CHECK_STEP"]

CHECK_STEP = 0.01  # s: the step of the checks when the FMU's default experiment gives none


def check_step(md) -> float:
    """The communication step of the checks: the FMU's default experiment's, else :data:`CHECK_STEP`."""
    experiment = md.defaultExperiment
    step = experiment.stepSize if experiment is not None else None
    return float(step) if step else CHECK_STEP

# FMI type -> the fmpy accessor's suffix; Enumerations go through the integer calls
VALUE_TYPES = {
    "2": {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean", "String": "String"},
    "3": {"Float64": "Float64", "Float32": "Float32", "Int8": "Int8", "UInt8": "UInt8", "Int16": "Int16",
          "UInt16": "UInt16", "Int32": "Int32", "UInt32": "UInt32", "Int64": "Int64", "UInt64": "UInt64",
          "Enumeration": "Int64", "Boolean": "Boolean", "String": "String", "Binary": "Binary"},
}
_REAL_INPUTS = {"2": ("Real",), "3": ("Float64", "Float32")}


class Terminated(Exception):
    """The FMU asked to end the simulation at this step (FMI 2.0 4.2.3, FMI 3.0 4.2.1)."""


def _size(variable, md) -> int:
    """Number of values of a (possibly array) variable, from its dimensions' starts or structural parameters."""
    count = 1
    for d in getattr(variable, "dimensions", None) or []:
        if d.start is not None:
            count *= int(d.start)
        else:
            count *= int(md.modelVariables[[v.valueReference for v in md.modelVariables].index(d.valueReference)].start)
    return count


class CheckedSlave:
    """One co-simulation instance for the checks: instantiate, initialize, step, read, reset, state."""

    def __init__(self, md, unzip_dir: str, name: str, step: float, messages: list[str] | None = None):
        self.md = md
        self.version = md.fmiVersion[0]
        self.step = step
        self.k = 0
        experiment = md.defaultExperiment
        self.start_time = float(experiment.startTime) if experiment is not None and experiment.startTime else 0.0
        common = dict(guid=md.guid, unzipDirectory=unzip_dir, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        if self.version == "3":
            from fmpy.fmi3 import FMU3Slave
            self.fmu = FMU3Slave(**common)
        else:
            from fmpy.fmi2 import FMU2Slave
            self.fmu = FMU2Slave(**common)
        types = VALUE_TYPES[self.version]
        outputs = [v for v in md.modelVariables if v.causality == "output" and v.type in types]
        self.output_names = [v.name for v in outputs]
        self._reads = {}
        for v in outputs:
            self._reads.setdefault(types[v.type], []).append((v.valueReference, _size(v, md), v.name))
        # the name of each value :meth:`outputs` returns
        self.output_labels = [name if n == 1 else f"{name}[{i + 1}]" for refs in self._reads.values()
                              for _, n, name in refs for i in range(n)]
        self._real_inputs = [(v.valueReference, _size(v, md), v.type) for v in md.modelVariables
                             if v.causality == "input" and v.type in _REAL_INPUTS[self.version]]
        self.messages: list[str] = [] if messages is None else messages   # what it logs is appended
        self._variables = {v.name: v for v in md.modelVariables}
        self._states_held = 0   # FMU states gotten and not freed: one may be set again, so no step promises not to

    # -- life cycle --------------------------------------------------------------------
    def instantiate(self) -> None:
        if self.version == "3":
            self.fmu.instantiate(loggingOn=True, logMessage=self._log3)
        else:
            from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE, \
                fmi2CallbackFreeMemoryTYPE
            from fmpy import calloc, free

            callbacks = fmi2CallbackFunctions()
            callbacks.logger = fmi2CallbackLoggerTYPE(self._log2)
            callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self._callbacks = callbacks
            self.fmu.instantiate(callbacks=callbacks, loggingOn=True)

    def _log2(self, env, name, status, category, message):
        self.messages.append(message.decode("utf-8", "replace") if message else "")

    def _log3(self, env, status, category, message):
        self.messages.append(message.decode("utf-8", "replace") if message else "")

    def initialize(self) -> None:
        if self.version == "3":
            self.fmu.enterInitializationMode(startTime=self.start_time)
        else:
            self.fmu.setupExperiment(startTime=self.start_time)
            self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.k = 0

    def start(self) -> "CheckedSlave":
        self.instantiate()
        self.initialize()
        return self

    def time(self, k: int) -> float:
        return self.start_time + k * self.step

    def do_step(self, t: float, h: float) -> None:
        """One step of ``h`` from ``t``; :class:`Terminated`, with the time the FMU got to, when it asks
        to stop there (its outputs are those of that time)."""
        # noSetFMUStatePriorToCurrentPoint: true only while no state is held that could take the FMU back
        # before t (FMI 2.0 4.2.2, FMI 3.0 4.2.1); an FMU may drop its history on that promise
        no_set_prior = self._states_held == 0
        if self.version == "3":
            _, terminate, _, reached = self.fmu.doStep(t, h, no_set_prior)
            if terminate:
                raise Terminated(reached)
            return
        from fmpy.fmi1 import FMICallException

        try:
            self.fmu.doStep(t, h, no_set_prior)
        except FMICallException as e:
            if e.status == 2 and self._asks_to_terminate():
                try:
                    reached = self.fmu.getRealStatus(2)   # fmi2LastSuccessfulTime
                except Exception:
                    reached = t
                raise Terminated(reached) from None
            raise

    def _asks_to_terminate(self) -> bool:
        try:
            return self.fmu.getBooleanStatus(3)   # fmi2Terminated
        except Exception:
            return False

    def set_inputs(self) -> None:
        """Smooth, deterministic values for the real inputs at the current time."""
        t = self.time(self.k)
        for i, (vr, n, kind) in enumerate(self._real_inputs):
            getattr(self.fmu, f"set{kind}")([vr], [0.1 * math.sin(0.7 * t + i + j) for j in range(n)])

    def outputs(self) -> list:
        """Every output's values, arrays flattened, in a fixed order (Binary as bytes)."""
        values = []
        for suffix, refs in self._reads.items():
            getter = getattr(self.fmu, f"get{suffix}")
            vrs = [vr for vr, _, _ in refs]
            total = sum(n for _, n, _ in refs)
            values += list(getter(vrs, total)) if self.version == "3" else list(getter(vrs))
        return values

    def read(self, names: list[str]) -> dict:
        """The current values of variables by name: scalars, or lists for arrays (Binary as hex text)."""
        types = VALUE_TYPES[self.version]
        values = {}
        for name in names:
            v = self._variables[name]
            n = _size(v, self.md)
            getter = getattr(self.fmu, f"get{types[v.type]}")
            got = list(getter([v.valueReference], n)) if self.version == "3" else list(getter([v.valueReference]))
            if v.type == "Binary":
                got = [bytes(g).hex() for g in got]
            elif v.type == "String":
                got = [g.decode("utf-8", "replace") if isinstance(g, bytes) else str(g) for g in got]
            values[name] = got[0] if n == 1 and not getattr(v, "dimensions", None) else got
        return values

    def set_values(self, values: dict) -> None:
        """Set variables by name (inputs between steps)."""
        types = VALUE_TYPES[self.version]
        for name, value in values.items():
            v = self._variables[name]
            kind = types[v.type]
            if kind in ("Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64"):
                value = int(round(float(value)))
            elif kind == "Boolean":
                value = bool(value)
            elif kind == "Binary":
                value = bytes.fromhex(str(value))
            elif kind != "String":
                value = float(value)
            getattr(self.fmu, f"set{kind}")([v.valueReference], [value])

    def run(self, steps: int) -> tuple[list, float | None]:
        """Rows of :meth:`outputs` after each of ``steps`` steps (inputs set before each), and the
        time the FMU asked to terminate at, if it did."""
        rows = []
        for _ in range(steps):
            if self._real_inputs:
                self.set_inputs()
            t = self.time(self.k)
            try:
                self.do_step(t, self.time(self.k + 1) - t)
            except Terminated as stop:
                self.k += 1
                rows.append(self.outputs())
                return rows, stop.args[0]
            self.k += 1
            rows.append(self.outputs())
        return rows, None

    def reset(self) -> None:
        self.fmu.reset()

    def terminate(self) -> None:
        self.fmu.terminate()

    def free(self) -> None:
        self.fmu.freeInstance()

    # -- FMU state ---------------------------------------------------------------------
    def get_state(self):
        state = self.fmu.getFMUState() if self.version == "3" else self.fmu.getFMUstate()
        self._states_held += 1
        return state

    def set_state(self, state) -> None:
        (self.fmu.setFMUState if self.version == "3" else self.fmu.setFMUstate)(state)

    def free_state(self, state) -> None:
        (self.fmu.freeFMUState if self.version == "3" else self.fmu.freeFMUstate)(state)
        self._states_held -= 1

    def serialize(self, state) -> bytes:
        return (self.fmu.serializeFMUState if self.version == "3" else self.fmu.serializeFMUstate)(state)

    def deserialize(self, blob: bytes):
        state = (self.fmu.deserializeFMUState if self.version == "3" else self.fmu.deSerializeFMUstate)(blob)
        self._states_held += 1
        return state


def same_rows(a: list, b: list) -> bool:
    """Two runs' rows equal value for value (NaN equal to NaN)."""
    if len(a) != len(b):
        return False
    for row_a, row_b in zip(a, b):
        if len(row_a) != len(row_b):
            return False
        for x, y in zip(row_a, row_b):
            if x != y and not (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y)):
                return False
    return True
