/* The hand-written PD of pd_model.h as an FMI 2.0 co-simulation FMU: the calls a co-simulation master makes. */
#include "fmi2Functions.h"
#include "pd_model.h"

typedef struct {
    pd_model m;
    fmi2CallbackFunctions cb;
    char name[64];
} instance;

static fmi2Status fail(instance *c, const char *text)
{
    if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, c->name, fmi2Error, "error", "%s", text);
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging)
{
    if (type != fmi2CoSimulation) return NULL;
    instance *c = calloc(1, sizeof *c);
    if (!c) return NULL;
    pd_defaults(&c->m);
    if (functions) c->cb = *functions;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "PD");
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol, fmi2Real tolerance, fmi2Real start,
                               fmi2Boolean stop_defined, fmi2Real stop)
{
    ((instance *)c)->m.next = start;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c)
{
    instance *i = c;
    pd_defaults(&i->m);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[])
{
    instance *i = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= N_REALS) return fail(i, "no Real of that value reference");
        value[k] = i->m.r[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[])
{
    instance *i = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= N_REALS || vr[k] == VR_I_V) return fail(i, "cannot set that Real");
        if (!isfinite(value[k])) return fail(i, "a value is not finite");
        i->m.r[vr[k]] = value[k];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[])
{
    instance *i = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] != VR_FAULT) return fail(i, "no Integer of that value reference");
        value[k] = i->m.fault;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[])
{
    instance *i = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] != VR_FAULT || value[k] < 0 || value[k] > 3) return fail(i, "cannot set that Integer");
        i->m.fault = value[k];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[])
{
    return n ? fail(c, "no Booleans") : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[])
{
    return n ? fail(c, "no Booleans") : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[])
{
    return n ? fail(c, "no Strings") : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[])
{
    return n ? fail(c, "no Strings") : fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior)
{
    instance *i = c;
    return pd_step(&i->m, t, h) ? fail(i, i->m.message) : fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
