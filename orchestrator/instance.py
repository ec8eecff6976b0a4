"""FMU models and instances: an FMU file loaded once, and its instantiated slaves.

:class:`FmuModel` unpacks an FMU (FMI 2.0 or 3.0, co-simulation) and reads its model
description once, however many instances use it. :class:`FmuInstance` (FMI 2.0) and
:class:`Fmu3Instance` (FMI 3.0) are instantiated co-simulation slaves. Their values go in
and out through value-reference and value arrays prepared once (:meth:`FmuInstance.prepare`),
one raw Get/Set call per variable type per exchange, with no per-step allocation for numbers
(of every FMI type, as doubles; Strings go through a list). Every failing FMI call raises
:class:`SlaveError` naming the instance, the call, the time and what the FMU logged; a step
after which the FMU wants to stop (fmi2Discard with fmi2Terminated = true, FMI 2.0 4.2.3;
terminateSimulation, FMI 3.0 4.2.1) raises :class:`SlaveTerminated` instead, which ends a
run normally.
"""
from __future__ import annotations

import shutil
import zipfile
from ctypes import (POINTER, PyDLL, byref, c_bool, c_char_p, c_double, c_float, c_int, c_int8, c_int16, c_int32,
                    c_int64, c_size_t, c_uint, c_uint8, c_uint16, c_uint32, c_uint64, c_void_p)
from pathlib import Path

import fmpy
import numpy as np
from fmpy import calloc, free
from fmpy.fmi2 import FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, \
    fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

from . import OrchestratorError, RunFailed
from .messages import STATUS_NAMES, MessageLog
from .values import EXACT_INTEGER

__all__ = ["FmuModel", "FmuInstance", "Fmu3Instance", "SlaveError", "SlaveTerminated", "finite_problem",
           "left_by_python", "python_failure"]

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
    """An FMU asked to end the simulation at a step: the run ends there, normally."""

    def __init__(self, instance: str, time: float, how: str = "fmi2Discard, fmi2Terminated"):
        super().__init__(f"{instance} asked to terminate at t = {time:g} s ({how})")
        self.instance = instance
        self.time = time


def left_by_python(error: BaseException) -> BaseException | None:
    """The exception an FMU's own Python code left set in an FMI call, when ``error`` is what ctypes raised for it.

    A pythonfmu FMU runs in this interpreter, and its C++ reads the values its Python code hands over
    (PyFloat_AsDouble, PyLong_AsLong) without looking for an error: given one that is no number, it
    returns with a Python exception set. ctypes raises that exception itself after a call that keeps the
    GIL (PyDLL), and a SystemError caused by it after one that lets it go (CDLL, as fmpy calls). None when
    ``error`` is not the latter (the caller knows whether it came out of an FMI call)."""
    if isinstance(error, SystemError) and error.__cause__ is not None and \
            "returned a result with an exception set" in str(error):
        return error.__cause__
    return None


