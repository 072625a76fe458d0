/*
 * FMI 2.0 Co-Simulation status shim in front of pythonfmu's binary.
 *
 * pythonfmu 0.7.0 can only return fmi2Discard (do_step -> False) or fmi2Fatal (a Python
 * exception, after which it has released the Python instance).  The subsystem FMUs of this
 * project never raise; they record the error instead.  This shim is the FMU's binary
 * (binaries/linux64/<modelIdentifier>.so); it loads pythonfmu's library, renamed
 * "pythonfmu-export.so", from the same folder, forwards every FMI call, and after
 * fmi2ExitInitializationMode / fmi2DoStep reads the hidden status value reference
 * (STATUS_VR, see fmus/slave_base.py).  A recorded error is returned as fmi2Error and its
 * message (hidden string MESSAGE_VR) is passed to the master's logger, as FMI 2.0 requires.
 *
 * Build: cc -shared -fPIC -O2 -o <id>.so fmi2_status_shim.c -ldl -lpthread   (done by fmus/builder.py)
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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
typedef void* (*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void*);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define STATUS_VR 0x7FFFFFF0u
#define SHIM_VR 0x7FFFFFF1u
#define MESSAGE_VR 0x7FFFFFF2u

#define EXPORT __attribute__((visibility("default")))

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions callbacks;
    char* instance_name;
} Shim;

static void* lib = NULL;
static int live_instances = 0;
static pthread_mutex_t lib_mutex = PTHREAD_MUTEX_INITIALIZER;

/* pythonfmu's binary does not link libpython: it needs the host to provide the Python C API.
 * A Python host (fmpy, libcosimpy, ...) has it; a non-Python host must preload libpython
 * (LD_PRELOAD=.../libpython3.X.so).  If the runtime is present but not initialised, initialise
 * it here and never finalise it: pythonfmu would otherwise call Py_Finalize from a library
 * destructor at process exit, after which numpy/scipy's runtime libraries abort the process
 * ("free(): corrupted unsorted chunks" in libgfortran's exit handler). */
typedef int (*py_is_initialized_t)(void);
typedef void (*py_initialize_ex_t)(int);
typedef void* (*py_save_thread_t)(void);

static int ensure_python(void) {
    py_is_initialized_t is_initialized = (py_is_initialized_t)dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (is_initialized == NULL) {
        fprintf(stderr, "fmi2_status_shim: this process has no Python runtime; a non-Python host must preload "
                        "libpython (e.g. LD_PRELOAD=/path/to/libpython3.11.so.1.0), see the FMU documentation\n");
        return 0;
    }
    if (!is_initialized()) {
        py_initialize_ex_t initialize = (py_initialize_ex_t)dlsym(RTLD_DEFAULT, "Py_InitializeEx");
        py_save_thread_t save_thread = (py_save_thread_t)dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
        if (initialize == NULL || save_thread == NULL) return 0;
        initialize(0);
        save_thread(); /* release the GIL: pythonfmu takes it with PyGILState_Ensure per call */
    }
    return 1;
}

static void* sym(const char* name) {
    pthread_mutex_lock(&lib_mutex);
    if (lib == NULL) {
        if (!ensure_python()) { pthread_mutex_unlock(&lib_mutex); return NULL; }
        Dl_info info;
        char path[4096];
        if (!dladdr((void*)&sym, &info) || info.dli_fname == NULL) { pthread_mutex_unlock(&lib_mutex); return NULL; }
        strncpy(path, info.dli_fname, sizeof(path) - 64);
        path[sizeof(path) - 64] = '\0';
        char* slash = strrchr(path, '/');
        if (slash == NULL) { pthread_mutex_unlock(&lib_mutex); return NULL; }
        strcpy(slash + 1, "pythonfmu-export.so");
        lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        if (lib == NULL) {
            fprintf(stderr, "fmi2_status_shim: cannot load %s: %s\n", path, dlerror());
            pthread_mutex_unlock(&lib_mutex);
            return NULL;
        }
    }
    void* f = dlsym(lib, name);
    pthread_mutex_unlock(&lib_mutex);
    return f;
}

