/*
 * FMI 3.0 glue of the native FMUs, co-simulation and (for a model that offers it) Model Exchange,
 * shared by all of them, beside the FMI 2.0
 * glue (fmi2.c) over the same component layer (hs_component.h).  What is FMI 3's own:
 *
 * - the instantiation token (the FMI 2 set's GUID) and the log callback, which takes the
 *   message as it is (no printf format: the core's "%%" become '%' again) and has no
 *   instance name (the core names the instance in the text);
 * - typed access: Float64 for the Reals, Int32 for the Integers, Int64 for the
 *   Enumerations (as the standard has it), every other type refused by name;
 * - the independent variable time, value reference TIME_VR (after the model's), read-only, and for
 *   a model with Model Exchange its event indicators, the variables after time (FMI 3 declares them
 *   as variables);
 * - Model Exchange for a model that offers it (hs_model.exchange), over the core's hs_me_* functions;
 * - fmi3DoStep's out-arguments (no events, never an early return);
 * - the core names the FMI 2 functions in its messages: forward() names their FMI 3
 *   counterparts instead (a table below), so that a user reads the call they made.
 *
 * The FMU's list of models (models.c) names its one model and its instantiation token.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "hs_component.h"
#include "hs_fmu_state.h"

extern const char hs_fmu_guid[];
extern const hs_model *hs_fmu_model(void);

typedef struct {
    hs_instance *core;
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment env;
    int scheduled;            /* instantiated for Scheduled Execution: activated by its sample clock */
    int interval_reported;    /* fmi3GetIntervalDecimal has told the clock's interval since initialisation */
    const char *call;         /* the fmi3 function running: its name heads the core's messages */
} fmu;

#define CORE(c) (((fmu *)(c))->core)
/* a call on a null instance: nothing to log to, an error all the same; else the call is named for the messages */
#define GUARD(c)                              \
    do {                                      \
        if ((c) == NULL) return fmi3Error;    \
        ((fmu *)(c))->call = __func__;        \
    } while (0)
/* the value reference of the independent variable time: after every variable of the model; then the event
   indicators of a model with Model Exchange */
#define TIME_VR(c) ((fmi3ValueReference)hs_model_of(CORE(c))->n_variables)
/* a sampled model's clock (Scheduled Execution): after time; it ticks every T_s from the start time */
#define CLOCK_VR(c) ((fmi3ValueReference)hs_model_of(CORE(c))->n_variables + 1)
#define N_INDICATORS(c) (hs_model_of(CORE(c))->exchange != NULL ? hs_model_of(CORE(c))->exchange->n_event_indicators : 0)
/* variables no bigger than this many event indicators */
#define MAX_INDICATORS 64

/* the core's message (every '%' written "%%") as FMI 3 takes it: plain text.  It names the operation ("Plant: step
   refused: ..."); the function called is put after the instance ("Plant: fmi3DoStep: step refused: ..."; a
   Scheduled Execution instance's steps are its activations), unless the message names it already. */
static void forward(void *env, const char *instance, int status, const char *category, const char *message)
{
    const fmu *f = (const fmu *)env;
    const size_t n = strlen(instance);
    char text[4096];
    size_t j = 0;
    const char *p = message;
    if (f->logger == NULL) return;
    if (f->call != NULL && strncmp(message, instance, n) == 0 && strncmp(message + n, ": ", 2) == 0 &&
        strncmp(message + n + 2, f->call, strlen(f->call)) != 0) {
        j = (size_t)snprintf(text, sizeof text, "%.*s: %s: ", (int)n, message, f->call);
        if (j >= sizeof text) j = sizeof text - 1;
        p = message + n + 2;
    }
    for (; *p != '\0' && j + 1 < sizeof text; p++) {
        text[j++] = *p;
        if (p[0] == '%' && p[1] == '%') p++;
    }
    text[j] = '\0';
    f->logger(f->env, (fmi3Status)status, category, text);
}