def python_failure(call: str, time: float | None, cause: BaseException) -> str:
    """What to say of ``cause``, left set by the FMU's Python code in ``call`` (at ``time``, if known)."""
    when = f" at t = {time:g} s" if time is not None else ""
    return f"{call}{when} failed in the FMU's Python code ({type(cause).__name__}: {cause})"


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
        md = self.description
        version = md.fmiVersion
        if not version.startswith(("2.", "3.")) or md.coSimulation is None:
            interfaces = [name for name, interface in (("model-exchange", md.modelExchange),
                                                       ("scheduled-execution", getattr(md, "scheduledExecution", None)))
                          if interface is not None]
            kind = (f"an FMI {version}" if md.coSimulation is not None else
                    f"a {' and '.join(interfaces)}" if interfaces else "an interface-less")
            raise OrchestratorError(f"{self.shown}: {kind} FMU; only FMI 2.0 and 3.0 co-simulation FMUs are supported")
        self.version = version[0]   # "2" or "3"
        self._check_binary()
        self.variables = {v.name: v for v in self.description.modelVariables}
        self._unzip_dir: str | None = None
        # outputs -> the inputs they depend on at once (None: on every input)
        self.dependencies: dict[str, set[str] | None] = {}
        inputs = {v.name for v in self.description.modelVariables if v.causality == "input"}
        for unknown in self.description.outputs:
            deps = unknown.dependencies
            self.dependencies[unknown.variable.name] = None if deps is None else {d.name for d in deps} & inputs

    def instantiate(self, name: str) -> "FmuInstance":
        """A new instance (of the FMI version of this FMU)."""
        return (Fmu3Instance if self.version == "3" else FmuInstance)(name, self)

    def depends_on(self, input_name: str) -> bool:
        """Whether some output reacts at once to this input."""
        return any(d is None or input_name in d for d in self.dependencies.values())

    def _check_binary(self) -> None:
        """The FMU must carry a binary for this platform (before anything is unpacked or loaded)."""
        platform = fmpy.platform_tuple if self.version == "3" else fmpy.platform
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
    """One instantiated FMI 2.0 co-simulation slave of an :class:`FmuModel` (:class:`Fmu3Instance`: FMI 3.0)."""

    PREFIX = "fmi2"
    TYPES = _CTYPES          # FMI type -> (ctypes element, numpy buffer type, the Get/Set suffix)
    SUFFIXES = ("Real", "Integer", "Boolean")   # the order numbers take in ``in_values`` and ``out_values``
    COUNTS = False           # whether the Get/Set functions also take the number of values (FMI 3.0)

    def __init__(self, name: str, model: FmuModel):
        self.name = name
        self.model = model
        self.log = MessageLog()
        self.state = "created"
        self.fmu = self._instantiate()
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
        self._component = c_void_p(self.fmu.component)
        # the calls made every step go through functions of their own, without argtypes (fmpy's wrappers
        # keep theirs): each argument is already the ctypes object of its C type, which spares ctypes a
        # conversion per argument and call (about 1 us a call). A pythonfmu FMU's code runs in this
        # interpreter and takes the GIL at once: its calls keep it (PyDLL) instead of handing it over.
        dll = self.fmu.dll
        in_python = (model.description.generationTool or "").startswith("PythonFMU")
        self._library = PyDLL(dll._name, handle=dll._handle) if in_python else dll
        self._bind_do_step()
        self._in_groups: list = []
        self._out_groups: list = []
        self._wide_outputs: list = []   # (buffer, names) of the 64-bit integer outputs (FMI 3.0)
        self._text_in = self._text_out = None

    def _instantiate(self):
        md = self.model.description
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.model.unzip_dir,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=self.name)
        self._callbacks = fmi2CallbackFunctions()  # kept alive as long as the instance
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self.log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception:
            raise SlaveError(f"{self.name}: fmi2Instantiate failed ({self.log.last_problem() or 'no message'})") from None
        return fmu

    def _function(self, name: str):
        """A fresh function object for the FMI function ``name``: no argtypes, returning an int (a status)."""
        function = self._library[name]   # [] makes a new object; attribute access would share fmpy's
        function.restype = c_int
        return function

    def _bind_do_step(self) -> None:
        self._do_step_name = "fmi2DoStep"
        self._do_step = self._function(self._do_step_name)
        self._step_time, self._step_size = c_double(), c_double()
        self._step_arguments = (self._component, self._step_time, self._step_size, c_int(1))

    # -- checks --------------------------------------------------------------------
    def _check(self, status: int, call: str) -> None:
        if status == 2 and call == "fmi2DoStep" and self._asks_to_terminate():
            raise SlaveTerminated(self.name, self.time)
        if status > 1:  # discard, error, fatal
            when = f" at t = {self.time:g} s" if self.time is not None else ""
            reason = self.log.last_problem() or "no message"
            fatal = status == 4
            if status >= 3:   # after fmi2Error only free or reset may follow (FMI 2.0 2.1.3, FMI 3.0 2.2.4)
                self.state = "fatal" if fatal else "error"
            raise SlaveError(f"{self.name}: {call} returned {STATUS_NAMES.get(status, status)}{when} ({reason})", fatal)

    def _python_failure(self, call: str, error: Exception) -> SlaveError:
        return SlaveError(f"{self.name}: {python_failure(call, self.time, left_by_python(error) or error)}")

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
        """One raw Get/Set call per variable type over ``names`` (ordered by type, so each type is one
        slice of ``values``): 64-bit floats straight from and into ``values``, the others through a
        buffer of their C type."""
        groups = []
        first = 0
        for suffix in self.SUFFIXES:
            picked = [n for n in names if self.TYPES[self.model.variables[n].type][2] == suffix]
            if not picked:
                continue
            ctype, dtype, _ = next(t for t in self.TYPES.values() if t[2] == suffix)
            last = first + len(picked)
            vrs = (c_uint * len(picked))(*(self.model.variables[n].valueReference for n in picked))
            direct = dtype is np.float64
            buffer = values[first:last] if direct else np.zeros(len(picked), dtype=dtype)
            call = f"{self.PREFIX}{'Set' if setter else 'Get'}{suffix}"
            count = c_size_t(len(picked))
            arguments = (self._component, vrs, count, buffer.ctypes.data_as(POINTER(ctype))) + \
                ((count,) if self.COUNTS else ())
            function = self._function(call)
            groups.append((function, arguments, buffer, None if direct else values[first:last], call))
            first = last
        return groups

    def _text_group(self, names: list[str], setter: bool):
        if not names:
            return None
        vrs = (c_uint * len(names))(*(self.model.variables[n].valueReference for n in names))
        values = (c_char_p * len(names))()
        call = f"{self.PREFIX}{'Set' if setter else 'Get'}String"
        count = c_size_t(len(names))
        arguments = (self._component, vrs, count, values) + ((count,) if self.COUNTS else ())
        function = self._function(call)
        return function, arguments, values, call

    def prepare(self, input_names: list[str], output_names: list[str]) -> None:
        """Fix the variables exchanged every step: connected inputs, and outputs read.

        Numbers (Real, Integer, Boolean, enumerations) take the slots of ``in_values`` and
        ``out_values`` in the order of :attr:`input_names` and :attr:`output_names`: the
        names given, Reals first, then Integers and enumerations, then Booleans; Strings
        take those of ``in_texts`` and ``out_texts``.
        """
        def split(names):
            numbers = [n for n in names if self.model.variables[n].type in self.TYPES]
            texts = [n for n in names if self.model.variables[n].type == "String"]
            other = [n for n in names if n not in numbers and n not in texts]
            if other:
                v = self.model.variables[other[0]]
                raise OrchestratorError(f"{self.name}.{v.name}: {v.type} values cannot be exchanged")
            arrays = [n for n in numbers + texts if getattr(self.model.variables[n], "dimensions", None)]
            if arrays:
                raise OrchestratorError(f"{self.name}.{arrays[0]}: an array; arrays are not exchanged in systems "
                                        f"(check and simulate handle them)")
            order = self.SUFFIXES
            return sorted(numbers, key=lambda n: order.index(self.TYPES[self.model.variables[n].type][2])), texts

        self.input_names, self.text_input_names = split(input_names)
        self.output_names, self.text_output_names = split(output_names)
        self.in_texts = [""] * len(self.text_input_names)
        self.out_texts = [""] * len(self.text_output_names)
        self.attach_values(np.zeros(len(self.input_names)), np.zeros(len(self.output_names)))
        self._text_in = self._text_group(self.text_input_names, setter=True)
        self._text_out = self._text_group(self.text_output_names, setter=False)

    def attach_values(self, in_values: np.ndarray, out_values: np.ndarray) -> None:
        """Keep the numbers in these arrays from now on (views of an execution's store, made of zeros when
        the instance is wired, before initialization)."""
        self.in_values, self.out_values = in_values, out_values
        self._in_groups = self._group(self.input_names, in_values, setter=True)
        self._out_groups = self._group(self.output_names, out_values, setter=False)
        first, self._wide_outputs = 0, []
        for _, _, buffer, _, _ in self._out_groups:
            if buffer.dtype in (np.int64, np.uint64):
                self._wide_outputs.append((buffer, self.output_names[first:first + len(buffer)]))
            first += len(buffer)

    def set_inputs(self) -> None:
        for function, arguments, buffer, converted, call in self._in_groups:
            if converted is not None:
                buffer[:] = converted
            status = function(*arguments)
            if status > 1:
                self._check(status, call)
        if self._text_in is not None:
            function, arguments, values, call = self._text_in
            for i, text in enumerate(self.in_texts):
                values[i] = text.encode("utf-8")
            self._check(function(*arguments), call)

    def get_outputs(self) -> None:
        for function, arguments, buffer, converted, call in self._out_groups:
            try:
                status = function(*arguments)
            except Exception as e:   # only an FMU running Python in this interpreter can leave one
                raise self._python_failure(call, e) from None
            if status > 1:
                self._check(status, call)
            if converted is not None:
                converted[:] = buffer
        for buffer, names in self._wide_outputs:
            beyond = (buffer > EXACT_INTEGER) | (buffer < -EXACT_INTEGER)
            if beyond.any():
                j = int(np.argmax(beyond))
                raise SlaveError(f"{self.name}.{names[j]} = {buffer[j]} at t = {self.time:g} s: outside +-2^53, the "
                                 f"integers the engine passes on and records exactly (it holds numbers as doubles)")
        if self._text_out is not None:
            function, arguments, values, call = self._text_out
            try:
                status = function(*arguments)
            except Exception as e:
                raise self._python_failure(call, e) from None
            self._check(status, call)
            self.out_texts[:] = [(v or b"").decode("utf-8", "replace") for v in values]

    def set_start_values(self, values: dict[str, object]) -> None:
        """Set parameters and start values by name (typed), before initialization; a refusal names its variable."""
        for name, value in values.items():
            self.value_setter([name])([value])

    def value_setter(self, names: list[str]):
        """A function that sets the variables ``names`` to the values it is given (in that order), one FMI call
        per type: the lookups made once, for values set again and again (inputs between steps)."""
        groups: dict[str, tuple[list[int], list[int], list[str]]] = {}
        for j, name in enumerate(names):
            v = self.model.variables[name]
            positions, references, named = groups.setdefault(self._setter_suffix(v.type), ([], [], []))
            positions.append(j)
            references.append(v.valueReference)
            named.append(name)
        calls = [(getattr(self.fmu, f"set{suffix}"), positions, references, ", ".join(named))
                 for suffix, (positions, references, named) in groups.items()]

        def set_values(values) -> None:
            for setter, positions, references, named in calls:
                try:
                    setter(references, [values[j] for j in positions])
                except fmpy.fmi1.FMICallException as e:
                    self._check(e.status, f"{e.function}({named})")
        return set_values

    @staticmethod
    def _setter_suffix(fmi_type: str) -> str:
        return {"Enumeration": "Integer"}.get(fmi_type, fmi_type)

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
        self._step_time.value, self._step_size.value = t, h
        try:
            status = self._do_step(*self._step_arguments)
        except Exception as e:
            raise self._python_failure(self._do_step_name, e) from None
        if status > 1:
            self._check(status, self._do_step_name)
        self.time = t + h   # where the calls until the next step are: their messages say so

    def reset(self) -> None:
        """fmi2Reset: back to the instantiated state, for another run."""
        self._call("reset")
        self.state = "instantiated"
        self.time = None

    def free(self) -> None:
        """Terminate (once initialized and not failed) and free; never raises.

        fmi2Terminate is allowed only after initialization and before an fmi2Error, after
        which the instance may only be freed; after fmi2Fatal nothing may be called (FMI
        2.0, 2.1.3; FMI 3.0, 2.2.4): the instance is left as it is. (pythonfmu has then
        already destroyed its Python object; freeing it again corrupts the interpreter.)
        """
        if self.state in ("created", "freed", "fatal"):
            return
        try:
            if self.state == "stepping":
                self.fmu.terminate()
        except Exception:
            pass
        try:
            self.fmu.freeInstance()
        except Exception:
            pass
        self.state = "freed"


