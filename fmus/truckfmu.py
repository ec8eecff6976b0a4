"""The one glue between a core model (``truckassist.model.Model``) and pythonfmu or pythonfmu3.

Every FMU script of this project is a subclass of :class:`CoreModelSlave` (FMI 2.0, on
pythonfmu) or :class:`CoreModelSlave3` (FMI 3.0, on pythonfmu3) that names its core model;
this module turns the model's dataclasses into FMI variables and its three methods into the
FMI calls, the same way for both versions (:class:`_Glue`):

- parameters (causality parameter, fixed), inputs and outputs come from the fields
  of ``Parameters``, ``Inputs`` and ``Outputs``, with their unit, description and
  start value (FMI 3.0 adds the independent variable ``time``);
- outputs are evaluated lazily from the state and the current inputs, so outputs
  with direct feedthrough (``Model.feedthrough``) are right when an importer reads
  them after setting inputs, and others cost nothing extra;
- ``do_step`` calls ``Model.step`` once; at the first step it logs, as an FMI warning,
  what ``Model.step_warning`` finds wrong with the step's size;
- the FMU state holds every variable and the model's whole state (pythonfmu alone
  would save only the registered variables);
- ``to_xml`` adds units, display units, output dependencies and initial unknowns with
  their dependencies to the model description that pythonfmu writes.

Each version's classes are made when first asked for (``from truckfmu import
CoreModelSlave3``), so that an FMU imports only the pythonfmu it bundles.

This file is bundled into every FMU as the top-level module ``truckfmu``, next to
the ``truckassist`` package; ``fingerprint.txt`` records the digests of both so that
an FMU refuses to run with a different copy already imported in the process.
"""
from __future__ import annotations

import dataclasses
import hashlib
import operator
import os
import sys
from types import SimpleNamespace
from typing import Any
from xml.etree.ElementTree import Element, SubElement

import truckassist
from truckassist.model import DEFAULT_STEP, UNITS, state_from_plain, state_to_plain, value_kind

__all__ = ["CoreModelSlave", "CoreModelSlave3", "GLUE_DIGEST", "FINGERPRINT_FILE"]

with open(__file__, "rb") as _source:
    GLUE_DIGEST = hashlib.sha256(_source.read()).hexdigest()

FINGERPRINT_FILE = "fingerprint.txt"

# the unit tools show by default, where another than the unit itself
_DISPLAY = {"rad": "deg", "rad/s": "deg/s", "m/s": "km/h"}

_checked_fingerprints: set[str] = set()

# what the values of each FMI type are given back as: pythonfmu's C++ reads them with PyFloat_AsDouble,
# PyLong_AsLong and PyObject_IsTrue without looking, and on a wrong one passes -1 on with the Python
# exception left set, for the importer to trip over
_PYTHON_TYPES = {"Real": float, "Integer": int, "Boolean": bool, "String": str}


def _core_fingerprint() -> str:
    return f"truckassist={truckassist.fingerprint()}\ntruckfmu={GLUE_DIGEST}\n"


def _check_fingerprint(resources: str | None) -> None:
    """Refuse to run when the process holds another copy of the core than the one bundled."""
    if not resources:
        return
    try:
        with open(os.path.join(resources, FINGERPRINT_FILE), encoding="utf-8") as f:
            bundled = "".join(line for line in f if line.startswith(("truckassist=", "truckfmu=")))
    except OSError:
        return  # running from the source tree (the build), not from an FMU
    if bundled in _checked_fingerprints:
        return
    loaded = _core_fingerprint()
    if bundled != loaded:
        raise RuntimeError(
            f"this FMU bundles another version of truckassist/truckfmu than the one already imported in this "
            f"process from {os.path.dirname(truckassist.__file__)}; all pythonfmu FMUs of a process share one "
            f"sys.modules, so rebuild the FMUs together (orchestrator build) or run them in separate processes")
    _checked_fingerprints.add(bundled)


