"""Small FMI 2.0 (and, with tests/cfmu3.py, 3.0) co-simulation FMUs written in C, generated and compiled in
the tests.

The engine is generic, so its tests need FMUs that nobody here wrapped with the project's glue: native ones,
of the kind tools export. A :class:`CModel` is a list of variables and two C fragments: ``outputs`` computes
the outputs (and other calculated variables) from inputs, parameters and states, before every get; ``step``
advances the states over [t, t + h] and may return another status (``return fmi2Discard;``), and
``set_check``, run after numbers are set, may too. In the
fragments ``V(name)`` is a variable (a ``char[256]`` for Strings), ``t`` and ``h`` the step, ``m`` the
instance (``m->v.stop`` the stop time the importer gave, NAN when it gave none; ``m->no_set_prior`` the
noSetFMUStatePriorToCurrentPoint of the step being taken). :func:`build` writes the C file (the FMI 2.0 API
implemented here, with state checks, FMU state and serialization; like an FMU that drops its history, it
refuses to set a state from before a step that promised none would be, and it answers fmi2Terminated only
after a discarded step, as the standard allows), compiles it with
the system C compiler (once per process for the same C text: many test modules build the same models) and
zips it with its model description.

``defects`` break an FMU on purpose, one way each, for the compliance checks: see
:data:`DEFECTS`.
"""
from __future__ import annotations

import atexit
import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable
from xml.etree.ElementTree import Element, SubElement, tostring

__all__ = ["Var", "CModel", "build", "with_description", "DEFECTS", "shared_c", "model_functions",
           "add_units_and_experiment"]

DEFECTS = {
    "reset-keeps-state": "fmi2Reset does not restore the start values",
    "serialize-loses-state": "fmi2SerializeFMUstate writes zeros",
    "no-get-boolean-status": "fmi2GetBooleanStatus is not exported",
    "wrong-guid": "the model description's GUID is not the binary's",
    "no-state-checks": "calls in a wrong state return fmi2OK",
    "unsafe-path": "the archive holds a file outside it (../outside.txt)",
    "output-exact-without-start": "an output has initial=exact and no start value",
    "no-do-step": "fmi2DoStep is not exported",
    "nan-output": "the first real output becomes NaN from t = 0.5 s",
    "do-step-error": "fmi2DoStep returns fmi2Error from t = 0.5 s",
    "crash-in-do-step": "fmi2DoStep crashes the process (a null pointer written) from t = 0.5 s",
    "crash-on-wrong-state": "a call in a wrong state crashes the process instead of returning fmi2Error",
    "shared-state": "the outputs depend on how many other instances are alive (a variable shared by all)",
    "variable-step-refused": "claims canHandleVariableCommunicationStepSize, refuses a step of another size",
    "set-state-ignored": "fmi2SetFMUstate returns fmi2OK and changes nothing",
    "get-state-refused": "claims canGetAndSetFMUstate, fmi2GetFMUstate returns fmi2Error (and logs nothing)",
    "nondeterministic": "the outputs depend on how many instances the process has made (a count never reset)",
}

_TYPES = {"Real": ("r", "double"), "Integer": ("i", "int"), "Enumeration": ("i", "int"), "Boolean": ("b", "int"),
          "String": ("s", "char*")}


@dataclass
class Var:
    name: str
    type: str = "Real"                  # Real, Integer, Boolean, String, Enumeration
    causality: str = "local"
    variability: str | None = None      # default: continuous for Reals, discrete else; fixed for parameters
    initial: str | None = None
    start: object = None
    unit: str | None = None
    declared_type: str | None = None    # a type definition: an enumeration, or a Real type with a unit
    dimensions: tuple[int, ...] | None = None   # FMI 3.0: an array of this shape