/* pythonfmu keeps its interpreter guard in a static std::shared_ptr<PyState> and resets it from
 * a library destructor (finalizePythonInterpreter).  The C++ library cannot really be unloaded
 * (unique symbols make dlclose a no-op), so that destructor runs at process exit, *after* the
 * exit handlers have destroyed the shared_ptr: it releases the freed control block again and
 * corrupts the heap ("free(): corrupted unsorted chunks" at exit; valgrind: invalid read in
 * finalizePythonInterpreter).  When the last instance is freed the shim therefore calls the
 * exported finalizePythonInterpreter itself, so the pointer is empty long before exit. */
typedef void (*finalize_t)(void);
static void instance_created(void) {
    pthread_mutex_lock(&lib_mutex);
    live_instances++;
    pthread_mutex_unlock(&lib_mutex);
}

static void instance_freed(void) {
    pthread_mutex_lock(&lib_mutex);
    if (--live_instances == 0 && lib != NULL) {
        finalize_t finalize = (finalize_t)dlsym(lib, "finalizePythonInterpreter");
        if (finalize) finalize(); /* interpreter stays up: the shim or the host initialised it */
        dlclose(lib);
        lib = NULL;
    }
    pthread_mutex_unlock(&lib_mutex);
}

/* Function pointers are looked up per call (not cached): the library may be reloaded. */
#define INNER(type, name) type name##_p = (type)sym(#name)

typedef fmi2Status (*getInteger_t)(fmi2Component, const fmi2ValueReference*, size_t, fmi2Integer*);
typedef fmi2Status (*setInteger_t)(fmi2Component, const fmi2ValueReference*, size_t, const fmi2Integer*);
typedef fmi2Status (*getString_t)(fmi2Component, const fmi2ValueReference*, size_t, fmi2String*);

static void announce_shim(Shim* s) {
    INNER(setInteger_t, fmi2SetInteger);
    const fmi2ValueReference vr = SHIM_VR;
    const fmi2Integer one = 1;
    if (fmi2SetInteger_p) fmi2SetInteger_p(s->inner, &vr, 1, &one);
}

/* Map a pythonfmu status to fmi2Error when the Python side recorded an error. */
static fmi2Status checked(Shim* s, fmi2Status status) {
    if (status == fmi2Fatal) return status;
    INNER(getInteger_t, fmi2GetInteger);
    INNER(getString_t, fmi2GetString);
    const fmi2ValueReference vr = STATUS_VR;
    fmi2Integer code = 0;
    if (fmi2GetInteger_p == NULL || fmi2GetInteger_p(s->inner, &vr, 1, &code) != fmi2OK) return status;
    if (code != fmi2Error) return status;
    const fmi2ValueReference mvr = MESSAGE_VR;
    fmi2String message = NULL;
    if (fmi2GetString_p && fmi2GetString_p(s->inner, &mvr, 1, &message) == fmi2OK && message && s->callbacks.logger)
        s->callbacks.logger(s->callbacks.componentEnvironment, s->instance_name, fmi2Error, "logStatusError", "%s", message);
    return fmi2Error;
}

#define S(c) ((Shim*)(c))

EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char* fmi2GetVersion(void) { return "2.0"; }

typedef fmi2Component (*instantiate_t)(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions*, fmi2Boolean, fmi2Boolean);
EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String guid, fmi2String resources,
                                     const fmi2CallbackFunctions* functions, fmi2Boolean visible, fmi2Boolean loggingOn) {
    INNER(instantiate_t, fmi2Instantiate);
    if (fmi2Instantiate_p == NULL) return NULL;
    fmi2Component inner = fmi2Instantiate_p(instanceName, fmuType, guid, resources, functions, visible, loggingOn);
    if (inner == NULL) return NULL;
    Shim* s = (Shim*)calloc(1, sizeof(Shim));
    if (s == NULL) return NULL;
    s->inner = inner;
    if (functions) s->callbacks = *functions;
    s->instance_name = strdup(instanceName ? instanceName : "");
    instance_created();
    announce_shim(s);
    return s;
}