# pythonfmu 0.7.0's fmi2Instantiate runs the FMU script again in the module's globals
# and then releases one reference to that __dict__ which it only borrowed
# (PyModule_GetDict). Unpaid, the dict is freed while in use and the next
# instantiation of the same FMU crashes the host. Each run of the script creates the
# slave class anew, so CoreModelSlave.__init_subclass__ pays one reference back there.
_script_globals_held: list[dict] = []


class _Glue:
    """What every FMU of the project does, in either FMI version; ``flavour`` names the version's
    variable classes and enumerations (see :func:`_flavour`)."""

    model_class: type
    flavour: SimpleNamespace

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        module = sys.modules.get(cls.__module__)
        if module is not None:
            _script_globals_held.append(module.__dict__)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        _check_fingerprint(self.resources)
        self._time = 0.0
        m = self.model_class
        declared = getattr(type(self), "description", None)   # the script's, else the core model's first line
        self.description = declared if isinstance(declared, str) else (m.__doc__ or "").strip().splitlines()[0]
        self.default_experiment = self.flavour.experiment(start_time=0.0, stop_time=20.0, step_size=DEFAULT_STEP)
        self._values: dict[str, Any] = {}
        self._fields: dict[str, tuple[str, Any, dict]] = {}  # name -> (kind, default, metadata)
        self._model = None
        self._state = None
        self._inputs_now = None   # the Inputs record of the current input values, built when first needed
        self._outputs_now = None  # the outputs at the current state and inputs, as a tuple in field order
        self._initialized = False
        self._stepped = False
        self._get_plans: dict[str, tuple[list, Any]] = {}   # FMI type -> (references, how to get them)
        self._set_plans: dict[str, tuple[list, list]] = {}
        for kind, cls in (("parameter", m.Parameters), ("input", m.Inputs), ("output", m.Outputs)):
            for f in dataclasses.fields(cls):
                if f.name in self._fields:
                    raise TypeError(f"{m.__name__}: variable name '{f.name}' is used twice")
                self._fields[f.name] = (kind, f.default, dict(f.metadata))
                self._register(kind, f.name, f.default, f.metadata)
        self._input_names = [n for n, (k, _, _) in self._fields.items() if k == "input"]
        self._parameter_names = [n for n, (k, _, _) in self._fields.items() if k == "parameter"]
        output_names = [n for n, (k, _, _) in self._fields.items() if k == "output"]
        self._output_position = {name: i for i, name in enumerate(output_names)}
        self._output_tuple = operator.attrgetter(*output_names) if len(output_names) > 1 else \
            (lambda out, name=output_names[0]: (getattr(out, name),))
        if self.flavour.fmi == "3":   # FMI 3.0 asks for the independent variable
            self._fields["time"] = ("independent", 0.0, {"unit": "s", "description": "Simulation time"})
            f = self.flavour
            self.register_variable(f.types["Real"]("time", causality=f.causality.independent,
                                                   variability=f.variability.continuous, getter=lambda: self._time))
        # value reference -> (FMI type, kind, name or position in the outputs' tuple)
        self._by_reference = {}
        for vr, v in self.vars.items():
            kind, default, _ = self._fields[v.name]
            self._by_reference[vr] = (value_kind(default), kind, self._output_position.get(v.name, v.name))

    # -- variables ---------------------------------------------------------------
    def _register(self, kind: str, name: str, default: Any, meta) -> None:
        f = self.flavour
        real = value_kind(default) == "Real"
        vtype = f.types[value_kind(default)]
        description = meta.get("description") or None
        if kind == "output":
            variability = f.variability.continuous if real else f.variability.discrete
            var = vtype(name, causality=f.causality.output, variability=variability, initial=f.initial.calculated,
                        description=description, getter=lambda: self._output(name))
        else:
            self._values[name] = default
            if kind == "parameter":
                causality, variability = f.causality.parameter, f.variability.fixed
                setter = lambda value: self._set_parameter(name, value)
            else:
                causality = f.causality.input
                variability = f.variability.continuous if real else f.variability.discrete
                setter = lambda value: self._set_inputs((name,), (value,))
            var = vtype(name, causality=causality, variability=variability, start=default,
                        description=description, getter=lambda: self._values[name], setter=setter)
        self.register_variable(var)

    def _set_parameter(self, name: str, value: Any) -> None:
        if self._initialized and value != self._values[name]:
            raise ValueError(f"parameter '{name}' is fixed and cannot change after initialization")
        self._values[name] = value
        self._model = None
        self._outputs_now = None

    def _set_inputs(self, names, values) -> None:
        current, changed = self._values, False
        for name, value in zip(names, values):
            if current[name] != value:   # an importer that sets the same value again changes nothing
                current[name] = value
                changed = True
        if changed:
            self._inputs_now = self._outputs_now = None

    def _inputs(self):
        if self._inputs_now is None:
            values = self._values
            self._inputs_now = self.model_class.Inputs(*[values[n] for n in self._input_names])
        return self._inputs_now

    def _configure(self) -> None:
        params = self.model_class.Parameters(**{n: self._values[n] for n in self._parameter_names})
        self._model = self.model_class(params)  # raises ValueError naming every invalid parameter
        if not self._initialized:
            self._state = self._model.initial_state()
        self._outputs_now = None

    def _outputs(self) -> tuple:
        if self._outputs_now is None:
            if self._model is None:
                self._configure()
            self._outputs_now = self._output_tuple(self._model.outputs(self._state, self._inputs()))
        return self._outputs_now

    def _output(self, name: str) -> Any:
        return self._outputs()[self._output_position[name]]

    # -- values: one pass over the references, outputs evaluated once ---------------
    # An importer asks for the same references step after step: what a list of references
    # reads or writes is worked out (and checked) once and kept, per FMI type, for the last list.
    def _get(self, vrs, fmi_type: str) -> list:
        kept = self._get_plans.get(fmi_type)
        if kept is None or kept[0] != vrs:
            kept = self._get_plans[fmi_type] = (list(vrs), self._get_plan(vrs, fmi_type))
        return kept[1]()

    def _get_plan(self, vrs, fmi_type: str):
        """A function of no arguments that returns the values of ``vrs`` as a list of the FMI type's Python type."""
        where = []
        for vr in vrs:
            kind_of_value, kind, key = self._by_reference[vr]
            if kind_of_value != fmi_type:
                raise TypeError(f"variable with valueReference={vr} is not of type {fmi_type}")
            where.append((kind, key))
        convert = _PYTHON_TYPES[fmi_type]
        if where and all(kind == "output" for kind, _ in where):
            pick = operator.itemgetter(*[key for _, key in where])
            if len(where) == 1:
                return lambda: [convert(pick(self._outputs()))]
            return lambda: list(map(convert, pick(self._outputs())))

        def values() -> list:
            found, outputs = [], None
            for kind, key in where:
                if kind == "output":
                    outputs = outputs or self._outputs()
                    found.append(outputs[key])
                elif kind == "independent":
                    found.append(self._time)
                else:
                    found.append(self._values[key])
            return list(map(convert, found))
        return values

    def _set(self, vrs, values, fmi_type: str) -> None:
        kept = self._set_plans.get(fmi_type)
        if kept is None or kept[0] != vrs:
            kept = self._set_plans[fmi_type] = (list(vrs), self._set_plan(vrs, fmi_type))
        kept[1](values)

    def _set_plan(self, vrs, fmi_type: str):
        """A function that sets ``vrs`` (checked here) to the values it is given: inputs alone in one pass."""
        names, kinds = [], set()
        for vr in vrs:
            kind_of_value, kind, name = self._by_reference[vr]
            if kind_of_value != fmi_type:
                raise TypeError(f"variable with valueReference={vr} is not of type {fmi_type}")
            if kind not in ("input", "parameter"):
                raise TypeError(f"variable with valueReference={vr} is an {kind} and cannot be set")
            names.append(name)
            kinds.add(kind)
        if kinds == {"input"}:
            return lambda values: self._set_inputs(names, values)

        def set_values(values) -> None:
            for name, value in zip(names, values):
                if self._fields[name][0] == "input":
                    self._set_inputs((name,), (value,))
                else:
                    self._set_parameter(name, value)
        return set_values

    def _get_reals(self, vrs):
        return self._get(vrs, "Real")

    def _get_integers(self, vrs):
        return self._get(vrs, "Integer")

    def get_boolean(self, vrs):
        return self._get(vrs, "Boolean")

    def get_string(self, vrs):
        return self._get(vrs, "String")

    def _set_reals(self, vrs, values):
        self._set(vrs, values, "Real")

    def _set_integers(self, vrs, values):
        self._set(vrs, values, "Integer")

    def set_boolean(self, vrs, values):
        self._set(vrs, values, "Boolean")

    def set_string(self, vrs, values):
        self._set(vrs, values, "String")

    # -- FMI calls ---------------------------------------------------------------
    def exit_initialization_mode(self):
        if self._model is None:
            self._configure()
        self._initialized = True
        self._outputs_now = None

    def do_step(self, current_time: float, step_size: float) -> bool:
        if not self._stepped:
            warning = self._model.step_warning(self._state, step_size)
            if warning:
                self.log(warning, self.flavour.status.warning)
            self._stepped = True
        self._state = self._model.step(self._state, self._inputs(), current_time, step_size)
        self._time = current_time + step_size
        self._outputs_now = None
        return True

    def _get_fmu_state(self) -> dict:
        return {"values": dict(self._values), "initialized": self._initialized, "stepped": self._stepped,
                "time": self._time, "state": None if self._state is None else state_to_plain(self._state)}

    def _set_fmu_state(self, state: dict) -> None:
        if state["values"] != self._values:
            self._values = dict(state["values"])
            self._model = None
            self._inputs_now = None
        self._initialized = False  # so that the parameters may be restored
        if self._model is None:
            self._configure()
        self._initialized = state["initialized"]
        self._stepped = state["stepped"]
        self._time = state["time"]
        if state["state"] is not None:
            self._state = state_from_plain(self.model_class.State, state["state"])
        self._outputs_now = None

    # -- model description -------------------------------------------------------
    def _unit_definitions(self, used_units: set[str]) -> Element:
        definitions = Element("UnitDefinitions")
        for unit in sorted(used_units):
            base, display = UNITS[unit]
            u = SubElement(definitions, "Unit", name=unit)
            SubElement(u, "BaseUnit", {k: str(v) for k, v in base.items()})
            for dname, factor in display.items():
                SubElement(u, "DisplayUnit", name=dname, factor=repr(factor))
        return definitions

    def _typed(self, name: str, element: Element, used_units: set[str]) -> None:
        """Exact start values, units and display units on the element that carries a variable's type."""
        kind, _, meta = self._fields[name]
        if value_kind(self._fields[name][1]) != "Real":
            return
        if element.get("start") is not None and kind != "independent":
            element.set("start", repr(float(self._values[name])))  # 17 digits: the exact double
        unit = meta.get("unit")
        if unit is not None:
            element.set("unit", unit)
            if unit in _DISPLAY:
                element.set("displayUnit", _DISPLAY[unit])
            used_units.add(unit)

    def _dependencies(self, reference_of) -> list[tuple[str, list, list]]:
        """(output, the inputs it depends on at once, what it depends on at initialization) by ``reference_of``
        (an index or a value reference); at initialization the outputs also depend on the parameters
        (initial exact), which are known then."""
        feedthrough = self.model_class.feedthrough
        parameters = [reference_of[n] for n, (kind, _, _) in self._fields.items() if kind == "parameter"]
        rows = []
        for name, (kind, _, _) in self._fields.items():
            if kind == "output":
                inputs = [reference_of[i] for i in feedthrough.get(name, ())]
                rows.append((name, inputs, sorted(inputs + parameters)))
        return rows