/* a message before there is an instance to log it: formatted text to the host's callback */
static void log_text(fmi3LogMessageCallback logger, fmi3InstanceEnvironment env, const char *format, ...)
{
    char text[2048];
    va_list args;
    if (logger == NULL) return;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    logger(env, fmi3Error, "logStatusError", text);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    GUARD(c);
    (void)nCategories, (void)categories;
    return (fmi3Status)hs_set_debug_logging(CORE(c), loggingOn);
}

/* exchange: 1 Model Exchange, 2 Scheduled Execution, 0 co-simulation */
static fmi3Instance instantiate(fmi3String instanceName, fmi3String token, fmi3Boolean loggingOn,
                                fmi3InstanceEnvironment env, fmi3LogMessageCallback logger, int exchange)
{
    const char *name = instanceName != NULL ? instanceName : "";
    if (token == NULL || strcmp(token, hs_fmu_guid) != 0) {
        log_text(logger, env, "%s: fmi3Instantiate: the instantiation token %s is not "
                 "this FMU's (%s): the modelDescription.xml and the binary come from different builds", name,
                 token ? token : "(null)", hs_fmu_guid);
        return NULL;
    }
    fmu *f = (fmu *)calloc(1, sizeof(fmu));
    if (f == NULL) return NULL;
    f->logger = logger;
    f->env = env;
    f->scheduled = exchange == 2;
    f->call = exchange == 1 ? "fmi3InstantiateModelExchange" : exchange == 2 ? "fmi3InstantiateScheduledExecution"
                                                                            : "fmi3InstantiateCoSimulation";
    f->core = hs_instantiate_model(hs_fmu_model(), name, forward, f, loggingOn);
    if (f->core == NULL) {
        free(f);
        return NULL;
    }
    if (exchange == 1 && hs_use_model_exchange(f->core) != HS_OK) {
        hs_free_instance(f->core);
        free(f);
        return NULL;
    }
    return f;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    const char *name = instanceName != NULL ? instanceName : "";
    (void)resourcePath, (void)visible, (void)earlyReturnAllowed, (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    if (eventModeUsed) {
        log_text(logMessage, instanceEnvironment, "%s: fmi3InstantiateCoSimulation: "
                 "eventModeUsed must be false (hasEventMode is false: this FMU has no events)", name);
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        log_text(logMessage, instanceEnvironment, "%s: fmi3InstantiateCoSimulation: "
                 "no intermediate variables can be required (providesIntermediateUpdate is false)", name);
        return NULL;
    }
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment, logMessage, 0);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)resourcePath, (void)visible;
    if (hs_fmu_model()->exchange == NULL) {
        log_text(logMessage, instanceEnvironment, "%s: fmi3InstantiateModelExchange: "
                 "this FMU supports co-simulation only", instanceName ? instanceName : "");
        return NULL;
    }
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment, logMessage, 1);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)resourcePath, (void)visible, (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    if (hs_fmu_model()->sample == NULL) {
        log_text(logMessage, instanceEnvironment, "%s: fmi3InstantiateScheduledExecution: "
                 "this model has no sample clock: it is not a Scheduled Execution FMU",
                 instanceName ? instanceName : "");
        return NULL;
    }
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment, logMessage, 2);
}

void fmi3FreeInstance(fmi3Instance c)
{
    if (c == NULL) return;
    hs_free_instance(CORE(c));
    free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    GUARD(c);
    const int status = hs_setup_experiment(CORE(c), toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
    if (status > HS_WARNING) return (fmi3Status)status;
    return (fmi3Status)hs_enter_initialization_mode(CORE(c));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    GUARD(c);
    ((fmu *)c)->interval_reported = 0;
    return (fmi3Status)hs_exit_initialization_mode(CORE(c));
}

fmi3Status fmi3Terminate(fmi3Instance c)
{
    GUARD(c);
    return (fmi3Status)hs_terminate(CORE(c));
}

fmi3Status fmi3Reset(fmi3Instance c)
{
    GUARD(c);
    return (fmi3Status)hs_reset(CORE(c));
}

static fmi3Status unsupported(fmi3Instance c, const char *function, const char *why)
{
    if (c == NULL) return fmi3Error;
    ((fmu *)c)->call = function;
    return (fmi3Status)hs_error(CORE(c), "%s is not supported: %s", function, why);
}

fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    GUARD(c);
    if (hs_is_model_exchange(CORE(c))) return (fmi3Status)hs_me_enter_event_mode(CORE(c));
    return unsupported(c, "fmi3EnterEventMode", "hasEventMode is false (this co-simulation FMU has no events)");
}

fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    return unsupported(c, "fmi3EnterStepMode", "hasEventMode is false: the instance is in step mode from "
                                               "fmi3ExitInitializationMode on");
}

/* -- variables ------------------------------------------------------------------------------------ */

/* every value reference of a scalar takes one value: nValues must equal nValueReferences */
static int counts_differ(fmi3Instance c, const char *function, size_t n_refs, size_t n_values)
{
    if (n_refs == n_values) return 0;
    hs_error(CORE(c), "%s refused: %zu values for %zu value references (every variable of %s is a scalar)",
             function, n_values, n_refs, hs_model_of(CORE(c))->name);
    return 1;
}

/* each value reference a variable of the type the function is for (the core checks the references themselves) */
static int wrong_type(fmi3Instance c, const char *function, const fmi3ValueReference vr[], size_t n, int type)
{
    static const char *const fmi3_type[] = {"Float64", "Int32", "Enumeration (Int64)", "String"};
    const hs_model *m = hs_model_of(CORE(c));
    if (vr == NULL) return 0;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= (fmi3ValueReference)m->n_variables) continue;
        const hs_variable *v = &m->variables[vr[i]];
        if (v->type != type) {
            hs_error(CORE(c), "%s refused: %s (value reference %u) is of type %s", function, v->name, vr[i],
                     fmi3_type[v->type]);
            return 1;
        }
    }
    return 0;
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues)
{
    GUARD(c);
    if (counts_differ(c, "fmi3GetFloat64", nvr, nValues)) return fmi3Error;
    const fmi3ValueReference time = TIME_VR(c);
    size_t i = 0;
    while (i < nvr) {  /* runs of the model's variables, time or an event indicator between them */
        if (vr != NULL && vr[i] == time) {
            if (values == NULL) break;
            values[i++] = hs_time(CORE(c));
            continue;
        }
        if (vr != NULL && vr[i] > time && vr[i] <= time + (fmi3ValueReference)N_INDICATORS(c)) {
            double z[MAX_INDICATORS];
            if (values == NULL) break;
            const int status = hs_me_event_indicators(CORE(c), z, (size_t)N_INDICATORS(c));
            if (status > HS_WARNING) return (fmi3Status)status;
            values[i] = z[vr[i] - time - 1];
            i++;
            continue;
        }
        size_t j = i;
        while (j < nvr && (vr == NULL || vr[j] < time)) j++;
        if (j == i) j = i + 1;  /* a reference past the model's: the core names it */
        const int status = hs_get_real(CORE(c), vr != NULL ? vr + i : NULL, j - i, values != NULL ? values + i : NULL);
        if (status > HS_WARNING) return (fmi3Status)status;
        i = j;
    }
    if (i < nvr) return (fmi3Status)hs_error(CORE(c), "fmi3GetFloat64 refused: the values' array is a null pointer");
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues)
{
    GUARD(c);
    if (counts_differ(c, "fmi3SetFloat64", nvr, nValues)) return fmi3Error;
    for (size_t i = 0; vr != NULL && i < nvr; i++) {
        if (vr[i] == TIME_VR(c))
            return (fmi3Status)hs_error(CORE(c), "fmi3SetFloat64 refused: time (value reference %u) is the independent "
                                                 "variable: the FMU keeps it", vr[i]);
        if (vr[i] > TIME_VR(c) && vr[i] <= TIME_VR(c) + (fmi3ValueReference)N_INDICATORS(c))
            return (fmi3Status)hs_error(CORE(c), "fmi3SetFloat64 refused: value reference %u is an event indicator, "
                                                 "computed by the model", vr[i]);
    }
    return (fmi3Status)hs_set_real(CORE(c), vr, nvr, values);
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues)
{
    GUARD(c);
    if (counts_differ(c, "fmi3GetInt32", nvr, nValues) || wrong_type(c, "fmi3GetInt32", vr, nvr, HS_INTEGER))
        return fmi3Error;
    return (fmi3Status)hs_get_integer(CORE(c), vr, nvr, values);
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues)
{
    GUARD(c);
    if (counts_differ(c, "fmi3SetInt32", nvr, nValues) || wrong_type(c, "fmi3SetInt32", vr, nvr, HS_INTEGER))
        return fmi3Error;
    return (fmi3Status)hs_set_integer(CORE(c), vr, nvr, values);
}