typedef void (*free_t)(fmi2Component);
EXPORT void fmi2FreeInstance(fmi2Component c) {
    INNER(free_t, fmi2FreeInstance);
    if (c == NULL) return;
    if (fmi2FreeInstance_p) fmi2FreeInstance_p(S(c)->inner);
    free(S(c)->instance_name);
    free(c);
    instance_freed();
}

typedef fmi2Status (*debug_t)(fmi2Component, fmi2Boolean, size_t, const fmi2String*);
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    INNER(debug_t, fmi2SetDebugLogging);
    return fmi2SetDebugLogging_p(S(c)->inner, on, n, categories);
}

typedef fmi2Status (*setup_t)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start, fmi2Boolean stopDef, fmi2Real stop) {
    INNER(setup_t, fmi2SetupExperiment);
    return checked(S(c), fmi2SetupExperiment_p(S(c)->inner, tolDef, tol, start, stopDef, stop));
}

typedef fmi2Status (*plain_t)(fmi2Component);
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    INNER(plain_t, fmi2EnterInitializationMode);
    return checked(S(c), fmi2EnterInitializationMode_p(S(c)->inner));
}
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    INNER(plain_t, fmi2ExitInitializationMode);
    return checked(S(c), fmi2ExitInitializationMode_p(S(c)->inner));
}
EXPORT fmi2Status fmi2Terminate(fmi2Component c) {
    INNER(plain_t, fmi2Terminate);
    return fmi2Terminate_p(S(c)->inner);
}
EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    INNER(plain_t, fmi2Reset);
    fmi2Status status = fmi2Reset_p(S(c)->inner);
    if (status == fmi2OK) announce_shim(S(c)); /* pythonfmu re-creates the Python object */
    return status;
}

#define GETSET(Kind, T)                                                                                        \
    typedef fmi2Status (*get##Kind##_f)(fmi2Component, const fmi2ValueReference*, size_t, T*);                 \
    typedef fmi2Status (*set##Kind##_f)(fmi2Component, const fmi2ValueReference*, size_t, const T*);           \
    EXPORT fmi2Status fmi2Get##Kind(fmi2Component c, const fmi2ValueReference vr[], size_t n, T value[]) {     \
        INNER(get##Kind##_f, fmi2Get##Kind);                                                                   \
        return fmi2Get##Kind##_p(S(c)->inner, vr, n, value);                                                   \
    }                                                                                                          \
    EXPORT fmi2Status fmi2Set##Kind(fmi2Component c, const fmi2ValueReference vr[], size_t n, const T value[]) { \
        INNER(set##Kind##_f, fmi2Set##Kind);                                                                   \
        return fmi2Set##Kind##_p(S(c)->inner, vr, n, value);                                                   \
    }
GETSET(Real, fmi2Real)
GETSET(Integer, fmi2Integer)
GETSET(Boolean, fmi2Boolean)
GETSET(String, fmi2String)

typedef fmi2Status (*getstate_t)(fmi2Component, fmi2FMUstate*);
typedef fmi2Status (*setstate_t)(fmi2Component, fmi2FMUstate);
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* state) {
    INNER(getstate_t, fmi2GetFMUstate);
    return checked(S(c), fmi2GetFMUstate_p(S(c)->inner, state));
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    INNER(setstate_t, fmi2SetFMUstate);
    return checked(S(c), fmi2SetFMUstate_p(S(c)->inner, state));
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* state) {
    INNER(getstate_t, fmi2FreeFMUstate);
    return fmi2FreeFMUstate_p(S(c)->inner, state);
}
typedef fmi2Status (*statesize_t)(fmi2Component, fmi2FMUstate, size_t*);
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t* size) {
    INNER(statesize_t, fmi2SerializedFMUstateSize);
    return fmi2SerializedFMUstateSize_p(S(c)->inner, state, size);
}
typedef fmi2Status (*serialize_t)(fmi2Component, fmi2FMUstate, fmi2Byte*, size_t);
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    INNER(serialize_t, fmi2SerializeFMUstate);
    return fmi2SerializeFMUstate_p(S(c)->inner, state, bytes, size);
}
typedef fmi2Status (*deserialize_t)(fmi2Component, const fmi2Byte*, size_t, fmi2FMUstate*);
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate* state) {
    INNER(deserialize_t, fmi2DeSerializeFMUstate);
    return fmi2DeSerializeFMUstate_p(S(c)->inner, bytes, size, state);
}