class _Fmi2Description:
    """The FMI 2.0 model description: ScalarVariables, Outputs and InitialUnknowns by index."""

    def to_xml(self, model_options: dict[str, str] = dict()) -> Element:
        root = super().to_xml(model_options)
        index, used_units = {}, set()
        for position, sv in enumerate(root.find("ModelVariables").findall("ScalarVariable"), start=1):
            index[sv.get("name")] = position
            typed = sv.find("Real")
            if typed is not None:
                self._typed(sv.get("name"), typed, used_units)
        root.insert(list(root).index(root.find("CoSimulation")) + 1, self._unit_definitions(used_units))
        root.remove(root.find("ModelStructure"))
        structure = SubElement(root, "ModelStructure")
        outputs = SubElement(structure, "Outputs")
        initial = SubElement(structure, "InitialUnknowns")
        for name, inputs, at_start in self._dependencies(index):
            SubElement(outputs, "Unknown", index=str(index[name]), dependencies=" ".join(map(str, inputs)))
            SubElement(initial, "Unknown", index=str(index[name]), dependencies=" ".join(map(str, at_start)))
        return root


class _Fmi3Description:
    """The FMI 3.0 model description: typed variables, Output and InitialUnknown by value reference,
    and the capability flags as built (pythonfmu3 0.3.4 writes every co-simulation flag with the value
    of the last common one)."""

    def to_xml(self, model_options: dict[str, str] = dict()) -> Element:
        root = super().to_xml(model_options)
        reference, used_units = {}, set()
        for element in root.find("ModelVariables"):
            reference[element.get("name")] = int(element.get("valueReference"))
            self._typed(element.get("name"), element, used_units)
        cosimulation = root.find("CoSimulation")
        for flag, value in model_options.items():
            if flag in cosimulation.attrib:
                cosimulation.set(flag, str(value).lower())
        root.insert(list(root).index(cosimulation) + 1, self._unit_definitions(used_units))
        root.remove(root.find("ModelStructure"))
        structure = SubElement(root, "ModelStructure")
        rows = self._dependencies(reference)
        for name, inputs, _ in rows:
            SubElement(structure, "Output", valueReference=str(reference[name]), dependencies=" ".join(map(str, inputs)))
        for name, _, at_start in rows:
            SubElement(structure, "InitialUnknown", valueReference=str(reference[name]),
                       dependencies=" ".join(map(str, at_start)))
        return root