/* Enumerations are Int64 in FMI 3; the core keeps them as 32-bit integers, one at a time here */
fmi3Status fmi3GetInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int64 values[],
                        size_t nValues)
{
    GUARD(c);
    if (counts_differ(c, "fmi3GetInt64", nvr, nValues) || wrong_type(c, "fmi3GetInt64", vr, nvr, HS_ENUMERATION))
        return fmi3Error;
    if (nvr > 0 && (vr == NULL || values == NULL))
        return (fmi3Status)hs_error(CORE(c), "fmi3GetInt64 refused: the %s array is a null pointer",
                                    vr == NULL ? "value references'" : "values'");
    for (size_t i = 0; i < nvr; i++) {
        int value;
        const int status = hs_get_integer(CORE(c), &vr[i], 1, &value);
        if (status > HS_WARNING) return (fmi3Status)status;
        values[i] = value;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int64 values[],
                        size_t nValues)
{
    GUARD(c);
    if (counts_differ(c, "fmi3SetInt64", nvr, nValues) || wrong_type(c, "fmi3SetInt64", vr, nvr, HS_ENUMERATION))
        return fmi3Error;
    if (nvr > 0 && (vr == NULL || values == NULL))
        return (fmi3Status)hs_error(CORE(c), "fmi3SetInt64 refused: the %s array is a null pointer",
                                    vr == NULL ? "value references'" : "values'");
    for (size_t i = 0; i < nvr; i++) {
        const hs_model *m = hs_model_of(CORE(c));
        if (values[i] < INT32_MIN || values[i] > INT32_MAX)
            return (fmi3Status)hs_error(CORE(c), "fmi3SetInt64 refused: %s = %lld is none of its items (%s)",
                                        vr[i] < (fmi3ValueReference)m->n_variables ? m->variables[vr[i]].name : "?",
                                        (long long)values[i],
                                        vr[i] < (fmi3ValueReference)m->n_variables ? m->variables[vr[i]].choices : "");
        const int value = (int)values[i];
        const int status = hs_set_integer(CORE(c), &vr[i], 1, &value);
        if (status > HS_WARNING) return (fmi3Status)status;
    }
    return fmi3OK;
}

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                         size_t nValues)
{
    GUARD(c);
    if (counts_differ(c, "fmi3GetString", nvr, nValues) || wrong_type(c, "fmi3GetString", vr, nvr, HS_STRING))
        return fmi3Error;
    return (fmi3Status)hs_get_string(CORE(c), vr, nvr, values);
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[],
                         size_t nValues)
{
    GUARD(c);
    if (counts_differ(c, "fmi3SetString", nvr, nValues) || wrong_type(c, "fmi3SetString", vr, nvr, HS_STRING))
        return fmi3Error;
    return (fmi3Status)hs_set_string(CORE(c), vr, nvr, values);
}

/* the types no model has: a call with no value references is a no-op, any other names what it asked for */
static fmi3Status no_such_type(fmi3Instance c, const char *function, const char *type,
                               const fmi3ValueReference vr[], size_t nvr)
{
    if (c == NULL) return fmi3Error;
    ((fmu *)c)->call = function;
    if (nvr == 0) return fmi3OK;
    if (vr == NULL) return (fmi3Status)hs_error(CORE(c), "%s refused: the value references' array is a null pointer",
                                                function);
    const hs_model *m = hs_model_of(CORE(c));
    const char *name = vr[0] < (fmi3ValueReference)m->n_variables ? m->variables[vr[0]].name
                       : vr[0] == TIME_VR(c) ? "time" : "no variable";
    return (fmi3Status)hs_error(CORE(c), "%s refused: %s has no %s variables (value reference %u is %s)", function,
                                m->name, type, vr[0], name);
}