typedef fmi2Status (*dirder_t)(fmi2Component, const fmi2ValueReference*, size_t, const fmi2ValueReference*, size_t, const fmi2Real*, fmi2Real*);
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz,
                                               const fmi2Real dv[], fmi2Real dz[]) {
    INNER(dirder_t, fmi2GetDirectionalDerivative);
    return fmi2GetDirectionalDerivative_p(S(c)->inner, u, nu, z, nz, dv, dz);
}
typedef fmi2Status (*inder_t)(fmi2Component, const fmi2ValueReference*, size_t, const fmi2Integer*, const fmi2Real*);
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], const fmi2Real value[]) {
    INNER(inder_t, fmi2SetRealInputDerivatives);
    return fmi2SetRealInputDerivatives_p(S(c)->inner, vr, n, order, value);
}
typedef fmi2Status (*outder_t)(fmi2Component, const fmi2ValueReference*, size_t, const fmi2Integer*, fmi2Real*);
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], fmi2Real value[]) {
    INNER(outder_t, fmi2GetRealOutputDerivatives);
    return fmi2GetRealOutputDerivatives_p(S(c)->inner, vr, n, order, value);
}

typedef fmi2Status (*dostep_t)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    INNER(dostep_t, fmi2DoStep);
    const fmi2Status status = fmi2DoStep_p(S(c)->inner, t, h, noSetPrior);
    /* The slaves' do_step returns False (-> not fmi2OK) whenever they record an error, so an
     * fmi2OK step needs no status query (saves one fmi2GetInteger round trip per step). */
    if (status == fmi2OK) return status;
    return checked(S(c), status);
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) {
    INNER(plain_t, fmi2CancelStep);
    return fmi2CancelStep_p(S(c)->inner);
}

typedef fmi2Status (*status_t)(fmi2Component, const fmi2StatusKind, fmi2Status*);
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value) {
    INNER(status_t, fmi2GetStatus);
    return fmi2GetStatus_p(S(c)->inner, s, value);
}
typedef fmi2Status (*rstatus_t)(fmi2Component, const fmi2StatusKind, fmi2Real*);
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value) {
    INNER(rstatus_t, fmi2GetRealStatus);
    return fmi2GetRealStatus_p(S(c)->inner, s, value);
}
typedef fmi2Status (*istatus_t)(fmi2Component, const fmi2StatusKind, fmi2Integer*);
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* value) {
    INNER(istatus_t, fmi2GetIntegerStatus);
    return fmi2GetIntegerStatus_p(S(c)->inner, s, value);
}
typedef fmi2Status (*bstatus_t)(fmi2Component, const fmi2StatusKind, fmi2Boolean*);
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value) {
    INNER(bstatus_t, fmi2GetBooleanStatus);
    return fmi2GetBooleanStatus_p(S(c)->inner, s, value);
}
typedef fmi2Status (*sstatus_t)(fmi2Component, const fmi2StatusKind, fmi2String*);
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* value) {
    INNER(sstatus_t, fmi2GetStringStatus);
    return fmi2GetStringStatus_p(S(c)->inner, s, value);
}