def _flavour(version: str) -> SimpleNamespace:
    """The variable classes, enumerations and default experiment of pythonfmu (FMI 2.0) or pythonfmu3."""
    if version == "3":
        import pythonfmu3 as p
        from pythonfmu3.enums import Fmi3Status

        return SimpleNamespace(fmi="3", types={"Boolean": p.Boolean, "Integer": p.Int32, "Real": p.Float64,
                                               "String": p.String},
                               causality=p.Fmi3Causality, variability=p.Fmi3Variability, initial=p.Fmi3Initial,
                               status=Fmi3Status, experiment=p.DefaultExperiment, slave=p.Fmi3Slave)
    import pythonfmu as p
    from pythonfmu.enums import Fmi2Status

    return SimpleNamespace(fmi="2", types={"Boolean": p.Boolean, "Integer": p.Integer, "Real": p.Real, "String": p.String},
                           causality=p.Fmi2Causality, variability=p.Fmi2Variability, initial=p.Fmi2Initial,
                           status=Fmi2Status, experiment=p.DefaultExperiment, slave=p.Fmi2Slave)


def _slave_class(version: str) -> type:
    f = _flavour(version)
    description, accessors = (_Fmi3Description, {"get_float64": _Glue._get_reals, "get_int32": _Glue._get_integers,
                                                 "set_float64": _Glue._set_reals, "set_int32": _Glue._set_integers}) \
        if version == "3" else (_Fmi2Description, {"get_real": _Glue._get_reals, "get_integer": _Glue._get_integers,
                                                   "set_real": _Glue._set_reals, "set_integer": _Glue._set_integers})
    name = "CoreModelSlave3" if version == "3" else "CoreModelSlave"
    doc = f"An FMI {version}.0 co-simulation slave around one core model class (set ``model_class``)."
    return type(name, (description, _Glue, f.slave), {"__doc__": doc, "__module__": __name__, "flavour": f, **accessors})


_made: dict[str, type] = {}


def __getattr__(name: str):
    """``CoreModelSlave`` and ``CoreModelSlave3``, made (and their pythonfmu imported) when first asked for."""
    versions = {"CoreModelSlave": "2", "CoreModelSlave3": "3"}
    if name not in versions:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    if name not in _made:
        _made[name] = _slave_class(versions[name])
    return _made[name]