#define NO_SUCH_TYPE(Type, ctype)                                                                             \
    fmi3Status fmi3Get##Type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, ctype values[],          \
                             size_t nValues)                                                                     \
    {                                                                                                            \
        (void)values, (void)nValues;                                                                             \
        return no_such_type(c, "fmi3Get" #Type, #Type, vr, nvr);                                                 \
    }                                                                                                            \
    fmi3Status fmi3Set##Type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const ctype values[],    \
                             size_t nValues)                                                                     \
    {                                                                                                            \
        (void)values, (void)nValues;                                                                             \
        return no_such_type(c, "fmi3Set" #Type, #Type, vr, nvr);                                                 \
    }

NO_SUCH_TYPE(Float32, fmi3Float32)
NO_SUCH_TYPE(Int8, fmi3Int8)
NO_SUCH_TYPE(UInt8, fmi3UInt8)
NO_SUCH_TYPE(Int16, fmi3Int16)
NO_SUCH_TYPE(UInt16, fmi3UInt16)
NO_SUCH_TYPE(UInt32, fmi3UInt32)
NO_SUCH_TYPE(UInt64, fmi3UInt64)
NO_SUCH_TYPE(Boolean, fmi3Boolean)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues)
{
    (void)valueSizes, (void)values, (void)nValues;
    return no_such_type(c, "fmi3GetBinary", "Binary", vr, nvr);
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes, (void)values, (void)nValues;
    return no_such_type(c, "fmi3SetBinary", "Binary", vr, nvr);
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
{
    (void)values;
    return no_such_type(c, "fmi3GetClock", "Clock", vr, nvr);
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[])
{
    (void)values;
    return no_such_type(c, "fmi3SetClock", "Clock", vr, nvr);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference, (void)nDependencies;
    return unsupported(c, "fmi3GetNumberOfVariableDependencies", "providesPerElementDependencies is false (the "
                                                                 "modelDescription's ModelStructure has them)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    return unsupported(c, "fmi3GetVariableDependencies", "providesPerElementDependencies is false (the "
                                                         "modelDescription's ModelStructure has them)");
}

/* FMU states (hs_fmu_state.h: allocated copies of the instance's values, tagged) */

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state)
{
    GUARD(c);
    return (fmi3Status)hs_fmu_get_state(CORE(c), state, "get the state");
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state)
{
    GUARD(c);
    return (fmi3Status)hs_fmu_set_state(CORE(c), state, "set the state");
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state)
{
    GUARD(c);
    return (fmi3Status)hs_fmu_free_state(CORE(c), state, "free a state");
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size)
{
    GUARD(c);
    return (fmi3Status)hs_fmu_serialized_size(CORE(c), state, size, "size the serialised state");
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte bytes[], size_t size)
{
    GUARD(c);
    return (fmi3Status)hs_fmu_serialize(CORE(c), state, (char *)bytes, size, "serialise the state");
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte bytes[], size_t size, fmi3FMUState *state)
{
    GUARD(c);
    return (fmi3Status)hs_fmu_deserialize(CORE(c), (const char *)bytes, size, state, "deserialise a state");
}

/* -- what this co-simulation FMU does not do ---------------------------------------------------------- */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    GUARD(c);
    if (nSeed != nKnowns || nSensitivity != nUnknowns)
        return (fmi3Status)hs_error(CORE(c), "fmi3GetDirectionalDerivative refused: %zu seeds for %zu knowns and %zu "
                                             "sensitivities for %zu unknowns (every variable is a scalar)", nSeed,
                                    nKnowns, nSensitivity, nUnknowns);
    return (fmi3Status)hs_directional_derivative(CORE(c), unknowns, nUnknowns, knowns, nKnowns, seed, sensitivity);
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return unsupported(c, "fmi3GetAdjointDerivative", "providesAdjointDerivatives is false");
}