@dataclass
class CModel:
    name: str
    variables: list[Var]
    outputs: str = ""
    step: str = ""
    set_check: str = ""                 # after a number is set: may return another status (return fmi2Discard;)
    dependencies: dict[str, list[str]] | None = None   # output -> inputs; None: no attribute (depends on all)
    units: dict[str, dict] = field(default_factory=dict)        # name -> BaseUnit attributes
    types: dict[str, dict] = field(default_factory=dict)        # enumeration -> {item: value}; real type -> {"unit": u}
    stop_time: float | None = 1.0
    step_size: float | None = 0.1
    capabilities: dict[str, bool] = field(default_factory=lambda: {
        "canGetAndSetFMUstate": True, "canSerializeFMUstate": True, "canHandleVariableCommunicationStepSize": True})
    defects: set[str] = field(default_factory=set)
    fmi_version: int = 2                # 3: an FMI 3.0 FMU (tests/cfmu3.py), the variables of FMI 3.0 types


# FMU state and its serialization: the same C in FMI 2.0 and 3.0 but for the names
_FMU_STATE = r'''
EXPORT {p}Status {p}Get{St}({I} c, {p}{S}* state) {{
#ifdef DEFECT_GET_STATE_REFUSED
    return {p}Error;
#endif
    if (*state == NULL) *state = malloc(sizeof(Values));
    memcpy(*state, &((Model*)c)->v, sizeof(Values));
    return {p}OK;
}}
EXPORT {p}Status {p}Set{St}({I} c, {p}{S} state) {{
    Model* m = c;
    double at = ((Values*)state)->time;
    if (at < m->promised - 1e-9) {{   /* what an FMU that frees its history may do: it kept nothing before */
        char text[200];
        snprintf(text, sizeof text, "{p}Set{St} to t = %g, before t = %g, where {p}DoStep was told that no "
                 "state before it would be set", at, m->promised);
        say(m, {p}Error, text);
        return {p}Error;
    }}
#ifndef DEFECT_SET_STATE_IGNORED
    memcpy(&m->v, state, sizeof(Values));
#endif
    return {p}OK;
}}
EXPORT {p}Status {p}Free{St}({I} c, {p}{S}* state) {{ free(*state); *state = NULL; return {p}OK; }}
EXPORT {p}Status {p}Serialized{St}Size({I} c, {p}{S} state, size_t* size) {{
    *size = sizeof(Values);
    return {p}OK;
}}
EXPORT {p}Status {p}Serialize{St}({I} c, {p}{S} state, {p}Byte bytes[], size_t size) {{
    if (size < sizeof(Values)) return {p}Error;
#ifdef DEFECT_SERIALIZE_LOSES_STATE
    memset(bytes, 0, sizeof(Values));
#else
    memcpy(bytes, state, sizeof(Values));
#endif
    return {p}OK;
}}
EXPORT {p}Status {p}{Deserialize}{St}({I} c, const {p}Byte bytes[], size_t size, {p}{S}* state) {{
    if (size != sizeof(Values)) return {p}Error;
    *state = malloc(sizeof(Values));
    memcpy(*state, bytes, sizeof(Values));
    return {p}OK;
}}
'''


def fmu_state_functions(fmi_version: int) -> str:
    """The C of get, set, free, serialize and deserialize FMU state for FMI ``fmi_version`` (2 or 3)."""
    if fmi_version == 2:
        return _FMU_STATE.format(p="fmi2", I="fmi2Component", S="FMUstate", St="FMUstate", Deserialize="DeSerialize")
    return _FMU_STATE.format(p="fmi3", I="fmi3Instance", S="FMUState", St="FMUState", Deserialize="Deserialize")


