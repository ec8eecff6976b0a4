/*
 * The binary in front of pythonfmu's in every FMU of this project (binaries/linux64/<id>.so).
 *
 * pythonfmu's library takes the Python C-API from the process that loads it, so a host
 * that is not a Python program cannot load it ("undefined symbol: _Py_NoneStruct"), and
 * it checks no FMI state: a call in the wrong state, or any call after a Python
 * exception (which it reports as fmi2Fatal and after which its instance is half
 * destroyed), can crash the host. This library:
 *
 *  1. when the process has no Python yet, loads the libpython the FMU was built with
 *     (RTLD_GLOBAL) and starts it on that installation and its site-packages
 *     (resources/python_host.txt), or else the same version from the loader's path;
 *     in a Python host it uses the host's;
 *  2. then loads pythonfmu's library (binaries/linux64/<id>_pythonfmu.so), after
 *     <id>_guard.so (fmu_host_guard.c) in the global scope, and forwards every FMI 2.0
 *     co-simulation call to it, never unloading it;
 *  3. keeps the FMI 2.0 state of every instance and answers a call in a wrong state, or
 *     any call after an error or fatal status, with fmi2Error and a log message, without
 *     calling pythonfmu; an instance that failed fatally is not passed on to be freed.
 *
 * Built by fmus/build.py with the system C compiler; no Python headers are needed.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

/* ---- the FMI 2.0 types this file needs, written out ---------------------------- */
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
typedef int fmi2Status; /* 0 OK, 1 Warning, 2 Discard, 3 Error, 4 Fatal, 5 Pending */
typedef int fmi2Type;
typedef int fmi2StatusKind;

enum { OK = 0, WARNING = 1, DISCARD = 2, ERROR = 3, FATAL = 4 };

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void* (*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void*);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

/* ---- loading Python and pythonfmu ------------------------------------------------ */
static void* real = NULL; /* pythonfmu's library, loaded once and kept */

static char* resource_path(fmi2String location, char* out, size_t size)
{
    const char* p = location ? location : "";
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
    } else if (strncmp(p, "file:", 5) == 0) {
        p += 5;
    }
    size_t n = 0;
    for (; *p && n + 1 < size; p++) { /* decode %XX */
        if (p[0] == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            out[n++] = (char)strtol(hex, NULL, 16);
            p += 2;
        } else {
            out[n++] = *p;
        }
    }
    out[n] = 0;
    while (n > 0 && out[n - 1] == '/') out[--n] = 0;
    return out;
}

