/*
 * FMI 2.0 glue of the native FMUs, co-simulation and (for a model that offers it) Model Exchange, shared by all of them (as in the
 * Modelica Association's Reference FMUs: each model a small file of the core, this glue
 * apart).  Each fmi2 function maps to the core's component layer (hs_component.h), which
 * has the same shapes and status codes; this file adds what is FMI's own: the callbacks,
 * the GUID check, FMU states as allocated copies.
 *
 * The FMU's list of models (models.c, written at build time by hydroservo.tables) names its one model and
 * its GUID.
 */
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "hs_component.h"
#include "hs_fmi2_log.h"
#include "hs_fmu_state.h"

extern const char hs_fmu_guid[];
extern const hs_model *hs_fmu_model(void);

typedef struct {
    hs_instance *core;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    const char *call;         /* the fmi2 function running: its name heads the core's messages */
} fmu;

#define CORE(c) (((fmu *)(c))->core)
/* a call on a null instance: nothing to log to, an error all the same; else the call is named for the messages */
#define GUARD(c)                           \
    do {                                   \
        if ((c) == NULL) return fmi2Error; \
        ((fmu *)(c))->call = __func__;     \
    } while (0)

/* the core's message is formatted text with every '%' written "%%": the logger may take it as its format, as the
   standard has it, or print it as it is (the Reference FMUs pass their messages so too).  It names the operation
   ("Plant: step refused: ..."); the function called is put after the instance ("Plant: fmi2DoStep: step
   refused: ..."), unless the message names it already. */
static void forward(void *env, const char *instance, int status, const char *category, const char *message)
{
    const fmu *f = (const fmu *)env;
    const size_t n = strlen(instance);
    char text[4096];
    if (f->logger == NULL) return;
    if (f->call != NULL && strncmp(message, instance, n) == 0 && strncmp(message + n, ": ", 2) == 0 &&
        strncmp(message + n + 2, f->call, strlen(f->call)) != 0) {
        snprintf(text, sizeof text, "%.*s: %s: %s", (int)n, message, f->call, message + n + 2);
        message = text;
    }
    f->logger(f->env, instance, (fmi2Status)status, category, message);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation;
    (void)visible;
    fmi2CallbackLogger logger = functions != NULL ? functions->logger : NULL;
    fmi2ComponentEnvironment env = functions != NULL ? functions->componentEnvironment : NULL;
    const char *name = instanceName != NULL ? instanceName : "";
    const hs_model *model = hs_fmu_model();
    if (fmuType != fmi2CoSimulation && !(fmuType == fmi2ModelExchange && model->exchange != NULL)) {
        hs_fmi2_log_text(logger, env, name, fmi2Error, "logStatusError", "%s: fmi2Instantiate: this FMU supports "
                 "co-simulation only (fmuType must be fmi2CoSimulation)", name);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, hs_fmu_guid) != 0) {
        hs_fmi2_log_text(logger, env, name, fmi2Error, "logStatusError", "%s: fmi2Instantiate: the GUID %s is not this "
                 "FMU's (%s): the modelDescription.xml and the binary come from different builds", name,
                 fmuGUID ? fmuGUID : "(null)", hs_fmu_guid);
        return NULL;
    }
    fmu *f = (fmu *)calloc(1, sizeof(fmu));
    if (f == NULL) return NULL;
    f->logger = logger;
    f->call = "fmi2Instantiate";
    f->env = env;
    f->core = hs_instantiate_model(model, name, forward, f, loggingOn == fmi2True);
    if (f->core == NULL) {
        free(f);
        return NULL;
    }
    if (fmuType == fmi2ModelExchange && hs_use_model_exchange(f->core) != HS_OK) {
        hs_free_instance(f->core);
        free(f);
        return NULL;
    }
    return f;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (c == NULL) return;
    hs_free_instance(CORE(c));
    free(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    GUARD(c);
    (void)nCategories;
    (void)categories;
    return (fmi2Status)hs_set_debug_logging(CORE(c), loggingOn == fmi2True);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    GUARD(c);
    return (fmi2Status)hs_setup_experiment(CORE(c), toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    GUARD(c);
    return (fmi2Status)hs_enter_initialization_mode(CORE(c));
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    GUARD(c);
    return (fmi2Status)hs_exit_initialization_mode(CORE(c));
}
fmi2Status fmi2Terminate(fmi2Component c)
{
    GUARD(c);
    return (fmi2Status)hs_terminate(CORE(c));
}
fmi2Status fmi2Reset(fmi2Component c)
{
    GUARD(c);
    return (fmi2Status)hs_reset(CORE(c));
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    GUARD(c);
    return (fmi2Status)hs_get_real(CORE(c), vr, nvr, value);
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    GUARD(c);
    return (fmi2Status)hs_get_integer(CORE(c), vr, nvr, value);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    GUARD(c);
    return (fmi2Status)hs_get_boolean(CORE(c), vr, nvr, value);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    GUARD(c);
    return (fmi2Status)hs_get_string(CORE(c), vr, nvr, value);
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    GUARD(c);
    return (fmi2Status)hs_set_real(CORE(c), vr, nvr, value);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    GUARD(c);
    return (fmi2Status)hs_set_integer(CORE(c), vr, nvr, value);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    GUARD(c);
    return (fmi2Status)hs_set_boolean(CORE(c), vr, nvr, value);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    GUARD(c);
    return (fmi2Status)hs_set_string(CORE(c), vr, nvr, value);
}

/* FMU states (hs_fmu_state.h: allocated copies of the instance's values, tagged) */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    GUARD(c);
    return (fmi2Status)hs_fmu_get_state(CORE(c), state, "get the state");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    GUARD(c);
    return (fmi2Status)hs_fmu_set_state(CORE(c), state, "set the state");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    GUARD(c);
    return (fmi2Status)hs_fmu_free_state(CORE(c), state, "free a state");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    GUARD(c);
    return (fmi2Status)hs_fmu_serialized_size(CORE(c), state, size, "size the serialised state");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    GUARD(c);
    return (fmi2Status)hs_fmu_serialize(CORE(c), state, (char *)bytes, size, "serialise the state");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    GUARD(c);
    return (fmi2Status)hs_fmu_deserialize(CORE(c), (const char *)bytes, size, state, "deserialise a state");
}

