"""FMI 3.0 co-simulation FMUs written in C, generated and compiled in the tests: the FMI 3.0 side of
:mod:`cfmu` (same :class:`~cfmu.CModel` and :class:`~cfmu.Var`, with ``fmi_version=3``).

Variables take the FMI 3.0 types (Float64, Float32, Int8 ... UInt64, Boolean, String, Binary,
Enumeration, Clock) and may be arrays (``Var.dimensions``). In the C fragments ``V(name)`` is a scalar,
``A(name)`` the first element of an array (a ``double*``, ``long long*`` or ``int*``), a String a
``char[256]``; a Binary is ``V(name)`` (the bytes) with its length ``L(name)``; a Clock (of constant
interval 0.5 s) is only declared: fmi3GetClock and fmi3SetClock return fmi3Error, as an FMU without
event mode may. A time variable (causality independent) is added, as FMI 3.0 asks. The step
fragment ends the simulation by setting ``m->v.terminated = 1`` (returned as fmi3DoStep's
terminateSimulation). Every fmi3 function is exported (fmpy binds them all): those a
co-simulation FMU of this kind does not use return fmi3Error. The defects of :data:`cfmu.DEFECTS` that apply act as in FMI 2.0.
"""
from __future__ import annotations

import math
from xml.etree.ElementTree import Element, SubElement, tostring

from cfmu import add_units_and_experiment, model_functions, shared_c

__all__ = ["source", "description", "FLOATS", "INTEGERS"]

FLOATS = ("Float64", "Float32")
INTEGERS = ("Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Enumeration")
_CODES = {t: k for k, t in enumerate(FLOATS + INTEGERS + ("Boolean", "String", "Binary", "Clock", "Time"))}
_STORAGE = {**{t: "r" for t in FLOATS}, **{t: "i" for t in INTEGERS}, "Boolean": "b", "String": "s", "Binary": "s",
            "Clock": "b"}
_C_TYPES = {"Float64": "double", "Float32": "float", "Int8": "signed char", "UInt8": "unsigned char", "Int16": "short",
            "UInt16": "unsigned short", "Int32": "int", "UInt32": "unsigned int", "Int64": "long long",
            "UInt64": "unsigned long long", "Boolean": "bool"}

