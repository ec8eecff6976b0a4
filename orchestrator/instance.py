"""FMU models and instances: an FMU file loaded once, and its instantiated slaves.

:class:`FmuModel` unpacks an FMU and reads its model description once, however many
instances use it. :class:`FmuInstance` is one instantiated co-simulation slave. Its
values go in and out through value-reference and value arrays prepared once
(:meth:`FmuInstance.prepare`), one raw fmi2Get/Set call per variable type per
exchange, with no per-step allocation for numbers (Reals, Integers, Booleans,
enumerations; Strings go through a list). Every failing FMI call raises
:class:`SlaveError` naming the instance, the call, the time and what the FMU logged;
a step the FMU discards because it wants to stop (fmi2Discard with
fmi2Terminated = true, FMI 2.0 4.2.3) raises :class:`SlaveTerminated` instead, which
ends a run normally.
"""
from __future__ import annotations

import shutil
import zipfile
from ctypes import POINTER, byref, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path

import fmpy
import numpy as np
from fmpy import calloc, free
from fmpy.fmi2 import FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, \
    fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

from . import OrchestratorError, RunFailed
from .messages import STATUS_NAMES, MessageLog

__all__ = ["FmuModel", "FmuInstance", "SlaveError", "SlaveTerminated", "finite_problem"]

# FMI 2.0 type -> (ctypes element, numpy buffer type, the fmi2Get/Set suffix)
_CTYPES = {"Real": (c_double, np.float64, "Real"), "Integer": (c_int, np.int32, "Integer"),
           "Enumeration": (c_int, np.int32, "Integer"), "Boolean": (c_int, np.int32, "Boolean")}
_FMI2_TERMINATED = 3  # fmi2StatusKind: fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated


class SlaveError(RunFailed):
    """An FMU call failed, or an output is not finite."""

    def __init__(self, message: str, fatal: bool = False):
        super().__init__(message)
        self.fatal = fatal


class SlaveTerminated(OrchestratorError):
    """An FMU discarded a step and asked to terminate: the run ends there, normally."""

    def __init__(self, instance: str, time: float):
        super().__init__(f"{instance} asked to terminate at t = {time:g} s (fmi2Discard, fmi2Terminated)")
        self.instance = instance
        self.time = time


class FmuModel:
    """One FMU file: unpacked once, with its model description.

    Raises
    ------
    OrchestratorError
        When the file is missing, not an FMU, or not an FMI 2.0 co-simulation FMU.
    """

    def __init__(self, path: str | Path, shown: str | None = None):
        self.path = Path(path)
        self.shown = shown or str(path)   # the file as the user knows it (``archive.ssp:resources/x.fmu``)
        if not self.path.is_file():
            raise OrchestratorError(f"{self.shown}: FMU not found")
        try:  # what fmpy's validation finds (an undefined unit, ...) is for `check`; a run needs a readable FMU
            self.description = fmpy.read_model_description(str(self.path), validate=False)
        except Exception as e:  # fmpy raises plain exceptions for broken archives
            raise OrchestratorError(f"{self.shown}: not a readable FMU ({e})") from None
        if self.description.fmiVersion != "2.0" or self.description.coSimulation is None:
            kind = "a model-exchange" if self.description.coSimulation is None else f"an FMI {self.description.fmiVersion}"
            raise OrchestratorError(f"{self.shown}: {kind} FMU; only FMI 2.0 co-simulation FMUs are supported")
        self._check_binary()
        self.variables = {v.name: v for v in self.description.modelVariables}
        self._unzip_dir: str | None = None
        # outputs -> the inputs they depend on at once (None: on every input)
        self.dependencies: dict[str, set[str] | None] = {}
        inputs = {v.name for v in self.description.modelVariables if v.causality == "input"}
        for unknown in self.description.outputs:
            deps = unknown.dependencies
            self.dependencies[unknown.variable.name] = None if deps is None else {d.name for d in deps} & inputs

    def depends_on(self, input_name: str) -> bool:
        """Whether some output reacts at once to this input."""
        return any(d is None or input_name in d for d in self.dependencies.values())

    def _check_binary(self) -> None:
        """The FMU must carry a binary for this platform (before anything is unpacked or loaded)."""
        platform = fmpy.platform
        identifier = self.description.coSimulation.modelIdentifier
        extension = fmpy.sharedLibraryExtension
        try:
            with zipfile.ZipFile(self.path) as z:
                names = z.namelist()
        except (OSError, zipfile.BadZipFile) as e:
            raise OrchestratorError(f"{self.shown}: not a readable FMU ({e})") from None
        if f"binaries/{platform}/{identifier}{extension}" not in names:
            platforms = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
            raise OrchestratorError(f"{self.shown}: no binary for {platform} (binaries/{platform}/{identifier}{extension}); "
                                    f"it has {', '.join(platforms) or 'no binaries'}")
        tool = self.description.generationTool or ""
        if tool.startswith("PythonFMU") and not any(n.startswith("resources/") and n.endswith(".py") for n in names):
            # pythonfmu's binary loads its script from there, and crashes the process (SIGSEGV) when it is not
            raise OrchestratorError(f"{self.shown}: a pythonfmu FMU without its Python script in resources/")

    @property
    def unzip_dir(self) -> str:
        """The FMU unpacked into a temporary folder (on first use: describing a system needs none)."""
        if self._unzip_dir is None:
            self._unzip_dir = fmpy.extract(str(self.path))
        return self._unzip_dir

    def close(self) -> None:
        if self._unzip_dir is not None:
            shutil.rmtree(self._unzip_dir, ignore_errors=True)
            self._unzip_dir = None