static fmi2Status unsupported(fmi2Component c, const char *function, const char *why)
{
    if (c == NULL) return fmi2Error;
    ((fmu *)c)->call = function;
    return (fmi2Status)hs_error(CORE(c), "%s is not supported: %s", function, why);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    GUARD(c);
    return (fmi2Status)hs_directional_derivative(CORE(c), vUnknown, nUnknown, vKnown, nKnown, dvKnown, dvUnknown);
}

/* -- Model Exchange (the models that offer it: hs_model.exchange) -------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    GUARD(c);
    return (fmi2Status)hs_me_enter_event_mode(CORE(c));
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info)
{
    GUARD(c);
    if (info == NULL) return (fmi2Status)hs_error(CORE(c), "fmi2NewDiscreteStates refused: fmi2EventInfo is null");
    int needs, terminate, nominals, values, defined;
    double next;
    const int status = hs_me_new_discrete_states(CORE(c), &needs, &terminate, &nominals, &values, &defined, &next);
    if (status > HS_WARNING) return (fmi2Status)status;
    info->newDiscreteStatesNeeded = needs ? fmi2True : fmi2False;
    info->terminateSimulation = terminate ? fmi2True : fmi2False;
    info->nominalsOfContinuousStatesChanged = nominals ? fmi2True : fmi2False;
    info->valuesOfContinuousStatesChanged = values ? fmi2True : fmi2False;
    info->nextEventTimeDefined = defined ? fmi2True : fmi2False;
    info->nextEventTime = next;
    return (fmi2Status)status;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    GUARD(c);
    return (fmi2Status)hs_me_enter_continuous_time_mode(CORE(c));
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    GUARD(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (enterEventMode == NULL || terminateSimulation == NULL)
        return (fmi2Status)hs_error(CORE(c), "fmi2CompletedIntegratorStep refused: a null pointer for its flags");
    int enter, terminate;
    const int status = hs_me_completed_integrator_step(CORE(c), &enter, &terminate);
    *enterEventMode = enter ? fmi2True : fmi2False;
    *terminateSimulation = terminate ? fmi2True : fmi2False;
    return (fmi2Status)status;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    GUARD(c);
    return (fmi2Status)hs_me_set_time(CORE(c), time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    GUARD(c);
    return (fmi2Status)hs_me_set_states(CORE(c), x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    GUARD(c);
    return (fmi2Status)hs_me_derivatives(CORE(c), derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    GUARD(c);
    return (fmi2Status)hs_me_event_indicators(CORE(c), eventIndicators, ni);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    GUARD(c);
    return (fmi2Status)hs_me_get_states(CORE(c), x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    GUARD(c);
    return (fmi2Status)hs_me_nominals(CORE(c), x_nominal, nx);
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    GUARD(c);
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs is false");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    GUARD(c);
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    GUARD(c);
    return unsupported(c, "fmi2CancelStep", "fmi2DoStep never returns fmi2Pending");
}

/* fmi2DoStep is synchronous: no status is pending, so none is available (fmi2Discard) */
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)c, (void)s, (void)value;
    return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    (void)c, (void)s, (void)value;
    return fmi2Discard;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)c, (void)s, (void)value;
    return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)c, (void)s, (void)value;
    return fmi2Discard;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)c, (void)s, (void)value;
    return fmi2Discard;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    GUARD(c);
    return (fmi2Status)hs_do_step(CORE(c), currentCommunicationPoint, communicationStepSize,
                                  noSetFMUStatePriorToCurrentPoint);
}