# FMI 3.0 type -> (ctypes element, numpy buffer type, the fmi3Get/Set suffix); enumerations are Int64
_CTYPES3 = {"Float64": (c_double, np.float64, "Float64"), "Float32": (c_float, np.float32, "Float32"),
            "Int8": (c_int8, np.int8, "Int8"), "UInt8": (c_uint8, np.uint8, "UInt8"),
            "Int16": (c_int16, np.int16, "Int16"), "UInt16": (c_uint16, np.uint16, "UInt16"),
            "Int32": (c_int32, np.int32, "Int32"), "UInt32": (c_uint32, np.uint32, "UInt32"),
            "Int64": (c_int64, np.int64, "Int64"), "UInt64": (c_uint64, np.uint64, "UInt64"),
            "Enumeration": (c_int64, np.int64, "Int64"), "Boolean": (c_bool, np.bool_, "Boolean")}


class Fmu3Instance(FmuInstance):
    """One instantiated FMI 3.0 co-simulation slave (without event mode: clocks are not exchanged).

    Numbers of every FMI 3.0 type are exchanged through ``in_values`` and ``out_values`` as
    doubles (exact for integers up to 2^53 in magnitude; an Int64 or UInt64 output beyond that
    stops the run rather than pass a rounded value on); a step after which the FMU asks to end the
    simulation (``terminateSimulation``) raises :class:`SlaveTerminated`.
    """

    PREFIX = "fmi3"
    TYPES = _CTYPES3
    SUFFIXES = ("Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64",
                "Boolean")
    COUNTS = True

    def _instantiate(self):
        from fmpy.fmi3 import FMU3Slave

        md = self.model.description
        fmu = FMU3Slave(guid=md.guid, unzipDirectory=self.model.unzip_dir,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=self.name)
        self._logger = self.log.fmi3_logger(self.name)
        try:
            fmu.instantiate(loggingOn=True, logMessage=self._logger)
        except Exception:
            raise SlaveError(f"{self.name}: fmi3InstantiateCoSimulation failed "
                             f"({self.log.last_problem() or 'no message'})") from None
        return fmu

    def _bind_do_step(self) -> None:
        self._do_step_name = "fmi3DoStep"
        self._do_step = self._function(self._do_step_name)
        self._step_time, self._step_size = c_double(), c_double()
        self._event, self._terminate, self._early = c_bool(), c_bool(), c_bool()
        self._reached = c_double()
        self._step_arguments = (self._component, self._step_time, self._step_size, c_bool(True), byref(self._event),
                                byref(self._terminate), byref(self._early), byref(self._reached))

    @staticmethod
    def _setter_suffix(fmi_type: str) -> str:
        return {"Enumeration": "Int64"}.get(fmi_type, fmi_type)

    def setup(self, start_time: float, stop_time: float) -> None:
        self._experiment = (start_time, stop_time)   # FMI 3.0 takes them at fmi3EnterInitializationMode
        self.time = start_time

    def enter_initialization(self) -> None:
        start, stop = self._experiment
        self._call("enterInitializationMode", None, start, stop)
        self.state = "initializing"

    def do_step(self, t: float, h: float) -> None:
        super().do_step(t, h)
        if self._terminate.value:
            raise SlaveTerminated(self.name, self._reached.value, "fmi3DoStep's terminateSimulation")

    def _asks_to_terminate(self) -> bool:
        return False   # FMI 3.0 says so in fmi3DoStep's terminateSimulation, not with a discard


def finite_problem(instance: FmuInstance, t: float) -> str | None:
    """A message when an output read from ``instance`` is NaN or infinite, else None."""
    bad = ~np.isfinite(instance.out_values)
    if not bad.any():
        return None
    name = instance.output_names[int(np.argmax(bad))]
    return f"{instance.name}.{name} became {instance.out_values[bad][0]} at t = {t:g} s"