# the start of doStep: the promise of noSetFMUStatePriorToCurrentPoint kept (FMU state refuses to go back
# before it; a fragment reads it as m->no_set_prior), then the defects of doStep (see DEFECTS); the same C
# in FMI 2.0 and 3.0 but for the names
_STEP_DEFECTS = r'''
    m->no_set_prior = noSetPrior;
    if (noSetPrior && t > m->promised) m->promised = t;
#ifdef DEFECT_DO_STEP_ERROR
    if (t >= 0.5 - 1e-9) {{ say(m, {p}Error, "the step is refused"); m->v.phase = FAILED; return {p}Error; }}
#endif
#ifdef DEFECT_CRASH_IN_DO_STEP
    if (t >= 0.5 - 1e-9) *(volatile int*)0 = 0;
#endif
#ifdef DEFECT_VARIABLE_STEP_REFUSED
    if (m->first_step == 0.0) m->first_step = h;
    else if (fabs(h - m->first_step) > 1e-12) {{
        say(m, {p}Error, "the step size changed");
        m->v.phase = FAILED;
        return {p}Error;
    }}
#endif
'''


def step_defects(fmi_version: int) -> str:
    """The C of doStep's start (its promise kept, then its defects) for FMI ``fmi_version`` (2 or 3)."""
    return _STEP_DEFECTS.format(p=f"fmi{fmi_version}")


# the state machine's check of a call: the same C in FMI 2.0 and 3.0 but for the names
_STATE_CHECK = r'''
static int allowed(Model* m, int mask, const char* call) {{
#ifdef DEFECT_NO_STATE_CHECKS
    return 1;
#else
    if (mask & (1 << m->v.phase)) return 1;
#ifdef DEFECT_CRASH_ON_WRONG_STATE
    *(volatile int*)0 = 0;
#endif
    char text[200];
    snprintf(text, sizeof text, "%s is not allowed in this state", call);
    say(m, {p}Error, text);
    return 0;
#endif
}}
'''


def shared_c(api: str, fmi_version: int) -> str:
    """``api`` with the C that FMI 2.0 and 3.0 share but for the names put in at its placeholders: FMU state,
    the doStep defects, the check of a call's state."""
    return (api.replace("@FMU_STATE@", fmu_state_functions(fmi_version).strip())
            .replace("@STEP_DEFECTS@\n", step_defects(fmi_version).lstrip("\n"))
            .replace("@STATE_CHECK@\n", _STATE_CHECK.format(p=f"fmi{fmi_version}").lstrip("\n")))


def model_functions(model: CModel, fmi_version: int, first_real_output: str | None) -> list[str]:
    """The C of compute_outputs and model_step from the model's fragments, with the output defects applied to
    ``first_real_output`` (a C expression), if there is one."""
    p = f"fmi{fmi_version}"
    tampering = ""
    if first_real_output is not None:
        tampering = (f"#ifdef DEFECT_NAN_OUTPUT\n    if (m->v.time >= 0.5 - 1e-9) {first_real_output} = NAN;\n#endif\n"
                     f"#ifdef DEFECT_SHARED_STATE\n    {first_real_output} += 1e-3 * (alive - 1);\n#endif\n"
                     f"#ifdef DEFECT_NONDETERMINISTIC\n    {first_real_output} += 1e-3 * made;\n#endif\n")
    return [f"static void compute_outputs(Model* m, double t) {{\n    (void)t;\n{model.outputs}\n{tampering}}}",
            f"static {p}Status model_step(Model* m, double t, double h) {{\n    (void)t; (void)h;\n{model.step}\n"
            f"    return {p}OK;\n}}",
            f"static {p}Status set_check(Model* m) {{\n    (void)m;\n{model.set_check}\n    return {p}OK;\n}}"]


def add_units_and_experiment(root: Element, model: CModel, type_definition) -> None:
    """UnitDefinitions, TypeDefinitions (``type_definition(types, name, spec)`` writes one) and
    DefaultExperiment of a model description, in the order both FMI versions ask."""
    if model.units:
        units = SubElement(root, "UnitDefinitions")
        for name, base in model.units.items():
            unit = SubElement(units, "Unit", name=name)
            SubElement(unit, "BaseUnit", {k: repr(v) if isinstance(v, float) else str(v) for k, v in base.items()})
    if model.types:
        types = SubElement(root, "TypeDefinitions")
        for name, spec in model.types.items():
            type_definition(types, name, spec)
    experiment = {}
    if model.stop_time is not None:
        experiment["stopTime"] = repr(model.stop_time)
    if model.step_size is not None:
        experiment["stepSize"] = repr(model.step_size)
    if experiment:
        SubElement(root, "DefaultExperiment", startTime="0.0", **experiment)


