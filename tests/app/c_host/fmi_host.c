/*
 * A minimal FMI 2.0 co-simulation importer in C, for the tests: it loads an unpacked
 * FMU's binary with dlopen, runs it for a fixed number of steps at its start values
 * and prints the time and the Real variables asked for, one line per communication
 * point, with 17 significant digits.
 *
 *   fmi_host UNZIPPED_DIR MODEL_IDENTIFIER GUID STEPS STEP_SIZE VR...
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef void* Component;
typedef struct {
    void (*logger)(void*, const char*, int, const char*, const char*, ...);
    void* (*allocate)(size_t, size_t);
    void (*release)(void*);
    void (*step_finished)(void*, int);
    void* environment;
} Callbacks;

static void logger(void* env, const char* name, int status, const char* category, const char* message, ...)
{
    va_list args;
    (void)env; (void)category;
    va_start(args, message);
    fprintf(stderr, "[%s status %d] ", name, status);
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

static void* need(void* library, const char* name)
{
    void* f = dlsym(library, name);
    if (!f) {
        fprintf(stderr, "missing %s\n", name);
        exit(3);
    }
    return f;
}

int main(int argc, char** argv)
{
    if (argc < 7) {
        fprintf(stderr, "usage: fmi_host DIR MODEL_IDENTIFIER GUID STEPS STEP_SIZE VR...\n");
        return 2;
    }
    char path[4096], uri[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    void* library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "dlopen failed: %s\n", dlerror());
        return 1;
    }
    Component (*instantiate)(const char*, int, const char*, const char*, const Callbacks*, int, int) =
        need(library, "fmi2Instantiate");
    int (*setup)(Component, int, double, double, int, double) = need(library, "fmi2SetupExperiment");
    int (*enter)(Component) = need(library, "fmi2EnterInitializationMode");
    int (*leave)(Component) = need(library, "fmi2ExitInitializationMode");
    int (*step)(Component, double, double, int) = need(library, "fmi2DoStep");
    int (*get)(Component, const unsigned*, size_t, double*) = need(library, "fmi2GetReal");
    int (*terminate)(Component) = need(library, "fmi2Terminate");
    void (*release)(Component) = need(library, "fmi2FreeInstance");

    Callbacks callbacks = {logger, calloc, free, NULL, NULL};
    Component c = instantiate("c_host", 1, argv[3], uri, &callbacks, 0, 1);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 1;
    }
    int steps = atoi(argv[4]);
    double h = atof(argv[5]);
    size_t n = (size_t)(argc - 6);
    unsigned* vr = calloc(n, sizeof(unsigned));
    double* values = calloc(n, sizeof(double));
    for (size_t i = 0; i < n; i++) vr[i] = (unsigned)strtoul(argv[6 + i], NULL, 10);

    if (setup(c, 0, 0.0, 0.0, 0, 0.0) > 1 || enter(c) > 1 || leave(c) > 1) {
        fprintf(stderr, "initialization failed\n");
        return 1;
    }
    for (int k = 0; k <= steps; k++) {
        if (get(c, vr, n, values) > 1) {
            fprintf(stderr, "fmi2GetReal failed\n");
            return 1;
        }
        printf("%.17g", k * h);
        for (size_t i = 0; i < n; i++) printf(",%.17g", values[i]);
        printf("\n");
        if (k < steps && step(c, k * h, (k + 1) * h - k * h, 1) > 1) {
            fprintf(stderr, "fmi2DoStep failed\n");
            return 1;
        }
    }
    /* a call in the wrong state must be refused, not crash */
    int late = step(c, steps * h, h, 1);
    terminate(c);
    int after = step(c, steps * h, h, 1);
    fprintf(stderr, "doStep after terminate: %d, %d\n", late, after);
    release(c);
    free(vr);
    free(values);
    return 0;
}