class FmuInstance:
    """One instantiated co-simulation slave of an :class:`FmuModel`."""

    def __init__(self, name: str, model: FmuModel):
        self.name = name
        self.model = model
        self.log = MessageLog()
        md = model.description
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=model.unzip_dir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self._callbacks = fmi2CallbackFunctions()  # kept alive as long as the instance
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self.log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.state = "created"
        try:
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception:
            raise SlaveError(f"{name}: fmi2Instantiate failed ({self.log.last_problem() or 'no message'})") from None
        self.state = "instantiated"
        self.time = None
        self.input_names: list[str] = []
        self.output_names: list[str] = []
        self.in_values = np.zeros(0)
        self.out_values = np.zeros(0)
        self.in_texts: list[str] = []
        self.out_texts: list[str] = []
        self.text_input_names: list[str] = []
        self.text_output_names: list[str] = []
        dll = self.fmu.dll
        self._component = self.fmu.component
        self._do_step = dll.fmi2DoStep
        self._do_step.argtypes = [c_void_p, c_double, c_double, c_int]
        self._do_step.restype = c_int
        self._in_groups: list = []
        self._out_groups: list = []
        self._text_in = self._text_out = None

    # -- checks --------------------------------------------------------------------
    def _check(self, status: int, call: str) -> None:
        if status == 2 and call == "fmi2DoStep" and self._asks_to_terminate():
            raise SlaveTerminated(self.name, self.time)
        if status > 1:  # discard, error, fatal
            when = f" at t = {self.time:g} s" if self.time is not None else ""
            reason = self.log.last_problem() or "no message"
            fatal = status == 4
            if fatal:
                self.state = "fatal"
            raise SlaveError(f"{self.name}: {call} returned {STATUS_NAMES.get(status, status)}{when} ({reason})", fatal)

    def _asks_to_terminate(self) -> bool:
        try:
            return self.fmu.getBooleanStatus(_FMI2_TERMINATED)
        except Exception:  # an FMU that cannot answer has not asked
            return False

    def _call(self, call: str, *args):
        """A lifecycle call through fmpy's wrapper, with our error message."""
        try:
            getattr(self.fmu, call)(*args)
        except fmpy.fmi1.FMICallException as e:
            self._check(e.status, e.function)

    # -- values ----------------------------------------------------------------------
    def _group(self, names: list[str], values: np.ndarray, setter: bool) -> list:
        """One raw fmi2Get/Set call per variable type over ``names`` (ordered by type, so each type
        is one slice of ``values``): Reals straight from and into ``values``, the others through a
        buffer of their C type."""
        groups = []
        first = 0
        for suffix in ("Real", "Integer", "Boolean"):
            picked = [n for n in names if _CTYPES[self.model.variables[n].type][2] == suffix]
            if not picked:
                continue
            ctype, dtype, _ = _CTYPES[suffix]
            last = first + len(picked)
            vrs = (c_uint * len(picked))(*(self.model.variables[n].valueReference for n in picked))
            buffer = values[first:last] if suffix == "Real" else np.zeros(len(picked), dtype=dtype)
            function = getattr(self.fmu.dll, f"fmi2{'Set' if setter else 'Get'}{suffix}")
            function.argtypes = [c_void_p, POINTER(c_uint), c_size_t, POINTER(ctype)]
            function.restype = c_int
            groups.append((function, vrs, len(picked), buffer, buffer.ctypes.data_as(POINTER(ctype)),
                           None if suffix == "Real" else values[first:last], f"fmi2{'Set' if setter else 'Get'}{suffix}"))
            first = last
        return groups

    def _text_group(self, names: list[str], setter: bool):
        if not names:
            return None
        vrs = (c_uint * len(names))(*(self.model.variables[n].valueReference for n in names))
        values = (c_char_p * len(names))()
        function = getattr(self.fmu.dll, f"fmi2{'Set' if setter else 'Get'}String")
        function.argtypes = [c_void_p, POINTER(c_uint), c_size_t, POINTER(c_char_p)]
        function.restype = c_int
        return function, vrs, len(names), values, f"fmi2{'Set' if setter else 'Get'}String"

    def prepare(self, input_names: list[str], output_names: list[str]) -> None:
        """Fix the variables exchanged every step: connected inputs, and outputs read.

        Numbers (Real, Integer, Boolean, enumerations) take the slots of ``in_values`` and
        ``out_values`` in the order of :attr:`input_names` and :attr:`output_names`: the
        names given, Reals first, then Integers and enumerations, then Booleans; Strings
        take those of ``in_texts`` and ``out_texts``.
        """
        def split(names):
            numbers = [n for n in names if self.model.variables[n].type in _CTYPES]
            texts = [n for n in names if self.model.variables[n].type == "String"]
            other = [n for n in names if n not in numbers and n not in texts]
            if other:
                v = self.model.variables[other[0]]
                raise OrchestratorError(f"{self.name}.{v.name}: {v.type} values cannot be exchanged")
            order = ("Real", "Integer", "Boolean")
            return sorted(numbers, key=lambda n: order.index(_CTYPES[self.model.variables[n].type][2])), texts

        self.input_names, self.text_input_names = split(input_names)
        self.output_names, self.text_output_names = split(output_names)
        self.in_texts = [""] * len(self.text_input_names)
        self.out_texts = [""] * len(self.text_output_names)
        self.attach_values(np.zeros(len(self.input_names)), np.zeros(len(self.output_names)))
        self._text_in = self._text_group(self.text_input_names, setter=True)
        self._text_out = self._text_group(self.text_output_names, setter=False)

    def attach_values(self, in_values: np.ndarray, out_values: np.ndarray) -> None:
        """Keep the numbers in these arrays from now on (views of an execution's store), with their
        current values."""
        in_values[:] = self.in_values if len(self.in_values) == len(in_values) else 0.0
        out_values[:] = self.out_values if len(self.out_values) == len(out_values) else 0.0
        self.in_values, self.out_values = in_values, out_values
        self._in_groups = self._group(self.input_names, in_values, setter=True)
        self._out_groups = self._group(self.output_names, out_values, setter=False)

    def set_inputs(self) -> None:
        component = self._component
        for function, vrs, n, buffer, pointer, converted, call in self._in_groups:
            if converted is not None:
                buffer[:] = converted
            status = function(component, vrs, n, pointer)
            if status > 1:
                self._check(status, call)
        if self._text_in is not None:
            function, vrs, n, values, call = self._text_in
            for i, text in enumerate(self.in_texts):
                values[i] = text.encode("utf-8")
            self._check(function(component, vrs, n, values), call)

    def get_outputs(self) -> None:
        component = self._component
        for function, vrs, n, buffer, pointer, converted, call in self._out_groups:
            status = function(component, vrs, n, pointer)
            if status > 1:
                self._check(status, call)
            if converted is not None:
                converted[:] = buffer
        if self._text_out is not None:
            function, vrs, n, values, call = self._text_out
            self._check(function(component, vrs, n, values), call)
            self.out_texts[:] = [(v or b"").decode("utf-8", "replace") for v in values]

    def set_start_values(self, values: dict[str, object]) -> None:
        """Set parameters and start values (typed), before initialization."""
        for name, value in values.items():
            v = self.model.variables[name]
            setter = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Enumeration": self.fmu.setInteger,
                      "Boolean": self.fmu.setBoolean, "String": self.fmu.setString}[v.type]
            try:
                setter([v.valueReference], [value])
            except fmpy.fmi1.FMICallException as e:
                self._check(e.status, f"{e.function}({name})")

    # -- lifecycle -------------------------------------------------------------------
    def setup(self, start_time: float, stop_time: float) -> None:
        self._call("setupExperiment", None, start_time, stop_time)
        self.time = start_time

    def enter_initialization(self) -> None:
        self._call("enterInitializationMode")
        self.state = "initializing"

    def exit_initialization(self) -> None:
        self._call("exitInitializationMode")
        self.state = "stepping"

    def do_step(self, t: float, h: float) -> None:
        self.time = t
        status = self._do_step(self._component, t, h, 1)
        if status > 1:
            self._check(status, "fmi2DoStep")

    def reset(self) -> None:
        """fmi2Reset: back to the instantiated state, for another run."""
        self._call("reset")
        self.state = "instantiated"
        self.time = None

    def free(self) -> None:
        """Terminate and free; never raises.

        After fmi2Fatal nothing may be called (FMI 2.0, 2.1.3): the instance is left
        as it is. (pythonfmu has then already destroyed its Python object; freeing it
        again corrupts the interpreter.)
        """
        if self.state in ("created", "freed", "fatal"):
            return
        try:
            if self.state in ("initializing", "stepping"):
                self.fmu.terminate()
        except Exception:
            pass
        try:
            self.fmu.freeInstance()
        except Exception:
            pass
        self.state = "freed"


def finite_problem(instance: FmuInstance, t: float) -> str | None:
    """A message when an output read from ``instance`` is NaN or infinite, else None."""
    bad = ~np.isfinite(instance.out_values)
    if not bad.any():
        return None
    name = instance.output_names[int(np.argmax(bad))]
    return f"{instance.name}.{name} became {instance.out_values[bad][0]} at t = {t:g} s"