_API = r'''
typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef void* fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char* fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void* (*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void*);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;
#define EXPORT __attribute__((visibility("default")))

enum { INSTANTIATED, INITIALIZING, STEPPING, TERMINATED, FAILED };   /* FAILED: after fmi2Error, only free or reset */

typedef struct {
    double r[NR + 1];
    int i[NI + 1];
    int b[NB + 1];
    char s[NS + 1][256];
    double time;
    double stop;   /* the stop time the importer gave; NAN when it gave none */
    int phase;
    int terminated;
} Values;

typedef struct {
    Values v;
    fmi2CallbackFunctions cb;
    char name[128];
    double first_step;
    int no_set_prior;   /* this step's noSetFMUStatePriorToCurrentPoint */
    double promised;    /* the latest step that had it: no FMU state before it may be set */
    int discarded;      /* the last fmi2DoStep returned fmi2Discard */
} Model;

static int alive = 0;   /* instances alive, for DEFECT_SHARED_STATE */
static int made = 0;    /* instances made, for DEFECT_NONDETERMINISTIC */

#define V(n) V_##n
static void set_defaults(Model* m);
static void compute_outputs(Model* m, double t);
static fmi2Status model_step(Model* m, double t, double h);
static fmi2Status set_check(Model* m);

static void say(Model* m, fmi2Status status, const char* text) {  /* text without '%': it is the format */
    if (m->cb.logger) m->cb.logger(m->cb.componentEnvironment, m->name, status, "log", text);
}

@STATE_CHECK@
#define ANY ((1 << INSTANTIATED) | (1 << INITIALIZING) | (1 << STEPPING) | (1 << TERMINATED))
#define SETTABLE ((1 << INSTANTIATED) | (1 << INITIALIZING) | (1 << STEPPING))

EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char* fmi2GetVersion(void) { return "2.0"; }
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { return fmi2OK; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                                     const fmi2CallbackFunctions* cb, fmi2Boolean visible, fmi2Boolean logging) {
    if (type != fmi2CoSimulation || strcmp(guid, GUID) != 0) {
        if (cb && cb->logger) cb->logger(cb->componentEnvironment, name, fmi2Error, "log", "wrong GUID or type");
        return NULL;
    }
    Model* m = calloc(1, sizeof(Model));
    m->cb = *cb;
    strncpy(m->name, name, sizeof m->name - 1);
    set_defaults(m);
    m->v.phase = INSTANTIATED;
    m->promised = -INFINITY;
    alive++;
    made++;
    return m;
}

EXPORT void fmi2FreeInstance(fmi2Component c) { alive--; free(c); }

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                                      fmi2Boolean stopDefined, fmi2Real stop) {
    Model* m = c;
    if (!allowed(m, 1 << INSTANTIATED, "fmi2SetupExperiment")) return fmi2Error;
    m->v.time = start;
    m->v.stop = stopDefined ? stop : NAN;
    return fmi2OK;
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Model* m = c;
    if (!allowed(m, 1 << INSTANTIATED, "fmi2EnterInitializationMode")) return fmi2Error;
    m->v.phase = INITIALIZING;
    return fmi2OK;
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Model* m = c;
    if (!allowed(m, 1 << INITIALIZING, "fmi2ExitInitializationMode")) return fmi2Error;
    m->v.phase = STEPPING;
    return fmi2OK;
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c) {
    Model* m = c;
    if (!allowed(m, 1 << STEPPING, "fmi2Terminate")) return fmi2Error;   /* not in initialization mode */
    m->v.phase = TERMINATED;
    return fmi2OK;
}

EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    Model* m = c;
#ifndef DEFECT_RESET_KEEPS_STATE
    set_defaults(m);
#endif
    m->v.phase = INSTANTIATED;
    m->v.terminated = 0;
    m->promised = -INFINITY;   /* a new simulation run */
    return fmi2OK;
}

#define GETTER(T, KIND, FIELD)                                                                                \
EXPORT fmi2Status fmi2Get##KIND(fmi2Component c, const fmi2ValueReference vr[], size_t n, T value[]) {       \
    Model* m = c;                                                                                             \
    if (!allowed(m, (1 << INITIALIZING) | (1 << STEPPING) | (1 << TERMINATED), "fmi2Get" #KIND)) return fmi2Error; \
    compute_outputs(m, m->v.time);                                                                            \
    for (size_t k = 0; k < n; k++) { if (vr[k] >= N_##FIELD) return fmi2Error; value[k] = m->v.FIELD[vr[k]]; } \
    return fmi2OK;                                                                                            \
}
#define SETTER(T, KIND, FIELD)                                                                                \
EXPORT fmi2Status fmi2Set##KIND(fmi2Component c, const fmi2ValueReference vr[], size_t n, const T value[]) { \
    Model* m = c;                                                                                             \
    if (!allowed(m, SETTABLE, "fmi2Set" #KIND)) return fmi2Error;                                             \
    for (size_t k = 0; k < n; k++) { if (vr[k] >= N_##FIELD) return fmi2Error; m->v.FIELD[vr[k]] = value[k]; } \
    return set_check(m);                                                                                      \
}
#define N_r NR
#define N_i NI
#define N_b NB
GETTER(fmi2Real, Real, r)
GETTER(fmi2Integer, Integer, i)
GETTER(fmi2Boolean, Boolean, b)
SETTER(fmi2Real, Real, r)
SETTER(fmi2Integer, Integer, i)
SETTER(fmi2Boolean, Boolean, b)

EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    Model* m = c;
    if (!allowed(m, (1 << INITIALIZING) | (1 << STEPPING) | (1 << TERMINATED), "fmi2GetString")) return fmi2Error;
    compute_outputs(m, m->v.time);
    for (size_t k = 0; k < n; k++) { if (vr[k] >= NS) return fmi2Error; value[k] = m->v.s[vr[k]]; }
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    Model* m = c;
    if (!allowed(m, SETTABLE, "fmi2SetString")) return fmi2Error;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NS) return fmi2Error;
        strncpy(m->v.s[vr[k]], value[k] ? value[k] : "", 255);
    }
    return fmi2OK;
}

#ifndef DEFECT_NO_DO_STEP
EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Model* m = c;
    if (!allowed(m, 1 << STEPPING, "fmi2DoStep")) return fmi2Error;
@STEP_DEFECTS@
    compute_outputs(m, t);
    fmi2Status status = model_step(m, t, h);
    if (status <= fmi2Warning) m->v.time = t + h;
    if (status == fmi2Error) m->v.phase = FAILED;
    m->discarded = status == fmi2Discard;
    return status;
}
#endif

EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value) { return fmi2Discard; }
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value) {
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = ((Model*)c)->v.time;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* value) { return fmi2Discard; }
#ifndef DEFECT_NO_GET_BOOLEAN_STATUS
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value) {
    Model* m = c;
    if (s != fmi2Terminated) return fmi2Discard;
    if (!m->discarded) {   /* the standard allows the question only then */
        say(m, fmi2Error, "fmi2GetBooleanStatus(fmi2Terminated) is allowed only after fmi2DoStep returned fmi2Discard");
        return fmi2Error;
    }
    *value = m->v.terminated;
    return fmi2OK;
}
#endif
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* value) { return fmi2Discard; }

@FMU_STATE@
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                               const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                               fmi2Real dz[]) { return fmi2Error; }
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                              const fmi2Integer order[], const fmi2Real value[]) { return fmi2Error; }
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                               const fmi2Integer order[], fmi2Real value[]) { return fmi2Error; }
'''