#define NOT_HERE(function, why)                     \
    fmi3Status function(fmi3Instance c)             \
    {                                               \
        return unsupported(c, #function, why);      \
    }
#define NO_STRUCTURE "this FMU has no structural parameters"
#define NO_CLOCKS "this FMU has no clocks"

NOT_HERE(fmi3EnterConfigurationMode, NO_STRUCTURE)
NOT_HERE(fmi3ExitConfigurationMode, NO_STRUCTURE)
NOT_HERE(fmi3EvaluateDiscreteStates, "providesEvaluateDiscreteStates is false")

/* the sample period T_s: the first Real of a sampled model (hs_sampled_step) */
static double period_of(fmi3Instance c)
{
    double value = 0.0;
    const unsigned int vr = 0;
    hs_get_real(CORE(c), &vr, 1, &value);
    return value;
}

/* the clock of a Scheduled Execution instance, its interval T_s (fixed: known after initialisation) */
fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    GUARD(c);
    fmu *f = (fmu *)c;
    if (!f->scheduled) return unsupported(c, "fmi3GetIntervalDecimal", NO_CLOCKS);
    if (nvr > 0 && (vr == NULL || intervals == NULL || qualifiers == NULL))
        return (fmi3Status)hs_error(CORE(c), "fmi3GetIntervalDecimal refused: a null array");
    for (size_t i = 0; i < nvr; i++)
        if (vr[i] != CLOCK_VR(c))
            return (fmi3Status)hs_error(CORE(c), "fmi3GetIntervalDecimal refused: value reference %u is not the sample "
                                                 "clock (%u)", vr[i], CLOCK_VR(c));
    const int known = hs_mode(CORE(c)) == HS_MODE_STEP;
    for (size_t i = 0; i < nvr; i++) {
        intervals[i] = known ? period_of(c) : 0.0;
        qualifiers[i] = !known ? fmi3IntervalNotYetKnown
                        : f->interval_reported ? fmi3IntervalUnchanged : fmi3IntervalChanged;
    }
    if (known && nvr > 0) f->interval_reported = 1;
    return fmi3OK;
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions, (void)qualifiers;
    return unsupported(c, "fmi3GetIntervalFraction", NO_CLOCKS);
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[])
{
    (void)vr, (void)nvr, (void)shifts;
    return unsupported(c, "fmi3GetShiftDecimal", NO_CLOCKS);
}
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return unsupported(c, "fmi3GetShiftFraction", NO_CLOCKS);
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[])
{
    (void)vr, (void)nvr, (void)intervals;
    return unsupported(c, "fmi3SetIntervalDecimal", NO_CLOCKS);
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return unsupported(c, "fmi3SetIntervalFraction", NO_CLOCKS);
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[])
{
    (void)vr, (void)nvr, (void)shifts;
    return unsupported(c, "fmi3SetShiftDecimal", NO_CLOCKS);
}
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return unsupported(c, "fmi3SetShiftFraction", NO_CLOCKS);
}

