/*
 * FMI 2.0 status shim around pythonfmu's export library.
 *
 * pythonfmu maps a Python exception to fmi2Fatal (and then frees the Python
 * instance) and a do_step() that returns False to fmi2Discard; it offers no
 * way to return fmi2Error.  The FMUs of this project report bad input the way
 * the FMI standard asks for it: a log message with status fmi2Error, and
 * fmi2Error returned from the call.  This library is the FMU's binary; it
 * loads pythonfmu's library (shipped beside it as INNER_NAME), forwards every
 * call, and watches the log: a call during which the slave logged a message
 * of status fmi2Error or worse returns at least fmi2Error.  pythonfmu drops
 * every message while debug logging is off, so the inner instance always
 * logs and the shim passes on what the host asked for: messages of status
 * fmi2Warning and worse always, the others only with debug logging on.
 *
 * It costs one indirect call per FMI function and nothing else.  The same source builds
 * the linux64 binary (dlopen) and the win64 one (LoadLibrary, cross-compiled with mingw-w64).
 */
#if !defined(_WIN32)
#define _GNU_SOURCE
#include <dlfcn.h>
#else
#include <windows.h>
#endif
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "hs_fmi2_log.h"

/* the value reference on which the Python glue checks serialised bytes (slave.py) */
#define STATE_CHECK_VR 0xFFFFFFFEu

#ifndef INNER_NAME
#if defined(_WIN32)
#define INNER_NAME "pythonfmu-export.dll"
#else
#define INNER_NAME "pythonfmu-export.so"
#endif
#endif

typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *freeInstance;
    fmi2SetDebugLoggingTYPE *setDebugLogging;
    fmi2SetupExperimentTYPE *setupExperiment;
    fmi2EnterInitializationModeTYPE *enterInitializationMode;
    fmi2ExitInitializationModeTYPE *exitInitializationMode;
    fmi2TerminateTYPE *terminate;
    fmi2ResetTYPE *reset;
    fmi2GetRealTYPE *getReal;
    fmi2GetIntegerTYPE *getInteger;
    fmi2GetBooleanTYPE *getBoolean;
    fmi2GetStringTYPE *getString;
    fmi2SetRealTYPE *setReal;
    fmi2SetIntegerTYPE *setInteger;
    fmi2SetBooleanTYPE *setBoolean;
    fmi2SetStringTYPE *setString;
    fmi2GetFMUstateTYPE *getFMUstate;
    fmi2SetFMUstateTYPE *setFMUstate;
    fmi2FreeFMUstateTYPE *freeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *serializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *serializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *deSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE *getDirectionalDerivative;
    fmi2SetRealInputDerivativesTYPE *setRealInputDerivatives;
    fmi2GetRealOutputDerivativesTYPE *getRealOutputDerivatives;
    fmi2DoStepTYPE *doStep;
    fmi2CancelStepTYPE *cancelStep;
    fmi2GetStatusTYPE *getStatus;
    fmi2GetRealStatusTYPE *getRealStatus;
    fmi2GetIntegerStatusTYPE *getIntegerStatus;
    fmi2GetBooleanStatusTYPE *getBooleanStatus;
    fmi2GetStringStatusTYPE *getStringStatus;
} Inner;

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions callbacks; /* handed to the inner library */
    fmi2CallbackLogger outer_logger;
    fmi2ComponentEnvironment outer_env;
    int debug_logging;
    int error_logged;
    char name[128];
} Shim;

static Inner api;
#if defined(_WIN32)
static HMODULE library = NULL;
#define SYMBOL(name) ((void *)GetProcAddress(library, name))
#else
static void *library = NULL;
#define SYMBOL(name) dlsym(library, name)
#endif
/* why the inner library did not load, for the host's log */
static char load_error[1024] = "";
static int instances = 0; /* the inner library is closed with the last instance, as a host would close it */

static void *load(const char *name)
{
    void *f = SYMBOL(name);
    if (f == NULL) {
        fprintf(stderr, "status shim: %s missing in %s\n", name, INNER_NAME);
    }
    return f;
}