def _c_literal(var: Var) -> str:
    if var.type == "String":
        return '"' + str(var.start or "").replace("\\", "\\\\").replace('"', '\\"') + '"'
    if var.type == "Boolean":
        return "1" if var.start else "0"
    if var.type in ("Integer", "Enumeration"):
        return str(int(var.start or 0))
    return repr(float(var.start or 0.0))


def _slots(model: CModel) -> dict[str, tuple[str, int]]:
    counters = {"r": 0, "i": 0, "b": 0, "s": 0}
    slots = {}
    for v in model.variables:
        kind = _TYPES[v.type][0]
        slots[v.name] = (kind, counters[kind])
        counters[kind] += 1
    return slots


def _source(model: CModel, guid: str) -> str:
    slots = _slots(model)
    count = {k: sum(1 for kind, _ in slots.values() if kind == k) for k in "ribs"}
    lines = ["#include <math.h>", "#include <stdio.h>", "#include <stdlib.h>", "#include <string.h>",
             f'#define GUID "{guid}"', *(f"#define N{k.upper()} {count[k]}" for k in "ribs")]
    for d in model.defects:
        lines.append(f"#define DEFECT_{d.upper().replace('-', '_')} 1")
    lines.append(shared_c(_API, 2))
    for name, (kind, index) in slots.items():
        lines.append(f"#define V_{name} (m->v.{kind}[{index}])")
    defaults = []
    for v in model.variables:
        if v.type == "String":
            defaults.append(f"    strcpy(V({v.name}), {_c_literal(v)});")
        else:
            defaults.append(f"    V({v.name}) = {_c_literal(v)};")
    lines.append("static void set_defaults(Model* m) {\n    memset(&m->v, 0, sizeof m->v);\n" + "\n".join(defaults) + "\n}")
    first_real_output = next((slots[v.name][1] for v in model.variables if v.causality == "output" and v.type == "Real"),
                             None)
    lines += model_functions(model, 2, None if first_real_output is None else f"m->v.r[{first_real_output}]")
    return "\n".join(lines) + "\n"


