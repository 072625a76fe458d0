/* Minimal non-Python FMI 2.0 CS host: loads an unzipped FMU's binary, runs N steps of
 * fmi2DoStep and prints one Real output per step.  Used by tests/test_fmu_native_host.py and
 * docs/using_fmus.md to show the libpython preload a non-Python host needs.
 * usage: c_host <unzipped-fmu-dir> <modelIdentifier> <guid> <output-vr> <steps> <dt>
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef void* fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef int fmi2Status;
typedef struct {
    void (*logger)(void*, const char*, int, const char*, const char*, ...);
    void* (*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void*);
    void (*stepFinished)(void*, int);
    void* componentEnvironment;
} fmi2CallbackFunctions;

static void logger(void* env, const char* name, int status, const char* category, const char* message, ...) {
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s status=%d] ", name, status);
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

#define LOAD(T, name) T name = (T)dlsym(lib, #name); if (!name) { fprintf(stderr, "missing %s\n", #name); return 2; }

int main(int argc, char** argv) {
    if (argc != 7) { fprintf(stderr, "usage: %s dir id guid vr steps dt\n", argv[0]); return 2; }
    char path[4096], uri[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    void* lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 2; }
    typedef fmi2Component (*inst_t)(const char*, int, const char*, const char*, const fmi2CallbackFunctions*, int, int);
    typedef fmi2Status (*setup_t)(fmi2Component, int, double, double, int, double);
    typedef fmi2Status (*plain_t)(fmi2Component);
    typedef fmi2Status (*step_t)(fmi2Component, double, double, int);
    typedef fmi2Status (*getr_t)(fmi2Component, const fmi2ValueReference*, size_t, double*);
    typedef void (*free_t)(fmi2Component);
    LOAD(inst_t, fmi2Instantiate) LOAD(setup_t, fmi2SetupExperiment) LOAD(plain_t, fmi2EnterInitializationMode)
    LOAD(plain_t, fmi2ExitInitializationMode) LOAD(step_t, fmi2DoStep) LOAD(getr_t, fmi2GetReal)
    LOAD(plain_t, fmi2Terminate) LOAD(free_t, fmi2FreeInstance)
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("c_host", 1, argv[3], uri, &cb, 0, 0);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 3; }
    if (fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) || fmi2EnterInitializationMode(c) || fmi2ExitInitializationMode(c)) return 4;
    fmi2ValueReference vr = (fmi2ValueReference)atoi(argv[4]);
    int n = atoi(argv[5]);
    double dt = atof(argv[6]), t = 0.0, y = 0.0;
    for (int k = 0; k < n; k++, t += dt) {
        fmi2Status s = fmi2DoStep(c, t, dt, 1);
        if (s != 0) { fprintf(stderr, "fmi2DoStep returned %d\n", s); return 5; }
        fmi2GetReal(c, &vr, 1, &y);
        printf("%.17g %.17g\n", t + dt, y);
    }
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    return 0;
}