_API3 = r'''
#include <stdbool.h>
typedef void* fmi3Instance;
typedef void* fmi3InstanceEnvironment;
typedef void* fmi3FMUState;
typedef unsigned int fmi3ValueReference;
typedef const char* fmi3String;
typedef const unsigned char* fmi3Binary;
typedef unsigned char fmi3Byte;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String);
#define EXPORT __attribute__((visibility("default")))

enum { INSTANTIATED, INITIALIZING, STEPPING, TERMINATED, FAILED };   /* FAILED: after fmi3Error, only free or reset */

typedef struct {
    double r[NR + 1];
    long long i[NI + 1];
    int b[NB + 1];
    char s[NS + 1][256];
    size_t len[NS + 1];
    double time;
    double stop;   /* the stop time the importer gave; NAN when it gave none */
    int phase;
    int terminated;
} Values;

typedef struct {
    Values v;
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment env;
    double first_step;
    int no_set_prior;   /* this step's noSetFMUStatePriorToCurrentPoint */
    double promised;    /* the latest step that had it: no FMU state before it may be set */
} Model;

typedef struct { int type; int index; int count; } Slot;
static int alive = 0;   /* instances alive, for DEFECT_SHARED_STATE */
static int made = 0;    /* instances made, for DEFECT_NONDETERMINISTIC */
@SLOTS@

#define V(n) V_##n
#define A(n) A_##n
#define L(n) L_##n
static void set_defaults(Model* m);
static void compute_outputs(Model* m, double t);
static fmi3Status model_step(Model* m, double t, double h);
static fmi3Status set_check(Model* m);

static void say(Model* m, fmi3Status status, const char* text) {
    if (m->log) m->log(m->env, status, "log", text);
}

@STATE_CHECK@
#define READABLE ((1 << INITIALIZING) | (1 << STEPPING) | (1 << TERMINATED))
#define SETTABLE ((1 << INSTANTIATED) | (1 << INITIALIZING) | (1 << STEPPING))

EXPORT const char* fmi3GetVersion(void) { return "3.0"; }
EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance c, bool on, size_t n, const fmi3String cats[]) { return fmi3OK; }

EXPORT fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources, bool visible,
        bool logging, bool eventModeUsed, bool earlyReturnAllowed, const fmi3ValueReference required[], size_t nRequired,
        fmi3InstanceEnvironment env, fmi3LogMessageCallback log, void* intermediateUpdate) {
    if (strcmp(token, GUID) != 0) {
        if (log) log(env, fmi3Error, "log", "wrong instantiation token");
        return NULL;
    }
    Model* m = calloc(1, sizeof(Model));
    m->log = log;
    m->env = env;
    set_defaults(m);
    m->v.phase = INSTANTIATED;
    m->promised = -INFINITY;
    alive++;
    made++;
    return m;
}
EXPORT fmi3Instance fmi3InstantiateModelExchange(void) { return NULL; }
EXPORT fmi3Instance fmi3InstantiateScheduledExecution(void) { return NULL; }
EXPORT void fmi3FreeInstance(fmi3Instance c) { if (c) { alive--; free(c); } }

EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance c, bool tolDefined, double tol, double start,
                                              bool stopDefined, double stop) {
    Model* m = c;
    if (!allowed(m, 1 << INSTANTIATED, "fmi3EnterInitializationMode")) return fmi3Error;
    m->v.time = start;
    m->v.stop = stopDefined ? stop : NAN;
    m->v.phase = INITIALIZING;
    return fmi3OK;
}
EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    Model* m = c;
    if (!allowed(m, 1 << INITIALIZING, "fmi3ExitInitializationMode")) return fmi3Error;
    m->v.phase = STEPPING;
    return fmi3OK;
}
EXPORT fmi3Status fmi3EnterStepMode(fmi3Instance c) { return fmi3OK; }
EXPORT fmi3Status fmi3Terminate(fmi3Instance c) {
    Model* m = c;
    if (!allowed(m, 1 << STEPPING, "fmi3Terminate")) return fmi3Error;   /* not in initialization mode */
    m->v.phase = TERMINATED;
    return fmi3OK;
}
EXPORT fmi3Status fmi3Reset(fmi3Instance c) {
    Model* m = c;
#ifndef DEFECT_RESET_KEEPS_STATE
    set_defaults(m);
#endif
    m->v.phase = INSTANTIATED;
    m->v.terminated = 0;
    m->promised = -INFINITY;   /* a new simulation run */
    return fmi3OK;
}

#define GETTER(NAME, CT)                                                                                      \
EXPORT fmi3Status fmi3Get##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, CT values[], size_t nv) { \
    Model* m = c;                                                                                             \
    if (!allowed(m, READABLE, "fmi3Get" #NAME)) return fmi3Error;                                             \
    compute_outputs(m, m->v.time);                                                                            \
    size_t k = 0;                                                                                             \
    for (size_t j = 0; j < nvr; j++) {                                                                        \
        if (vr[j] >= NSLOTS) return fmi3Error;                                                                \
        Slot s = SLOTS[vr[j]];                                                                                \
        if (!type_is(s.type, T_##NAME)) return fmi3Error;                                                     \
        for (int e = 0; e < s.count; e++) {                                                                   \
            if (k >= nv) return fmi3Error;                                                                    \
            values[k++] = s.type == T_Time ? (CT)m->v.time : STORED(s, e, CT);                                \
        }                                                                                                     \
    }                                                                                                         \
    return k == nv ? fmi3OK : fmi3Error;   /* nValues must be the number of values, as FMI 3.0 has it */      \
}
#define SETTER(NAME, CT)                                                                                      \
EXPORT fmi3Status fmi3Set##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const CT values[], size_t nv) { \
    Model* m = c;                                                                                             \
    if (!allowed(m, SETTABLE, "fmi3Set" #NAME)) return fmi3Error;                                             \
    size_t k = 0;                                                                                             \
    for (size_t j = 0; j < nvr; j++) {                                                                        \
        if (vr[j] >= NSLOTS) return fmi3Error;                                                                \
        Slot s = SLOTS[vr[j]];                                                                                \
        if (!type_is(s.type, T_##NAME) || s.type == T_Time) return fmi3Error;                                 \
        for (int e = 0; e < s.count; e++) {                                                                   \
            if (k >= nv) return fmi3Error;                                                                    \
            STORE(s, e, values[k++]);                                                                         \
        }                                                                                                     \
    }                                                                                                         \
    return k == nv ? set_check(m) : fmi3Error;                                                                \
}
/* a slot's storage by its type: r for floats, i for integers and enumerations, b for Booleans; read as the
   getter's type CT, each branch on its own (not through a double, which would round a 64-bit integer) */
#define STORED(s, e, CT) (s.type <= T_Float32 ? (CT)m->v.r[s.index + e] : s.type <= T_Enumeration                 \
                          ? (CT)m->v.i[s.index + e] : (CT)m->v.b[s.index + e])
#define STORE(s, e, x) do { if (s.type <= T_Float32) m->v.r[s.index + e] = (double)(x);                          \
                            else if (s.type <= T_Enumeration) m->v.i[s.index + e] = (long long)(x);              \
                            else m->v.b[s.index + e] = (x) ? 1 : 0; } while (0)

EXPORT fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3String values[], size_t nv) {
    Model* m = c;
    if (!allowed(m, READABLE, "fmi3GetString")) return fmi3Error;
    compute_outputs(m, m->v.time);
    for (size_t j = 0; j < nvr; j++) {
        if (vr[j] >= NSLOTS || SLOTS[vr[j]].type != T_String || j >= nv) return fmi3Error;
        values[j] = m->v.s[SLOTS[vr[j]].index];
    }
    return fmi3OK;
}
EXPORT fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[], size_t nv) {
    Model* m = c;
    if (!allowed(m, SETTABLE, "fmi3SetString")) return fmi3Error;
    for (size_t j = 0; j < nvr; j++) {
        if (vr[j] >= NSLOTS || SLOTS[vr[j]].type != T_String || j >= nv) return fmi3Error;
        strncpy(m->v.s[SLOTS[vr[j]].index], values[j] ? values[j] : "", 255);
    }
    return fmi3OK;
}
EXPORT fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t sizes[],
                                fmi3Binary values[], size_t nv) {
    Model* m = c;
    if (!allowed(m, READABLE, "fmi3GetBinary")) return fmi3Error;
    compute_outputs(m, m->v.time);
    for (size_t j = 0; j < nvr; j++) {
        if (vr[j] >= NSLOTS || SLOTS[vr[j]].type != T_Binary || j >= nv) return fmi3Error;
        values[j] = (fmi3Binary)m->v.s[SLOTS[vr[j]].index];
        sizes[j] = m->v.len[SLOTS[vr[j]].index];
    }
    return fmi3OK;
}
EXPORT fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t sizes[],
                                const fmi3Binary values[], size_t nv) {
    Model* m = c;
    if (!allowed(m, SETTABLE, "fmi3SetBinary")) return fmi3Error;
    for (size_t j = 0; j < nvr; j++) {
        if (vr[j] >= NSLOTS || SLOTS[vr[j]].type != T_Binary || j >= nv || sizes[j] > 256) return fmi3Error;
        memcpy(m->v.s[SLOTS[vr[j]].index], values[j], sizes[j]);
        m->v.len[SLOTS[vr[j]].index] = sizes[j];
    }
    return fmi3OK;
}

EXPORT fmi3Status fmi3DoStep(fmi3Instance c, double t, double h, bool noSetPrior, bool* eventHandlingNeeded,
                             bool* terminateSimulation, bool* earlyReturn, double* lastSuccessfulTime) {
    Model* m = c;
    *eventHandlingNeeded = false; *terminateSimulation = false; *earlyReturn = false; *lastSuccessfulTime = t;
    if (!allowed(m, 1 << STEPPING, "fmi3DoStep")) return fmi3Error;
@STEP_DEFECTS@
    compute_outputs(m, t);
    fmi3Status status = model_step(m, t, h);
    if (status <= fmi3Warning) m->v.time = t + h;
    if (status == fmi3Error) m->v.phase = FAILED;
    *lastSuccessfulTime = m->v.time;
    *terminateSimulation = m->v.terminated != 0;
    return status;
}

@FMU_STATE@
'''