static int open_inner(void)
{
    char path[4096];
    size_t dir_len;

    if (library != NULL) return 1;
#if defined(_WIN32)
    HMODULE self = NULL;
    if (!GetModuleHandleExA(GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS | GET_MODULE_HANDLE_EX_FLAG_UNCHANGED_REFCOUNT,
                            (LPCSTR)&open_inner, &self)) return 0;
    DWORD n = GetModuleFileNameA(self, path, sizeof(path));
    if (n == 0 || n >= sizeof(path)) return 0;
    char *slash = strrchr(path, '\\');
    dir_len = slash ? (size_t)(slash - path + 1) : 0;
    if (dir_len + strlen(INNER_NAME) + 1 > sizeof(path)) return 0;
    strcpy(path + dir_len, INNER_NAME);
    library = LoadLibraryA(path);
    if (library == NULL) {
        snprintf(load_error, sizeof load_error, "LoadLibrary(%s) failed with error %lu", path,
                 (unsigned long)GetLastError());
        return 0;
    }
#else
    Dl_info info;
    const char *slash;
    if (dladdr((void *)&open_inner, &info) == 0 || info.dli_fname == NULL) return 0;
    slash = strrchr(info.dli_fname, '/');
    dir_len = slash ? (size_t)(slash - info.dli_fname + 1) : 0;
    if (dir_len + strlen(INNER_NAME) + 1 > sizeof(path)) return 0;
    memcpy(path, info.dli_fname, dir_len);
    strcpy(path + dir_len, INNER_NAME);
    library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (library == NULL) {
        const char *why = dlerror();
        snprintf(load_error, sizeof load_error, "%s", why ? why : "dlopen failed");
        return 0;
    }
#endif
#define LOAD(field, symbol) api.field = (symbol##TYPE *)load(#symbol)
    LOAD(instantiate, fmi2Instantiate);
    LOAD(freeInstance, fmi2FreeInstance);
    LOAD(setDebugLogging, fmi2SetDebugLogging);
    LOAD(setupExperiment, fmi2SetupExperiment);
    LOAD(enterInitializationMode, fmi2EnterInitializationMode);
    LOAD(exitInitializationMode, fmi2ExitInitializationMode);
    LOAD(terminate, fmi2Terminate);
    LOAD(reset, fmi2Reset);
    LOAD(getReal, fmi2GetReal);
    LOAD(getInteger, fmi2GetInteger);
    LOAD(getBoolean, fmi2GetBoolean);
    LOAD(getString, fmi2GetString);
    LOAD(setReal, fmi2SetReal);
    LOAD(setInteger, fmi2SetInteger);
    LOAD(setBoolean, fmi2SetBoolean);
    LOAD(setString, fmi2SetString);
    LOAD(getFMUstate, fmi2GetFMUstate);
    LOAD(setFMUstate, fmi2SetFMUstate);
    LOAD(freeFMUstate, fmi2FreeFMUstate);
    LOAD(serializedFMUstateSize, fmi2SerializedFMUstateSize);
    LOAD(serializeFMUstate, fmi2SerializeFMUstate);
    LOAD(deSerializeFMUstate, fmi2DeSerializeFMUstate);
    LOAD(getDirectionalDerivative, fmi2GetDirectionalDerivative);
    LOAD(setRealInputDerivatives, fmi2SetRealInputDerivatives);
    LOAD(getRealOutputDerivatives, fmi2GetRealOutputDerivatives);
    LOAD(doStep, fmi2DoStep);
    LOAD(cancelStep, fmi2CancelStep);
    LOAD(getStatus, fmi2GetStatus);
    LOAD(getRealStatus, fmi2GetRealStatus);
    LOAD(getIntegerStatus, fmi2GetIntegerStatus);
    LOAD(getBooleanStatus, fmi2GetBooleanStatus);
    LOAD(getStringStatus, fmi2GetStringStatus);
#undef LOAD
    return api.instantiate != NULL && api.doStep != NULL;
}

/* The inner library logs through this; it passes the message on formatted. */
static void shim_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...)
{
    Shim *s = (Shim *)env;
    char text[4096];
    va_list args;

    char escaped[2 * sizeof(text)];
    size_t j = 0;

    va_start(args, message);
    vsnprintf(text, sizeof(text), message ? message : "", args);
    va_end(args);
    /* the host's logger takes the message as a printf format: formatted text, its '%' written "%%" */
    for (const char *p = text; *p != '\0' && j + 2 < sizeof(escaped); p++) {
        escaped[j++] = *p;
        if (*p == '%') escaped[j++] = '%';
    }
    escaped[j] = '\0';
    if (status >= fmi2Error) s->error_logged = 1;
    if (s->outer_logger && (s->debug_logging || status >= fmi2Warning))
        s->outer_logger(s->outer_env, name, status, category, escaped);
}