static int is_directory(const char* path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

/* Reads "key=value" lines of resources/python_host.txt into the buffers given. */
static void read_host_file(const char* resources, char* lib, char* home, char* path, size_t size)
{
    char file[4096];
    snprintf(file, sizeof file, "%s/python_host.txt", resources);
    FILE* f = fopen(file, "r");
    lib[0] = home[0] = path[0] = 0;
    if (!f) return;
    char line[4096];
    while (fgets(line, sizeof line, f)) {
        line[strcspn(line, "\r\n")] = 0;
        char* value = strchr(line, '=');
        if (!value) continue;
        *value++ = 0;
        if (strcmp(line, "libpython") == 0) snprintf(lib, size, "%s", value);
        else if (strcmp(line, "home") == 0) snprintf(home, size, "%s", value);
        else if (strcmp(line, "path") == 0) snprintf(path, size, "%s", value);
    }
    fclose(f);
}

static const char* self_directory(char* out, size_t size)
{
    Dl_info info;
    if (!dladdr((void*)&self_directory, &info) || !info.dli_fname) return NULL;
    snprintf(out, size, "%s", info.dli_fname);
    char* slash = strrchr(out, '/');
    if (slash) *slash = 0;
    return out;
}

static int load(fmi2String resourceLocation, char* why, size_t why_size)
{
    if (real) return 1;
    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized")) { /* no Python in this process yet */
        char resources[4096], lib[4096], home[4096], path[4096];
        resource_path(resourceLocation, resources, sizeof resources);
        read_host_file(resources, lib, home, path, sizeof lib);
        /* the build's libpython; on another machine the same version where the loader finds it */
        void* python = lib[0] ? dlopen(lib, RTLD_NOW | RTLD_GLOBAL) : NULL;
        int builds_own = python != NULL;
        const char* soname = strrchr(lib, '/') ? strrchr(lib, '/') + 1 : lib;
        if (!python && soname[0]) python = dlopen(soname, RTLD_NOW | RTLD_GLOBAL);
        if (!python) {
            snprintf(why, why_size, "cannot load libpython: neither %s nor %s on the loader's path (edit "
                     "resources/python_host.txt, or build the FMU on this machine)", lib[0] ? lib : "(none)",
                     soname[0] ? soname : "(none)");
            return 0;
        }
        /* start the interpreter here, on that installation (the build's home only with the
           build's library) and with the build's packages if they are here, and release its
           lock; pythonfmu then uses it and, having not started it, never finalizes it (its
           finalization at exit is not safe with numpy loaded) */
        if (builds_own && home[0] && !getenv("PYTHONHOME")) setenv("PYTHONHOME", home, 0);
        if (path[0] && is_directory(path) && !getenv("PYTHONPATH")) setenv("PYTHONPATH", path, 0);
        void (*initialize)(int) = (void (*)(int))dlsym(python, "Py_InitializeEx");
        void* (*release_lock)(void) = (void* (*)(void))dlsym(python, "PyEval_SaveThread");
        if (!initialize || !release_lock) {
            snprintf(why, why_size, "%s does not export Py_InitializeEx", lib);
            return 0;
        }
        initialize(0);
        release_lock();
    }
    char dir[4096], file[4200];
    Dl_info info;
    if (!self_directory(dir, sizeof dir) || !dladdr((void*)&load, &info)) {
        snprintf(why, why_size, "cannot find the FMU's binary folder");
        return 0;
    }
    const char* base = strrchr(info.dli_fname, '/');
    base = base ? base + 1 : info.dli_fname;
    char stem[1024];
    snprintf(stem, sizeof stem, "%s", base);
    char* dot = strrchr(stem, '.');
    if (dot) *dot = 0;
    snprintf(file, sizeof file, "%s/%s_guard.so", dir, stem);
    if (!dlopen(file, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE)) { /* see fmu_host_guard.c */
        snprintf(why, why_size, "cannot load %s: %s", file, dlerror());
        return 0;
    }
    snprintf(file, sizeof file, "%s/%s_pythonfmu.so", dir, stem);
    real = dlopen(file, RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
    if (!real) {
        snprintf(why, why_size, "cannot load %s: %s", file, dlerror());
        return 0;
    }
    return 1;
}

static void* function(const char* name)
{
    return real ? dlsym(real, name) : NULL;
}

/* ---- instances and their FMI states --------------------------------------------- */
enum { INSTANTIATED, INITIALIZING, STEPPING, TERMINATED, FAILED, BROKEN };
static const char* state_names[] = {"instantiated", "initialization mode", "step mode", "terminated",
                                    "error", "fatal error"};

typedef struct {
    fmi2Component inner;
    int state;
    char name[256];
    fmi2CallbackFunctions callbacks;
} Instance;

/* The message goes to the logger already formatted, as its format string with every '%' doubled: a logger
   that formats prints it as it is, and one that cannot (a Python callback gets no varargs) sees the text
   instead of a bare "%s". */
static void say(Instance* c, fmi2Status status, const char* format, ...)
{
    if (!c->callbacks.logger) return;
    char message[1024], escaped[2048];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    size_t j = 0;
    for (size_t i = 0; message[i] && j + 2 < sizeof escaped; i++) {
        if (message[i] == '%') escaped[j++] = '%';
        escaped[j++] = message[i];
    }
    escaped[j] = 0;
    c->callbacks.logger(c->callbacks.componentEnvironment, c->name, status, "logStatusError", escaped);
}

/* bit mask of the states in which a call is allowed */
#define S(x) (1 << (x))
#define ANY_LIVE (S(INSTANTIATED) | S(INITIALIZING) | S(STEPPING) | S(TERMINATED))

static int allowed(Instance* c, int states, const char* call)
{
    if (!c) return 0;
    if (states & S(c->state)) return 1;
    say(c, ERROR, "%s is not allowed in state '%s'", call, state_names[c->state]);
    return 0;
}

static fmi2Status after(Instance* c, fmi2Status status, int next_state)
{
    if (status == FATAL) c->state = BROKEN;
    else if (status == ERROR) c->state = FAILED;
    else if (next_state >= 0 && status <= WARNING) c->state = next_state;
    return status;
}

#define FORWARD(c, type, name, ...) ((type)function(name))(c->inner, __VA_ARGS__)
#define FORWARD0(c, type, name) ((type)function(name))(c->inner)

/* ---- the FMI 2.0 API ----------------------------------------------------------- */
const char* fmi2GetTypesPlatform(void) { return "default"; }
const char* fmi2GetVersion(void) { return "2.0"; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    char why[8192];
    Instance* c = calloc(1, sizeof(Instance));
    if (!c) return NULL;
    snprintf(c->name, sizeof c->name, "%s", instanceName ? instanceName : "");
    if (functions) c->callbacks = *functions;
    if (!load(fmuResourceLocation, why, sizeof why)) {
        say(c, FATAL, "%s", why);
        free(c);
        return NULL;
    }
    typedef fmi2Component (*F)(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions*,
                               fmi2Boolean, fmi2Boolean);
    c->inner = ((F)function("fmi2Instantiate"))(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions,
                                                visible, loggingOn);
    if (!c->inner) {
        free(c);
        return NULL;
    }
    c->state = INSTANTIATED;
    return c;
}

void fmi2FreeInstance(fmi2Component component)
{
    Instance* c = component;
    if (!c) return;
    if (c->state != BROKEN) ((void (*)(fmi2Component))function("fmi2FreeInstance"))(c->inner);
    free(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean on, size_t n, const fmi2String categories[])
{
    Instance* c = component;
    if (!allowed(c, ANY_LIVE | S(FAILED), "fmi2SetDebugLogging")) return ERROR;
    typedef fmi2Status (*F)(fmi2Component, fmi2Boolean, size_t, const fmi2String*);
    return after(c, FORWARD(c, F, "fmi2SetDebugLogging", on, n, categories), -1);
}

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance* c = component;
    if (!allowed(c, S(INSTANTIATED), "fmi2SetupExperiment")) return ERROR;
    typedef fmi2Status (*F)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
    return after(c, FORWARD(c, F, "fmi2SetupExperiment", toleranceDefined, tolerance, startTime, stopTimeDefined,
                            stopTime), -1);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component component)
{
    Instance* c = component;
    if (!allowed(c, S(INSTANTIATED), "fmi2EnterInitializationMode")) return ERROR;
    return after(c, FORWARD0(c, fmi2Status (*)(fmi2Component), "fmi2EnterInitializationMode"), INITIALIZING);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component)
{
    Instance* c = component;
    if (!allowed(c, S(INITIALIZING), "fmi2ExitInitializationMode")) return ERROR;
    return after(c, FORWARD0(c, fmi2Status (*)(fmi2Component), "fmi2ExitInitializationMode"), STEPPING);
}

fmi2Status fmi2Terminate(fmi2Component component)
{
    Instance* c = component;
    if (!allowed(c, S(STEPPING) | S(INITIALIZING), "fmi2Terminate")) return ERROR;
    return after(c, FORWARD0(c, fmi2Status (*)(fmi2Component), "fmi2Terminate"), TERMINATED);
}

fmi2Status fmi2Reset(fmi2Component component)
{
    Instance* c = component;
    if (!allowed(c, ANY_LIVE, "fmi2Reset")) return ERROR; /* pythonfmu cannot recover from an error */
    return after(c, FORWARD0(c, fmi2Status (*)(fmi2Component), "fmi2Reset"), INSTANTIATED);
}

#define GETTER(Name, T)                                                                                   \
    fmi2Status fmi2Get##Name(fmi2Component component, const fmi2ValueReference vr[], size_t n, T value[]) \
    {                                                                                                     \
        Instance* c = component;                                                                          \
        if (!allowed(c, S(INITIALIZING) | S(STEPPING) | S(TERMINATED), "fmi2Get" #Name)) return ERROR;   \
        typedef fmi2Status (*F)(fmi2Component, const fmi2ValueReference*, size_t, T*);                  \
        return after(c, FORWARD(c, F, "fmi2Get" #Name, vr, n, value), -1);                                \
    }
#define SETTER(Name, T)                                                                                         \
    fmi2Status fmi2Set##Name(fmi2Component component, const fmi2ValueReference vr[], size_t n, const T value[]) \
    {                                                                                                           \
        Instance* c = component;                                                                                \
        if (!allowed(c, S(INSTANTIATED) | S(INITIALIZING) | S(STEPPING), "fmi2Set" #Name)) return ERROR;      \
        typedef fmi2Status (*F)(fmi2Component, const fmi2ValueReference*, size_t, const T*);                   \
        return after(c, FORWARD(c, F, "fmi2Set" #Name, vr, n, value), -1);                                      \
    }
GETTER(Real, fmi2Real)
GETTER(Integer, fmi2Integer)
GETTER(Boolean, fmi2Boolean)
GETTER(String, fmi2String)
SETTER(Real, fmi2Real)
SETTER(Integer, fmi2Integer)
SETTER(Boolean, fmi2Boolean)
SETTER(String, fmi2String)

fmi2Status fmi2GetFMUstate(fmi2Component component, fmi2FMUstate* state)
{
    Instance* c = component;
    if (!allowed(c, S(INITIALIZING) | S(STEPPING) | S(TERMINATED), "fmi2GetFMUstate")) return ERROR;
    typedef fmi2Status (*F)(fmi2Component, fmi2FMUstate*);
    return after(c, FORWARD(c, F, "fmi2GetFMUstate", state), -1);
}

fmi2Status fmi2SetFMUstate(fmi2Component component, fmi2FMUstate state)
{
    Instance* c = component;
    if (!allowed(c, S(INITIALIZING) | S(STEPPING) | S(TERMINATED), "fmi2SetFMUstate")) return ERROR;
    typedef fmi2Status (*F)(fmi2Component, fmi2FMUstate);
    return after(c, FORWARD(c, F, "fmi2SetFMUstate", state), -1);
}

fmi2Status fmi2FreeFMUstate(fmi2Component component, fmi2FMUstate* state)
{
    Instance* c = component;
    if (!allowed(c, ANY_LIVE, "fmi2FreeFMUstate")) return ERROR;
    typedef fmi2Status (*F)(fmi2Component, fmi2FMUstate*);
    return after(c, FORWARD(c, F, "fmi2FreeFMUstate", state), -1);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component component, fmi2FMUstate state, size_t* size)
{
    Instance* c = component;
    if (!allowed(c, ANY_LIVE, "fmi2SerializedFMUstateSize")) return ERROR;
    typedef fmi2Status (*F)(fmi2Component, fmi2FMUstate, size_t*);
    return after(c, FORWARD(c, F, "fmi2SerializedFMUstateSize", state, size), -1);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component component, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    Instance* c = component;
    if (!allowed(c, ANY_LIVE, "fmi2SerializeFMUstate")) return ERROR;
    typedef fmi2Status (*F)(fmi2Component, fmi2FMUstate, fmi2Byte*, size_t);
    return after(c, FORWARD(c, F, "fmi2SerializeFMUstate", state, bytes, size), -1);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component component, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate* state)
{
    Instance* c = component;
    if (!allowed(c, ANY_LIVE, "fmi2DeSerializeFMUstate")) return ERROR;
    typedef fmi2Status (*F)(fmi2Component, const fmi2Byte*, size_t, fmi2FMUstate*);
    return after(c, FORWARD(c, F, "fmi2DeSerializeFMUstate", bytes, size, state), -1);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component component, const fmi2ValueReference a[], size_t na,
                                        const fmi2ValueReference b[], size_t nb, const fmi2Real dv[], fmi2Real r[])
{
    Instance* c = component;
    (void)a; (void)na; (void)b; (void)nb; (void)dv; (void)r;
    if (c) say(c, ERROR, "fmi2GetDirectionalDerivative is not provided");
    return ERROR;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    Instance* c = component;
    (void)vr; (void)n; (void)order; (void)value;
    if (c) say(c, ERROR, "fmi2SetRealInputDerivatives is not provided (canInterpolateInputs is false)");
    return ERROR;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[])
{
    Instance* c = component;
    (void)vr; (void)n; (void)order; (void)value;
    if (c) say(c, ERROR, "fmi2GetRealOutputDerivatives is not provided");
    return ERROR;
}

fmi2Status fmi2DoStep(fmi2Component component, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{
    Instance* c = component;
    if (!allowed(c, S(STEPPING), "fmi2DoStep")) return ERROR;
    typedef fmi2Status (*F)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
    return after(c, FORWARD(c, F, "fmi2DoStep", t, h, noSetPrior), -1);
}

fmi2Status fmi2CancelStep(fmi2Component component)
{
    Instance* c = component;
    if (!allowed(c, S(STEPPING), "fmi2CancelStep")) return ERROR;
    return after(c, FORWARD0(c, fmi2Status (*)(fmi2Component), "fmi2CancelStep"), -1);
}

#define STATUS(Name, T)                                                                        \
    fmi2Status fmi2Get##Name##Status(fmi2Component component, const fmi2StatusKind s, T* value) \
    {                                                                                          \
        Instance* c = component;                                                               \
        if (!allowed(c, ANY_LIVE | S(FAILED), "fmi2Get" #Name "Status")) return ERROR;         \
        typedef fmi2Status (*F)(fmi2Component, const fmi2StatusKind, T*);                     \
        F f = (F)function("fmi2Get" #Name "Status");                                           \
        if (!f) return DISCARD;                                                                \
        return f(c->inner, s, value);                                                          \
    }
STATUS(, fmi2Status)
STATUS(Real, fmi2Real)
STATUS(Integer, fmi2Integer)
STATUS(Boolean, fmi2Boolean)
STATUS(String, fmi2String)