# the functions a co-simulation FMU of this kind does not use: exported, answering fmi3Error
_UNUSED = ("ActivateModelPartition", "CompletedIntegratorStep", "EnterConfigurationMode", "EnterContinuousTimeMode",
           "EnterEventMode", "EvaluateDiscreteStates", "ExitConfigurationMode", "GetAdjointDerivative", "GetClock",
           "GetContinuousStateDerivatives", "GetContinuousStates", "GetDirectionalDerivative", "GetEventIndicators",
           "GetIntervalDecimal", "GetIntervalFraction", "GetNominalsOfContinuousStates", "GetNumberOfContinuousStates",
           "GetNumberOfEventIndicators", "GetNumberOfVariableDependencies", "GetOutputDerivatives", "GetShiftDecimal",
           "GetShiftFraction", "GetVariableDependencies", "SetClock", "SetContinuousStates", "SetIntervalDecimal",
           "SetIntervalFraction", "SetShiftDecimal", "SetShiftFraction", "SetTime", "UpdateDiscreteStates")


def _count(var) -> int:
    return math.prod(var.dimensions) if var.dimensions else 1


def _slots(model):
    """name -> (storage, first index, count, value reference); the time variable last."""
    counters = {"r": 0, "i": 0, "b": 0, "s": 0}
    slots = {}
    for vr, v in enumerate(model.variables):
        kind = _STORAGE[v.type]
        slots[v.name] = (kind, counters[kind], _count(v), vr)
        counters[kind] += _count(v)
    return slots, counters