/* -- Model Exchange (a model that offers it) ------------------------------------------------------------ */

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    GUARD(c);
    if (!hs_is_model_exchange(CORE(c)))
        return unsupported(c, "fmi3UpdateDiscreteStates", "hasEventMode is false (this co-simulation FMU has no "
                                                          "events)");
    int needs, terminate, nominals, values, defined;
    double next;
    const int status = hs_me_new_discrete_states(CORE(c), &needs, &terminate, &nominals, &values, &defined, &next);
    if (status > HS_WARNING) return (fmi3Status)status;
    if (discreteStatesNeedUpdate != NULL) *discreteStatesNeedUpdate = needs;
    if (terminateSimulation != NULL) *terminateSimulation = terminate;
    if (nominalsOfContinuousStatesChanged != NULL) *nominalsOfContinuousStatesChanged = nominals;
    if (valuesOfContinuousStatesChanged != NULL) *valuesOfContinuousStatesChanged = values;
    if (nextEventTimeDefined != NULL) *nextEventTimeDefined = defined;
    if (nextEventTime != NULL) *nextEventTime = next;
    return (fmi3Status)status;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c)
{
    GUARD(c);
    return (fmi3Status)hs_me_enter_continuous_time_mode(CORE(c));
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    GUARD(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    int enter = 0, terminate = 0;
    const int status = hs_me_completed_integrator_step(CORE(c), &enter, &terminate);
    if (enterEventMode != NULL) *enterEventMode = enter;
    if (terminateSimulation != NULL) *terminateSimulation = terminate;
    return (fmi3Status)status;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    GUARD(c);
    return (fmi3Status)hs_me_set_time(CORE(c), time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx)
{
    GUARD(c);
    return (fmi3Status)hs_me_set_states(CORE(c), x, nx);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[], size_t nx)
{
    GUARD(c);
    return (fmi3Status)hs_me_derivatives(CORE(c), derivatives, nx);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t ni)
{
    GUARD(c);
    if (!hs_is_model_exchange(CORE(c)))
        return unsupported(c, "fmi3GetEventIndicators", "the instance was instantiated for co-simulation");
    return (fmi3Status)hs_me_event_indicators(CORE(c), eventIndicators, ni);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx)
{
    GUARD(c);
    return (fmi3Status)hs_me_get_states(CORE(c), x, nx);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nx)
{
    GUARD(c);
    return (fmi3Status)hs_me_nominals(CORE(c), nominals, nx);
}

/* a co-simulation instance has neither continuous states nor event indicators (its importer integrates
   nothing); a Model Exchange one those of its model */
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n)
{
    GUARD(c);
    if (n == NULL) return (fmi3Status)hs_error(CORE(c), "fmi3GetNumberOfEventIndicators refused: a null pointer");
    *n = hs_is_model_exchange(CORE(c)) ? (size_t)N_INDICATORS(c) : 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n)
{
    GUARD(c);
    if (n == NULL) return (fmi3Status)hs_error(CORE(c), "fmi3GetNumberOfContinuousStates refused: a null pointer");
    *n = hs_is_model_exchange(CORE(c)) ? (size_t)hs_model_of(CORE(c))->exchange->n_states : 0;
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues)
{
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    return unsupported(c, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

/* One tick of the sample clock: the model samples its inputs at activationTime and holds its outputs until
   the next tick (the co-simulation step over T_s from the same point, to the bit).  The clock ticks at the
   start time and every T_s after it; each tick must follow the last. */
fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference, fmi3Float64 activationTime)
{
    GUARD(c);
    if (!((fmu *)c)->scheduled)
        return unsupported(c, "fmi3ActivateModelPartition", "the instance was not instantiated for Scheduled "
                                                            "Execution");
    if (clockReference != CLOCK_VR(c))
        return (fmi3Status)hs_error(CORE(c), "fmi3ActivateModelPartition refused: value reference %u is not the "
                                             "sample clock (%u)", clockReference, CLOCK_VR(c));
    if (hs_mode(CORE(c)) == HS_MODE_STEP && activationTime != hs_time(CORE(c))) {
        const double next = hs_time(CORE(c)), period = period_of(c);
        if (fabs(activationTime - next) > 1e-6 * period + 1e-12 * fabs(next))
            return (fmi3Status)hs_error(CORE(c), "fmi3ActivateModelPartition refused: the sample clock ticks every "
                                                 "T_s = %g s from the start time; its next tick is at t = %.17g s, "
                                                 "not %.17g s", period, next, activationTime);
    }
    return (fmi3Status)hs_do_step(CORE(c), activationTime, period_of(c), 1);
}

/* -- stepping --------------------------------------------------------------------------------------------- */

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    GUARD(c);
    if (((fmu *)c)->scheduled)
        return (fmi3Status)hs_error(CORE(c), "fmi3DoStep refused: the instance was instantiated for Scheduled "
                                             "Execution, which its sample clock drives (fmi3ActivateModelPartition)");
    const int status = hs_do_step(CORE(c), currentCommunicationPoint, communicationStepSize,
                                  noSetFMUStatePriorToCurrentPoint);
    if (eventHandlingNeeded != NULL) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation != NULL) *terminateSimulation = fmi3False;
    if (earlyReturn != NULL) *earlyReturn = fmi3False;
    if (lastSuccessfulTime != NULL) *lastSuccessfulTime = hs_time(CORE(c));
    return (fmi3Status)status;
}
