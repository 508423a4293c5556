/* The hand-written PD of pd_model.h as an FMI 3.0 co-simulation FMU: the calls a co-simulation master makes. */
#include "fmi3Functions.h"
#include "pd_model.h"

typedef struct {
    pd_model m;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} instance;

static fmi3Status fail(instance *c, const char *text)
{
    if (c->log) c->log(c->env, fmi3Error, "error", text);
    return fmi3Error;
}

const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String cat[]) { return fmi3OK; }

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
                                         fmi3Boolean logging, fmi3Boolean event_mode, fmi3Boolean early_return,
                                         const fmi3ValueReference required[], size_t n_required,
                                         fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback update)
{
    instance *c = calloc(1, sizeof *c);
    if (!c) return NULL;
    pd_defaults(&c->m);
    c->env = env;
    c->log = log;
    return c;
}

void fmi3FreeInstance(fmi3Instance c) { free(c); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tol, fmi3Float64 tolerance, fmi3Float64 start,
                                       fmi3Boolean stop_defined, fmi3Float64 stop)
{
    ((instance *)c)->m.next = start;
    return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c)
{
    pd_defaults(&((instance *)c)->m);
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 value[], size_t nv)
{
    instance *i = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= N_REALS) return fail(i, "no Float64 of that value reference");
        value[k] = i->m.r[vr[k]];
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 value[],
                          size_t nv)
{
    instance *i = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= N_REALS || vr[k] == VR_I_V) return fail(i, "cannot set that Float64");
        if (!isfinite(value[k])) return fail(i, "a value is not finite");
        i->m.r[vr[k]] = value[k];
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Int32 value[], size_t nv)
{
    instance *i = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] != VR_FAULT) return fail(i, "no Int32 of that value reference");
        value[k] = i->m.fault;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Int32 value[], size_t nv)
{
    instance *i = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] != VR_FAULT || value[k] < 0 || value[k] > 3) return fail(i, "cannot set that Int32");
        i->m.fault = value[k];
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Int64 value[], size_t nv)
{
    return n ? fail(c, "no Int64") : fmi3OK;
}
fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Boolean value[],
                          size_t nv)
{
    return n ? fail(c, "no Booleans") : fmi3OK;
}
fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3String value[], size_t nv)
{
    return n ? fail(c, "no Strings") : fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean no_prior, fmi3Boolean *event,
                      fmi3Boolean *terminate, fmi3Boolean *early, fmi3Float64 *last)
{
    instance *i = c;
    *event = *terminate = *early = fmi3False;
    if (pd_step(&i->m, t, h)) return fail(i, i->m.message);
    *last = t + h;
    return fmi3OK;
}