def _literal(v, value) -> str:
    if v.type == "Boolean":
        return "1" if value else "0"
    if v.type in INTEGERS:
        return str(int(value or 0))
    return repr(float(value or 0.0))


def source(model, guid: str) -> str:
    slots, counters = _slots(model)
    time_vr = len(model.variables)
    lines = ["#include <math.h>", "#include <stdio.h>", "#include <stdlib.h>", "#include <string.h>",
             f'#define GUID "{guid}"', *(f"#define N{k.upper()} {counters[k]}" for k in "ribs")]
    for d in model.defects:
        lines.append(f"#define DEFECT_{d.upper().replace('-', '_')} 1")
    lines += [f"#define T_{t} {k}" for t, k in _CODES.items()]
    table = [f"{{T_{v.type}, {slots[v.name][1]}, {slots[v.name][2]}}}" for v in model.variables] + ["{T_Time, 0, 1}"]
    slot_table = (f"#define NSLOTS {time_vr + 1}\nstatic const Slot SLOTS[] = {{{', '.join(table)}}};\n"
                  "static int type_is(int slot, int asked) {\n"
                  "    if (slot == T_Time) return asked == T_Float64;\n"
                  "    if (slot == T_Enumeration) return asked == T_Int64;\n"
                  "    return slot == asked;\n}")
    lines.append(shared_c(_API3.replace("@SLOTS@", slot_table), 3))
    for t, ct in _C_TYPES.items():
        lines.append(f"GETTER({t}, {ct})\nSETTER({t}, {ct})")
    lines += [f"EXPORT fmi3Status fmi3{name}(void) {{ return fmi3Error; }}" for name in _UNUSED]
    for v in model.variables:
        kind, index, count, _ = slots[v.name]
        if v.type == "String":
            lines.append(f"#define V_{v.name} (m->v.s[{index}])")
        elif v.type == "Binary":
            lines.append(f"#define V_{v.name} (m->v.s[{index}])\n#define L_{v.name} (m->v.len[{index}])")
        elif count > 1:
            lines.append(f"#define A_{v.name} (&m->v.{kind}[{index}])")
        else:
            lines.append(f"#define V_{v.name} (m->v.{kind}[{index}])")
    defaults = []
    for v in model.variables:
        kind, index, count, _ = slots[v.name]
        if v.type == "String":
            text = str(v.start or "").replace("\\", "\\\\").replace('"', '\\"')
            defaults.append(f'    strcpy(m->v.s[{index}], "{text}");')
        elif v.type == "Binary":
            data = bytes.fromhex(str(v.start or ""))
            escaped = "".join(f"\\x{b:02x}" for b in data)
            defaults.append(f'    memcpy(m->v.s[{index}], "{escaped}", {len(data)}); m->v.len[{index}] = {len(data)};')
        else:
            starts = v.start if isinstance(v.start, (list, tuple)) else [v.start] * count
            defaults += [f"    m->v.{kind}[{index + e}] = {_literal(v, x)};" for e, x in enumerate(starts)]
    lines.append("static void set_defaults(Model* m) {\n    memset(&m->v, 0, sizeof m->v);\n" + "\n".join(defaults) + "\n}")
    first_real = next((v.name for v in model.variables if v.causality == "output" and v.type == "Float64"
                       and not v.dimensions), None)
    lines += model_functions(model, 3, None if first_real is None else f"V({first_real})")
    return "\n".join(lines) + "\n"