def _type_definition(types: Element, name: str, spec: dict) -> None:
    simple = SubElement(types, "SimpleType", name=name)
    if "unit" in spec:
        SubElement(simple, "Real", unit=spec["unit"])
    else:
        enumeration = SubElement(simple, "Enumeration")
        for item, value in spec.items():
            SubElement(enumeration, "Item", name=item, value=str(value))


def _description(model: CModel, guid: str) -> bytes:
    slots = _slots(model)
    root = Element("fmiModelDescription", fmiVersion="2.0", modelName=model.name, guid=guid,
                   generationTool="tests/cfmu.py", variableNamingConvention="structured")
    SubElement(root, "CoSimulation", modelIdentifier=model.name, needsExecutionTool="false",
               **{k: str(v).lower() for k, v in model.capabilities.items()})
    add_units_and_experiment(root, model, _type_definition)
    variables = SubElement(root, "ModelVariables")
    index = {}
    for position, v in enumerate(model.variables, start=1):
        index[v.name] = position
        variability = v.variability or ("fixed" if v.causality == "parameter" else
                                        "continuous" if v.type == "Real" else "discrete")
        attrs = {"name": v.name, "valueReference": str(slots[v.name][1]), "causality": v.causality,
                 "variability": variability}
        initial = v.initial
        if initial is None and v.causality == "output":
            initial = "exact" if "output-exact-without-start" in model.defects else "calculated"
        if initial and v.causality not in ("input", "parameter"):
            attrs["initial"] = initial
        sv = SubElement(variables, "ScalarVariable", attrs)
        typed = {}
        if v.causality in ("input", "parameter") or initial in ("exact", "approx"):
            if not (initial == "exact" and v.causality == "output" and "output-exact-without-start" in model.defects):
                typed["start"] = {"Boolean": "true" if v.start else "false"}.get(v.type, _c_literal(v).strip('"')) \
                    if v.type != "String" else str(v.start or "")
        if v.unit:
            typed["unit"] = v.unit
        if v.declared_type:
            typed["declaredType"] = v.declared_type
        SubElement(sv, v.type, typed)
    structure = SubElement(root, "ModelStructure")
    outputs = [v for v in model.variables if v.causality == "output"]
    if outputs:
        node = SubElement(structure, "Outputs")
        for v in outputs:
            attrs = {"index": str(index[v.name])}
            if model.dependencies is not None:
                attrs["dependencies"] = " ".join(str(index[d]) for d in model.dependencies.get(v.name, []))
            SubElement(node, "Unknown", attrs)
        initial = [v for v in outputs if (v.initial or "calculated") in ("calculated", "approx")]
        if initial and "output-exact-without-start" not in model.defects:
            node = SubElement(structure, "InitialUnknowns")
            for v in initial:
                SubElement(node, "Unknown", index=str(index[v.name]))
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root)


