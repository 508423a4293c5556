/*
 * FMI 2.0 co-simulation glue of the native FMUs, shared by all of them (as in the
 * Modelica Association's Reference FMUs: each model a small file of the core, this glue
 * apart).  Each fmi2 function maps to the core's component layer (hs_component.h), which
 * has the same shapes and status codes; this file adds what is FMI's own: the callbacks,
 * the GUID check, FMU states as allocated copies.
 *
 * The FMU's list of models (models.c, written at build time by hydroservo.tables) names its one model and
 * its GUID.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "hs_component.h"

extern const char hs_fmu_guid[];
extern const hs_model *hs_fmu_model(void);

typedef struct {
    hs_instance *core;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
} fmu;

#define CORE(c) (((fmu *)(c))->core)

static void forward(void *env, const char *instance, int status, const char *category, const char *message)
{
    const fmu *f = (const fmu *)env;
    if (f->logger != NULL) f->logger(f->env, instance, (fmi2Status)status, category, "%s", message);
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
    if (fmuType != fmi2CoSimulation) {
        if (logger) logger(env, name, fmi2Error, "logStatusError", "%s", "fmi2Instantiate: this FMU supports "
                           "co-simulation only (fmuType must be fmi2CoSimulation)");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, hs_fmu_guid) != 0) {
        if (logger) logger(env, name, fmi2Error, "logStatusError", "fmi2Instantiate: the GUID %s is not this FMU's "
                           "(%s): the modelDescription.xml and the binary come from different builds",
                           fmuGUID ? fmuGUID : "(null)", hs_fmu_guid);
        return NULL;
    }
    fmu *f = (fmu *)calloc(1, sizeof(fmu));
    if (f == NULL) return NULL;
    f->logger = logger;
    f->env = env;
    f->core = hs_instantiate_model(hs_fmu_model(), name, forward, f, loggingOn == fmi2True);
    if (f->core == NULL) {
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
    (void)nCategories;
    (void)categories;
    return (fmi2Status)hs_set_debug_logging(CORE(c), loggingOn == fmi2True);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    return (fmi2Status)hs_setup_experiment(CORE(c), toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return (fmi2Status)hs_enter_initialization_mode(CORE(c)); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return (fmi2Status)hs_exit_initialization_mode(CORE(c)); }
fmi2Status fmi2Terminate(fmi2Component c) { return (fmi2Status)hs_terminate(CORE(c)); }
fmi2Status fmi2Reset(fmi2Component c) { return (fmi2Status)hs_reset(CORE(c)); }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return (fmi2Status)hs_get_real(CORE(c), vr, nvr, value);
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    return (fmi2Status)hs_get_integer(CORE(c), vr, nvr, value);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    return (fmi2Status)hs_get_boolean(CORE(c), vr, nvr, value);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    return (fmi2Status)hs_get_string(CORE(c), vr, nvr, value);
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return (fmi2Status)hs_set_real(CORE(c), vr, nvr, value);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    return (fmi2Status)hs_set_integer(CORE(c), vr, nvr, value);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    return (fmi2Status)hs_set_boolean(CORE(c), vr, nvr, value);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    return (fmi2Status)hs_set_string(CORE(c), vr, nvr, value);
}

/* FMU states: an allocated copy of the instance's values */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    void *copy = *state != NULL ? *state : malloc(hs_state_size(CORE(c)));
    if (copy == NULL) return fmi2Error;
    *state = copy;
    return (fmi2Status)hs_get_state(CORE(c), copy);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    if (state == NULL) return (fmi2Status)hs_error(CORE(c), "fmi2SetFMUstate refused: the state is a null pointer");
    return (fmi2Status)hs_set_state(CORE(c), state);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    (void)c;
    if (state != NULL) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    (void)state;
    *size = hs_serialized_size(CORE(c));
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    return (fmi2Status)hs_serialize(CORE(c), state, bytes, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    void *copy = malloc(hs_state_size(CORE(c)));
    if (copy == NULL) return fmi2Error;
    const int status = hs_deserialize(CORE(c), bytes, size, copy);
    if (status != HS_OK) {
        free(copy);
        return (fmi2Status)status;
    }
    *state = copy;
    return fmi2OK;
}

static fmi2Status unsupported(fmi2Component c, const char *function, const char *why)
{
    return (fmi2Status)hs_error(CORE(c), "%s is not supported: %s", function, why);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    (void)vUnknown, (void)nUnknown, (void)vKnown, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative is false");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs is false");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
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
    return (fmi2Status)hs_do_step(CORE(c), currentCommunicationPoint, communicationStepSize,
                                  noSetFMUStatePriorToCurrentPoint);
}