def _start_text(v) -> str:
    values = v.start if isinstance(v.start, (list, tuple)) else [v.start] * _count(v)
    if v.type == "Boolean":
        return " ".join("true" if x else "false" for x in values)
    if v.type in INTEGERS:
        return " ".join(str(int(x or 0)) for x in values)
    return " ".join(repr(float(x or 0.0)) for x in values)


def _type_definition(types: Element, name: str, spec: dict) -> None:
    if "unit" in spec:
        SubElement(types, "Float64Type", name=name, unit=spec["unit"])
    else:
        enumeration = SubElement(types, "EnumerationType", name=name)
        for item, value in spec.items():
            SubElement(enumeration, "Item", name=item, value=str(value))


def description(model, guid: str) -> bytes:
    slots, _ = _slots(model)
    root = Element("fmiModelDescription", fmiVersion="3.0", modelName=model.name, instantiationToken=guid,
                   generationTool="tests/cfmu3.py", variableNamingConvention="structured")
    flags = {"canGetAndSetFMUstate": "canGetAndSetFMUState", "canSerializeFMUstate": "canSerializeFMUState"}
    SubElement(root, "CoSimulation", modelIdentifier=model.name,
               **{flags.get(k, k): str(v).lower() for k, v in model.capabilities.items()})
    add_units_and_experiment(root, model, _type_definition)
    variables = SubElement(root, "ModelVariables")
    for v in model.variables:
        variability = v.variability or ("fixed" if v.causality == "parameter" else
                                        "continuous" if v.type in FLOATS else "discrete")
        attrs = {"name": v.name, "valueReference": str(slots[v.name][3]), "causality": v.causality,
                 "variability": variability}
        initial = v.initial or ("calculated" if v.causality in ("output", "local") else None)
        if "output-exact-without-start" in model.defects and v.causality == "output":
            initial = "exact"
        if initial and v.causality not in ("input", "parameter"):
            attrs["initial"] = initial
        if v.causality in ("input", "parameter") or initial in ("exact", "approx"):
            if not ("output-exact-without-start" in model.defects and v.causality == "output"):
                if v.type not in ("String", "Binary"):
                    attrs["start"] = _start_text(v)
        if v.unit:
            attrs["unit"] = v.unit
        if v.declared_type:
            attrs["declaredType"] = v.declared_type
        if v.type == "Clock":
            attrs.update(variability="discrete", intervalVariability="constant", intervalDecimal="0.5")
            attrs.pop("initial", None)
        node = SubElement(variables, v.type, attrs)
        if v.type in ("String", "Binary") and "start" not in attrs and (v.causality in ("input", "parameter")
                                                                       or initial in ("exact", "approx")):
            SubElement(node, "Start", value=str(v.start or ""))
        for size in v.dimensions or ():
            SubElement(node, "Dimension", start=str(size))
    SubElement(variables, "Float64", name="time", valueReference=str(len(model.variables)), causality="independent",
               variability="continuous")
    structure = SubElement(root, "ModelStructure")
    for v in model.variables:
        if v.causality == "output":
            attrs = {"valueReference": str(slots[v.name][3])}
            if model.dependencies is not None:
                attrs["dependencies"] = " ".join(str(slots[d][3]) for d in model.dependencies.get(v.name, []))
            SubElement(structure, "Output", attrs)
    for v in model.variables:
        if v.causality == "output" and (v.initial or "calculated") in ("calculated", "approx") \
                and "output-exact-without-start" not in model.defects:
            SubElement(structure, "InitialUnknown", valueReference=str(slots[v.name][3]))
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root)