def _compiled(source: Path, text: str) -> Path:
    """The shared library compiled from ``source`` (holding ``text``): compiled once per process and text.

    Pytest sets a module's fixtures up again each time the order of the tests asked for returns to the
    module (mutmut asks for the tests of a function in such an order): without this, every return
    compiled that module's FMUs again."""
    compiler = os.environ.get("CC", "cc")
    binary = _cache_folder() / (hashlib.sha256(f"{compiler}\0{text}".encode()).hexdigest() + ".so")
    if not binary.exists():
        partial = binary.with_suffix(f".{os.getpid()}")   # renamed once whole: an interrupted compile leaves no .so
        subprocess.run([compiler, "-shared", "-fPIC", "-O1", "-fvisibility=hidden", "-o", str(partial), str(source),
                        "-lm"], check=True, capture_output=True)
        partial.replace(binary)
    return binary


@functools.cache
def _cache_folder() -> Path:
    folder = Path(tempfile.mkdtemp(prefix="cfmu_"))
    owner = os.getpid()   # a forked child that exits normally runs this too: only the owner removes it
    atexit.register(lambda: os.getpid() == owner and shutil.rmtree(folder, ignore_errors=True))
    return folder


def build(model: CModel, folder: str | os.PathLike, extra_files: dict[str, str] | None = None) -> Path:
    """Compile ``model`` and write ``folder/<name>.fmu`` (with ``extra_files``: archive name -> text);
    returns its path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"cfmu{model.fmi_version}:" + model.name)) + "}"
    if model.fmi_version == 3:
        import cfmu3

        text, describe, platform = cfmu3.source(model, guid), cfmu3.description, "x86_64-linux"
    else:
        text, describe, platform = _source(model, guid), _description, "linux64"
    source = folder / f"{model.name}.c"
    source.write_text(text)
    binary = folder / f"{model.name}.so"
    shutil.copyfile(_compiled(source, text), binary)
    description_guid = "{00000000-0000-0000-0000-000000000000}" if "wrong-guid" in model.defects else guid
    fmu = folder / f"{model.name}.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", describe(model, description_guid))
        z.write(binary, f"binaries/{platform}/{model.name}.so")
        if "unsafe-path" in model.defects:
            z.writestr("../outside.txt", "outside the FMU")
        for name, text in (extra_files or {}).items():
            z.writestr(name, text)
    return fmu


def with_description(fmu: Path, edit: Callable[[str], str], copy: Path) -> Path:
    """A copy of ``fmu`` at ``copy`` whose modelDescription.xml is ``edit(text)``: an FMU as a careless exporter
    might write it, its binary unchanged."""
    with zipfile.ZipFile(fmu) as original, zipfile.ZipFile(copy, "w") as z:
        for member in original.namelist():
            data = original.read(member)
            z.writestr(member, edit(data.decode()).encode() if member == "modelDescription.xml" else data)
    return copy