/* What the shim refuses itself, before pythonfmu sees it (a null pointer it would follow, a buffer too short):
   fmi2Error with a message naming the instance and the call. */
static fmi2Status refuse(Shim *s, const char *function, const char *why)
{
    hs_fmi2_log_text(s->outer_logger, s->outer_env, s->name, fmi2Error, "logStatusError", "%s: %s refused: %s", s->name,
             function, why);
    return fmi2Error;
}

static fmi2Status settle(Shim *s, fmi2Status status)
{
    if (s->error_logged && status < fmi2Error) return fmi2Error;
    return status;
}

#define SHIM ((Shim *)c)
#define FORWARD(call) \
    do { \
        if (c == NULL) return fmi2Error; \
        SHIM->error_logged = 0; \
        return settle(SHIM, api.call); \
    } while (0)
/* n values asked with a null array: refused before pythonfmu would read it */
#define ARRAYS(function, n, vr, value) \
    do { \
        if (c == NULL) return fmi2Error; \
        if ((n) > 0 && ((vr) == NULL || (value) == NULL)) \
            return refuse(SHIM, function, (vr) == NULL ? "a null array of value references" : "a null array of values"); \
    } while (0)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

/* this FMU's GUID: shim_guid.c, compiled with each model's; the shim's own object is then one per platform,
   shared by every model's FMU */
extern const char hs_shim_guid[];

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Shim *s;
    /* the modelDescription and the binary must be of one build (pythonfmu's library does not check) */
    if (fmuGUID == NULL || strcmp(fmuGUID, hs_shim_guid) != 0) {
        if (functions)
            hs_fmi2_log_text(functions->logger, functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                     "%s: fmi2Instantiate: the GUID %s is not this FMU's (%s): the modelDescription.xml and the binary "
                     "come from different builds", instanceName ? instanceName : "", fmuGUID ? fmuGUID : "(null)",
                     hs_shim_guid);
        return NULL;
    }
    if (functions == NULL) return NULL;
    if (!open_inner()) {
        if (functions)
            hs_fmi2_log_text(functions->logger, functions->componentEnvironment, instanceName, fmi2Fatal, "logStatusFatal",
                              "cannot load " INNER_NAME " beside the FMU's binary (%s). This is a pythonfmu FMU: its "
                              "code runs in a Python 3 interpreter with numpy, which the host process must provide "
                              "(libpython loaded, e.g. LD_PRELOAD of libpython3.so, and numpy on PYTHONPATH). For an "
                              "FMI tool without Python, use the native FMUs (build/fmus-native).", load_error);
        return NULL;
    }
    s = (Shim *)calloc(1, sizeof(Shim));
    if (s == NULL) return NULL;
    s->callbacks = *functions;
    s->outer_logger = functions->logger;
    s->outer_env = functions->componentEnvironment;
    s->callbacks.logger = shim_logger;
    s->callbacks.componentEnvironment = s;
    s->debug_logging = loggingOn == fmi2True;
    snprintf(s->name, sizeof s->name, "%s", instanceName ? instanceName : "");
    s->inner = api.instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &s->callbacks, visible,
                               fmi2True);
    if (s->inner == NULL) {
        free(s);
        return NULL;
    }
    instances++;
    return (fmi2Component)s;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (c == NULL) return;
    api.freeInstance(SHIM->inner);
    free(c);
    /* pythonfmu releases its Python state in a library destructor, which at
       process exit runs after the state's own static destructor and frees
       it twice (a heap corruption seen as an abort at exit).  Releasing it
       with the last instance leaves both destructors nothing to do; the
       next fmi2Instantiate creates a new one. */
    if (--instances == 0 && library != NULL) {
        void (*release)(void) = (void (*)(void))SYMBOL("finalizePythonInterpreter");
        if (release != NULL) release();
    }
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    if (c == NULL) return fmi2Error;
    SHIM->debug_logging = loggingOn == fmi2True;
    FORWARD(setDebugLogging(SHIM->inner, fmi2True, nCategories, categories));
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    FORWARD(setupExperiment(SHIM->inner, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { FORWARD(enterInitializationMode(SHIM->inner)); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { FORWARD(exitInitializationMode(SHIM->inner)); }
fmi2Status fmi2Terminate(fmi2Component c) { FORWARD(terminate(SHIM->inner)); }
fmi2Status fmi2Reset(fmi2Component c) { FORWARD(reset(SHIM->inner)); }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    ARRAYS("fmi2GetReal", nvr, vr, value);
    FORWARD(getReal(SHIM->inner, vr, nvr, value));
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    ARRAYS("fmi2GetInteger", nvr, vr, value);
    FORWARD(getInteger(SHIM->inner, vr, nvr, value));
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    ARRAYS("fmi2GetBoolean", nvr, vr, value);
    FORWARD(getBoolean(SHIM->inner, vr, nvr, value));
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    ARRAYS("fmi2GetString", nvr, vr, value);
    FORWARD(getString(SHIM->inner, vr, nvr, value));
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    ARRAYS("fmi2SetReal", nvr, vr, value);
    FORWARD(setReal(SHIM->inner, vr, nvr, value));
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    ARRAYS("fmi2SetInteger", nvr, vr, value);
    FORWARD(setInteger(SHIM->inner, vr, nvr, value));
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    ARRAYS("fmi2SetBoolean", nvr, vr, value);
    FORWARD(setBoolean(SHIM->inner, vr, nvr, value));
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    ARRAYS("fmi2SetString", nvr, vr, value);
    FORWARD(setString(SHIM->inner, vr, nvr, value));
}

/* FMU states: pythonfmu's (a Python object behind the pointer) wrapped with a tag of this library, so that a
   pointer that is no state of this FMU (of another FMU, freed, or not a state at all) is refused before
   pythonfmu would take it for a Python object */
#define STATE_TAG 0x7473796Eu /* "nyst" */
static const char state_owner = 0; /* its address is this library's: the FMU's own */
typedef struct {
    unsigned int tag;
    const void *owner;
    fmi2FMUstate inner;
} ShimState;

static ShimState *state_of(Shim *s, fmi2FMUstate state, const char *function)
{
    ShimState *w = (ShimState *)state;
    if (w == NULL) {
        refuse(s, function, "the state is a null pointer");
        return NULL;
    }
    if (w->tag != STATE_TAG || w->owner != &state_owner) {
        refuse(s, function, "the pointer is not an FMU state of this FMU (of another FMU, freed, or not a state)");
        return NULL;
    }
    return w;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    ShimState *w;
    fmi2Status status;
    if (c == NULL) return fmi2Error;
    if (state == NULL) return refuse(SHIM, "fmi2GetFMUstate", "the state's address is null");
    if (*state != NULL) {
        w = state_of(SHIM, *state, "fmi2GetFMUstate");
        if (w == NULL) return fmi2Error;
    } else {
        w = (ShimState *)calloc(1, sizeof(ShimState));
        if (w == NULL) return refuse(SHIM, "fmi2GetFMUstate", "no memory for the state");
        w->tag = STATE_TAG;
        w->owner = &state_owner;
    }
    SHIM->error_logged = 0;
    status = settle(SHIM, api.getFMUstate(SHIM->inner, &w->inner));
    if (status > fmi2Warning && *state == NULL) {
        free(w);
        return status;
    }
    *state = w;
    return status;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    ShimState *w;
    if (c == NULL) return fmi2Error;
    w = state_of(SHIM, state, "fmi2SetFMUstate");
    if (w == NULL) return fmi2Error;
    FORWARD(setFMUstate(SHIM->inner, w->inner));
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    ShimState *w;
    fmi2Status status;
    if (c == NULL) return fmi2Error;
    if (state == NULL || *state == NULL) return fmi2OK;  /* nothing to free */
    w = state_of(SHIM, *state, "fmi2FreeFMUstate");
    if (w == NULL) return fmi2Error;
    SHIM->error_logged = 0;
    status = settle(SHIM, api.freeFMUstate(SHIM->inner, &w->inner));
    w->tag = 0;
    free(w);
    *state = NULL;
    return status;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    ShimState *w;
    if (c == NULL) return fmi2Error;
    w = state_of(SHIM, state, "fmi2SerializedFMUstateSize");
    if (w == NULL) return fmi2Error;
    if (size == NULL) return refuse(SHIM, "fmi2SerializedFMUstateSize", "size is a null pointer");
    FORWARD(serializedFMUstateSize(SHIM->inner, w->inner, size));
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    ShimState *w;
    size_t needed = 0;
    char why[160];
    if (c == NULL) return fmi2Error;
    w = state_of(SHIM, state, "fmi2SerializeFMUstate");
    if (w == NULL) return fmi2Error;
    if (bytes == NULL) return refuse(SHIM, "fmi2SerializeFMUstate", "the buffer is a null pointer");
    /* pythonfmu writes what fits and says fmi2OK: a buffer shorter than the state is refused here */
    SHIM->error_logged = 0;
    if (settle(SHIM, api.serializedFMUstateSize(SHIM->inner, w->inner, &needed)) > fmi2Warning) return fmi2Error;
    if (size < needed) {
        snprintf(why, sizeof why, "%lu bytes are too few (the state needs %lu)", (unsigned long)size,
                 (unsigned long)needed);
        return refuse(SHIM, "fmi2SerializeFMUstate", why);
    }
    FORWARD(serializeFMUstate(SHIM->inner, w->inner, bytes, size));
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    ShimState *w;
    fmi2Status status;
    if (c == NULL) return fmi2Error;
    if (bytes == NULL || state == NULL)
        return refuse(SHIM, "fmi2DeSerializeFMUstate", bytes == NULL ? "the bytes are a null pointer"
                                                                     : "the state's address is null");
    /* pythonfmu deserialises on the class, where no instance can refuse the bytes with fmi2Error: this instance's
       Python glue checks them first, handed over as hexadecimal text on a value reference no variable has
       (slave.py, STATE_CHECK_VR), and logs why it refuses them */
    if (size > ((size_t)64 << 20)) return refuse(SHIM, "fmi2DeSerializeFMUstate", "the bytes are no state (over 64 MB)");
    {
        static const char hex[] = "0123456789abcdef";
        const fmi2ValueReference vr = STATE_CHECK_VR;
        char *text = (char *)malloc(2 * size + 1);
        fmi2String values[1];
        if (text == NULL) return refuse(SHIM, "fmi2DeSerializeFMUstate", "no memory to check the bytes");
        for (size_t i = 0; i < size; i++) {
            text[2 * i] = hex[((unsigned char)bytes[i]) >> 4];
            text[2 * i + 1] = hex[((unsigned char)bytes[i]) & 15];
        }
        text[2 * size] = '\0';
        values[0] = text;
        SHIM->error_logged = 0;
        status = settle(SHIM, api.setString(SHIM->inner, &vr, 1, values));
        free(text);
        if (status > fmi2Warning) return fmi2Error;
    }
    w = (ShimState *)calloc(1, sizeof(ShimState));
    if (w == NULL) return refuse(SHIM, "fmi2DeSerializeFMUstate", "no memory for the state");
    w->tag = STATE_TAG;
    w->owner = &state_owner;
    SHIM->error_logged = 0;
    status = settle(SHIM, api.deSerializeFMUstate(SHIM->inner, bytes, size, &w->inner));
    if (status > fmi2Warning) {
        free(w);
        return status;
    }
    *state = w;
    return status;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    FORWARD(getDirectionalDerivative(SHIM->inner, vUnknown, nUnknown, vKnown, nKnown, dvKnown, dvUnknown));
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    FORWARD(setRealInputDerivatives(SHIM->inner, vr, nvr, order, value));
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    FORWARD(getRealOutputDerivatives(SHIM->inner, vr, nvr, order, value));
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    FORWARD(doStep(SHIM->inner, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint));
}
fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD(cancelStep(SHIM->inner)); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    FORWARD(getStatus(SHIM->inner, s, value));
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    FORWARD(getRealStatus(SHIM->inner, s, value));
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    FORWARD(getIntegerStatus(SHIM->inner, s, value));
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    FORWARD(getBooleanStatus(SHIM->inner, s, value));
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    FORWARD(getStringStatus(SHIM->inner, s, value));
}
