/*
 * The component layer (see hs_component.h): life cycle, variable access, the one
 * validator, errors, and the instance's state as one copyable block.
 */
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hs_component.h"
#include "hs_law.h"

/* the models and laws of this library (models.c, written at build time by hydroservo.tables) */
extern const hs_model *const hs_models[];
extern const hs_law *const hs_laws[];

/* What evolves besides the variables; the first part of the instance's data block. */
typedef struct {
    uint64_t model_id;
    int32_t mode;
    int32_t tolerance_defined;
    int32_t stop_defined;
    int32_t started;          /* a doStep has completed: t_next is where the next one starts */
    double tolerance;
    double t_start, t_stop;
    double t_next;
    int64_t samples;          /* sampled models: samples taken */
    int64_t steps;            /* completed doSteps */
} hs_common;

/* A Real variable's place and range where getting and setting a Real look them up at every step (a
   variable that is not Real has real = -1; every other case takes the slow path, which checks everything
   and names the culprit). */
typedef struct {
    int32_t real;             /* its position in the Real array, -1 if it is not a Real */
    int32_t input;            /* a Real input: settable in step mode */
    double min, max;          /* its range, within +-DBL_MAX */
} hs_access;

/* A Real output as each step checks it: its range (as in hs_access), its place, its value reference (for the
   message); packed apart from hs_access so that the check reads the outputs in order, one entry each. */
typedef struct {
    double min, max;
    int32_t real;
    uint32_t vr;
} hs_output_check;

struct hs_instance {
    const hs_model *model;
    char name[128];
    hs_logger logger;
    void *logger_env;
    int debug_logging;
    size_t data_size;
    unsigned char *data;      /* hs_common, reals, integers, strings, model state */
    hs_common *common;
    double *real;
    int32_t *integer;
    char *string;
    void *state;
    const char *checking;     /* the call whose state the checks of a candidate state refer to */
    int n_outputs;            /* the Real outputs, in declaration order: what each step checks */
    hs_output_check *output_check; /* theirs */
    hs_access *access;        /* per value reference: what the fast paths of getting and setting a Real need of it */
    int exchange;             /* a Model Exchange instance (hs_use_model_exchange): integrated by the importer */
    int event_mode;           /* Model Exchange: in event mode (else continuous-time mode) */
    int stale;                /* Model Exchange: the states, time or inputs changed since the values were computed */
    unsigned int first_local; /* the lowest value reference of a local variable (n_variables: none) */
    char message[1024];
};

#define SERIAL_MAGIC 0x31765348u  /* "HSv1" */
typedef struct {
    uint32_t magic;
    uint32_t reserved;
    uint64_t model_id;
    uint64_t data_size;
    uint64_t checksum;
} serial_header;

static size_t align16(size_t n) { return (n + 15u) & ~(size_t)15u; }

static uint64_t fnv1a(const void *bytes, size_t n, uint64_t h)
{
    const unsigned char *p = (const unsigned char *)bytes;
    for (size_t i = 0; i < n; i++) {
        h ^= p[i];
        h *= 1099511628211ull;
    }
    return h;
}

/* The model's identity in a serialised state: its name and its variables' names and types. */
static uint64_t model_identity(const hs_model *m)
{
    uint64_t h = fnv1a(m->name, strlen(m->name), 1469598103934665603ull);
    for (int i = 0; i < m->n_variables; i++) {
        h = fnv1a(m->variables[i].name, strlen(m->variables[i].name), h);
        h = fnv1a(&m->variables[i].type, sizeof(int), h);
    }
    return fnv1a(&m->state_size, sizeof(size_t), h);
}

const hs_model *hs_find_model(const char *name)
{
    for (int k = 0; hs_models[k] != NULL; k++)
        if (strcmp(hs_models[k]->name, name) == 0) return hs_models[k];
    return NULL;
}

const hs_model *hs_model_at(int k)
{
    for (int i = 0; hs_models[i] != NULL; i++)
        if (i == k) return hs_models[i];
    return NULL;
}

const hs_law *hs_law_at(int k)
{
    for (int i = 0; hs_laws[i] != NULL; i++)
        if (i == k) return hs_laws[i];
    return NULL;
}

/* -- logging and errors ------------------------------------------------------------------ */

/* The message names the instance in its text (a host may print the text alone), and a '%' of it is written
   "%%": an FMI logger takes the message as a printf format. */
static int vlog(hs_instance *c, int status, const char *category, const char *format, va_list args)
{
    char named[sizeof c->message + sizeof c->name + 2];
    vsnprintf(c->message, sizeof c->message, format, args);
    snprintf(named, sizeof named, "%s: %s", c->name, c->message);
    if (c->logger != NULL && (status >= HS_WARNING || c->debug_logging)) {
        char escaped[2 * sizeof named];
        size_t j = 0;
        for (const char *s = named; *s != '\0' && j + 2 < sizeof escaped; s++) {
            escaped[j++] = *s;
            if (*s == '%') escaped[j++] = '%';
        }
        escaped[j] = '\0';
        c->logger(c->logger_env, c->name, status, category, escaped);
    }
    return status;
}

int hs_log(hs_instance *c, int status, const char *category, const char *format, ...)
{
    va_list args;
    va_start(args, format);
    vlog(c, status, category, format, args);
    va_end(args);
    return status;
}

int hs_error(hs_instance *c, const char *format, ...)
{
    va_list args;
    va_start(args, format);
    vlog(c, HS_ERROR, "logStatusError", format, args);
    va_end(args);
    return HS_ERROR;
}

/* A model or data error: the instance cannot go on (FMI 2.0: the error state). */
static int fail(hs_instance *c, int status)
{
    if (status >= HS_ERROR) c->common->mode = HS_MODE_ERROR;
    return status;
}

static const char *mode_name(int mode)
{
    switch (mode) {
    case HS_MODE_INSTANTIATED: return "instantiated (before entering initialisation)";
    case HS_MODE_INITIALIZATION: return "initialisation mode";
    case HS_MODE_STEP: return "step mode (after exiting initialisation)";
    case HS_MODE_TERMINATED: return "terminated";
    default: return "error (after an earlier error; only a reset, a state set or freeing the instance help)";
    }
}

/* An illegal call: refused with a message, the instance unchanged. */
static int refuse(hs_instance *c, const char *function, const char *why)
{
    return hs_error(c, "%s refused: %s (the instance is %s)", function, why, mode_name(c->common->mode));
}

/* -- the one validator ------------------------------------------------------------------------ */

/* digits enough that a value and the bound it crossed print differently */
static int digits(double value, double bound)
{
    char a[40], b[40];
    for (int n = 6; n < 17; n++) {
        snprintf(a, sizeof a, "%.*g", n, value);
        snprintf(b, sizeof b, "%.*g", n, bound);
        if (strcmp(a, b) != 0) return n;
    }
    return 17;
}

int hs_check_real(hs_instance *c, const hs_variable *v, double value)
{
    static const char *const kinds[] = {"parameter", "input", "output", "local"};
    const char *kind = kinds[v->causality];
    if (!isfinite(value))
        return hs_error(c, "%s %s = %g is not a finite number (%s)", kind, v->name, value, v->description);
    if (value < v->min || value > v->max) {
        /* a dimensionless value is printed without its unit "1" */
        const char *unit = strcmp(v->unit, "1") == 0 ? "" : v->unit, *sep = *unit ? " " : "";
        const int n = digits(value, value < v->min ? v->min : v->max);
        return hs_error(c, "%s %s = %.*g%s%s is not physical: its range is [%.*g, %.*g]%s%s (%s)", kind, v->name, n,
                        value, sep, unit, n, v->min, n, v->max, sep, unit, v->description);
    }
    return HS_OK;
}

static int check_integer(hs_instance *c, const hs_variable *v, int value)
{
    if (value < v->min || value > v->max) {
        if (v->choices != NULL)
            return hs_error(c, "parameter %s = %d is not one of %s (%s)", v->name, value, v->choices,
                            v->description);
        return hs_error(c, "parameter %s = %d lies outside [%.10g, %.10g] (%s)", v->name, value, v->min, v->max,
                        v->description);
    }
    return HS_OK;
}

/* -- instances ------------------------------------------------------------------------------ */

static void set_start_values(hs_instance *c)
{
    const hs_model *m = c->model;
    memset(c->data, 0, c->data_size);
    c->common->model_id = model_identity(m);
    c->common->mode = HS_MODE_INSTANTIATED;
    for (int i = 0; i < m->n_variables; i++) {
        const hs_variable *v = &m->variables[i];
        switch (v->type) {
        case HS_REAL: c->real[v->index] = v->start; break;
        case HS_INTEGER:
        case HS_ENUMERATION: c->integer[v->index] = (int32_t)v->start; break;
        default: strncpy(c->string + (size_t)v->index * HS_STRING_CAPACITY, v->start_string, HS_STRING_CAPACITY - 1);
        }
    }
}

hs_instance *hs_instantiate_model(const hs_model *m, const char *instance_name, hs_logger logger, void *logger_env,
                                  int debug_logging)
{
    if (m == NULL) return NULL;
    hs_instance *c = (hs_instance *)calloc(1, sizeof(hs_instance));
    if (c == NULL) return NULL;
    c->model = m;
    snprintf(c->name, sizeof c->name, "%s", instance_name ? instance_name : m->name);
    c->logger = logger;
    c->logger_env = logger_env;
    c->debug_logging = debug_logging;
    size_t offset = align16(sizeof(hs_common));
    const size_t real_at = offset;
    offset = align16(offset + sizeof(double) * (size_t)m->n_real);
    const size_t integer_at = offset;
    offset = align16(offset + sizeof(int32_t) * (size_t)m->n_integer);
    const size_t string_at = offset;
    offset = align16(offset + (size_t)HS_STRING_CAPACITY * (size_t)m->n_string);
    const size_t state_at = offset;
    c->data_size = align16(offset + m->state_size);
    c->data = (unsigned char *)calloc(1, c->data_size);
    if (c->data == NULL) {
        free(c);
        return NULL;
    }
    for (int i = 0; i < m->n_variables; i++)
        c->n_outputs += m->variables[i].causality == HS_OUTPUT && m->variables[i].type == HS_REAL;
    c->output_check = (hs_output_check *)calloc((size_t)(c->n_outputs > 0 ? c->n_outputs : 1),
                                                sizeof *c->output_check);
    c->access = (hs_access *)calloc((size_t)(m->n_variables > 0 ? m->n_variables : 1), sizeof *c->access);
    if (c->output_check == NULL || c->access == NULL) {
        free(c->output_check);
        free(c->access);
        free(c->data);
        free(c);
        return NULL;
    }
    for (int i = 0, k = 0; i < m->n_variables; i++) {
        const hs_variable *v = &m->variables[i];
        const int real = v->type == HS_REAL;
        /* finite bounds, so that one comparison each also refuses NaN and infinity */
        c->access[i] = (hs_access){real ? v->index : -1, real && v->causality == HS_INPUT, fmax(v->min, -DBL_MAX),
                                   fmin(v->max, DBL_MAX)};
        if (v->causality == HS_OUTPUT && real)
            c->output_check[k++] = (hs_output_check){c->access[i].min, c->access[i].max, v->index, (uint32_t)i};
    }
    c->first_local = (unsigned int)m->n_variables;
    for (int i = m->n_variables - 1; i >= 0; i--)
        if (m->variables[i].causality == HS_LOCAL) c->first_local = (unsigned int)i;
    c->common = (hs_common *)c->data;
    c->real = (double *)(c->data + real_at);
    c->integer = (int32_t *)(c->data + integer_at);
    c->string = (char *)(c->data + string_at);
    c->state = c->data + state_at;
    set_start_values(c);
    return c;
}

hs_instance *hs_instantiate(const char *model, const char *instance_name, hs_logger logger, void *logger_env,
                            int debug_logging)
{
    return hs_instantiate_model(hs_find_model(model), instance_name, logger, logger_env, debug_logging);
}

void hs_free_instance(hs_instance *c)
{
    if (c == NULL) return;
    free(c->output_check);
    free(c->access);
    free(c->data);
    free(c);
}

int hs_set_debug_logging(hs_instance *c, int on)
{
    c->debug_logging = on;
    return HS_OK;
}

int hs_setup_experiment(hs_instance *c, int tolerance_defined, double tolerance, double start_time,
                        int stop_time_defined, double stop_time)
{
    if (c->common->mode != HS_MODE_INSTANTIATED)
        return refuse(c, "set up the experiment", "it must come before entering initialisation");
    if (!isfinite(start_time)) return refuse(c, "set up the experiment", "the start time is not a finite number");
    if (stop_time_defined && !(isfinite(stop_time) && stop_time >= start_time))
        return refuse(c, "set up the experiment", "the stop time is not a finite number at or after the start time");
    if (tolerance_defined && !(isfinite(tolerance) && tolerance > 0.0)) {
        char why[160];
        snprintf(why, sizeof why, "the tolerance %g is not a positive number", tolerance);
        return refuse(c, "set up the experiment", why);
    }
    c->common->tolerance_defined = tolerance_defined;
    c->common->tolerance = tolerance;
    c->common->t_start = start_time;
    c->common->stop_defined = stop_time_defined;
    c->common->t_stop = stop_time;
    return HS_OK;
}

int hs_enter_initialization_mode(hs_instance *c)
{
    if (c->common->mode != HS_MODE_INSTANTIATED)
        return refuse(c, "enter initialisation", "initialisation can be entered once, after instantiation");
    c->common->mode = HS_MODE_INITIALIZATION;
    return HS_OK;
}

/* Every output finite and inside its physical range, else an error naming it and when: "at initialisation"
   (when_t NaN) or at t = when_t (the message is formatted only then: it is most of a step's glue). */
static int check_outputs(hs_instance *c, double when_t)
{
    /* a pass that only compares (the packed ranges are finite, so that NaN and infinity fail them), the message
       only where one fails */
    int i = 0;
    for (; i < c->n_outputs; i++) {
        const hs_output_check *o = &c->output_check[i];
        const double value = c->real[o->real];
        if (!(value >= o->min && value <= o->max)) break;
    }
    if (i == c->n_outputs) return HS_OK;
    for (i = 0; i < c->n_outputs; i++) {
        const hs_variable *v = &c->model->variables[c->output_check[i].vr];
        const double value = c->real[v->index];
        if (!isfinite(value) || value < v->min || value > v->max) {
            char when[96] = "at initialisation";
            if (!isnan(when_t)) snprintf(when, sizeof when, "at t = %.9g s", when_t);
            const char *unit = strcmp(v->unit, "1") == 0 ? "" : v->unit, *sep = *unit ? " " : "";
            return hs_error(c, "output %s = %.10g%s%s %s %s: its range is [%g, %g]%s%s (%s)", v->name, value, sep, unit,
                            isfinite(value) ? "left its physical range" : "is not a finite number", when, v->min,
                            v->max, sep, unit, v->description);
        }
    }
    return HS_OK;
}

int hs_exit_initialization_mode(hs_instance *c)
{
    if (c->common->mode != HS_MODE_INITIALIZATION)
        return refuse(c, "exit initialisation", "it must follow entering initialisation, once");
    if (c->model->sample != NULL) {
        /* the sample clock counts t_start + k T_s: where the doubles are coarser than a thousandth of T_s, its
           instants are not where they should be, and at 1e15 s (doubles 0.125 s apart) t + T_s is t */
        const hs_common *k = c->common;
        const double far = fmax(fabs(k->t_start), k->stop_defined ? fabs(k->t_stop) : 0.0);
        const double spacing = nextafter(far, HUGE_VAL) - far, period = c->real[0];
        if (!(spacing <= 1e-3 * period)) {
            char why[240];
            snprintf(why, sizeof why, "at t = %.9g s the times a double can hold are %.3g s apart, more than a "
                     "thousandth of the sample period T_s = %g s: the sample clock cannot count its instants "
                     "there (start nearer t = 0)", far, spacing, period);
            return refuse(c, "exit initialisation", why);
        }
    }
    int status = c->model->initialize(c);
    if (status >= HS_ERROR) return fail(c, status);
    if (c->exchange) {
        status = c->model->exchange->start(c);
        if (status >= HS_ERROR) return fail(c, status);
    }
    status = check_outputs(c, NAN);
    if (status >= HS_ERROR) return fail(c, status);
    c->common->mode = HS_MODE_STEP;
    c->common->t_next = c->common->t_start;
    c->common->started = 0;
    c->event_mode = 1;  /* Model Exchange: initialisation ends in event mode */
    c->stale = 1;
    return HS_OK;
}

int hs_terminate(hs_instance *c)
{
    if (c->common->mode != HS_MODE_STEP && c->common->mode != HS_MODE_ERROR)
        return refuse(c, "terminate", "only an initialised instance can be terminated");
    if (c->common->mode == HS_MODE_STEP) c->common->mode = HS_MODE_TERMINATED;
    return HS_OK;
}

int hs_reset(hs_instance *c)
{
    set_start_values(c);
    c->event_mode = 0;
    c->stale = 1;
    return HS_OK;
}

double hs_start_time(const hs_instance *c) { return c->common->t_start; }

/* the instance's time: where the next step starts, the start time before the first */
double hs_time(const hs_instance *c) { return c->common->started ? c->common->t_next : c->common->t_start; }

/* what a step from t by h must satisfy before the model steps: refused (HS_ERROR, the instance as it was) if not */
static int step_refused(hs_instance *c, double t, double h)
{
    hs_common *k = c->common;
    if (c->exchange)
        return hs_error(c, "step refused: the instance was instantiated for Model Exchange, which the importer "
                           "integrates (it sets the continuous states and gets the derivatives)");
    if (k->mode != HS_MODE_STEP)
        return refuse(c, "step", "stepping needs an initialised instance that is not terminated");
    if (!(isfinite(h) && h > 0.0)) {
        char why[160];
        snprintf(why, sizeof why, "the communication step size %g s must be a positive number", h);
        return refuse(c, "step", why);
    }
    /* a communication point must follow the previous step (or be the start time); a millionth of a step
       of slack absorbs the rounding of hosts that add up their steps */
    const double slack = 1e-6 * h + 1e-12 * fabs(t);
    if (!isfinite(t) || fabs(t - k->t_next) > slack) {
        char why[240];
        snprintf(why, sizeof why, "the communication point t = %.17g s does not follow the previous step, which "
                 "ended at t = %.17g s", t, k->t_next);
        return refuse(c, "step", why);
    }
    if (k->stop_defined && t + h > k->t_stop + slack) {
        char why[240];
        snprintf(why, sizeof why, "the step from t = %.17g s over %.17g s ends after the stop time %.17g s "
                 "the experiment was set up with", t, h, k->t_stop);
        return refuse(c, "step", why);
    }
    return HS_OK;
}

/* after the model stepped with status: its outputs checked, the instance's time moved on */
static int step_done(hs_instance *c, double t, double h, int status)
{
    hs_common *k = c->common;
    if (status >= HS_ERROR) return fail(c, status);
    status = check_outputs(c, t + h);
    if (status >= HS_ERROR) return fail(c, status);
    k->t_next = t + h;
    k->started = 1;
    k->steps += 1;
    return HS_OK;
}

int hs_do_step(hs_instance *c, double t, double h, int no_set_state_prior)
{
    (void)no_set_state_prior;
    const int refused = step_refused(c, t, h);
    if (refused != HS_OK) return refused;
    return step_done(c, t, h, c->model->step(c, t, h));
}


int hs_do_step_lanes(hs_instance *const *c, size_t n, double t, double h, int *status)
{
    int worst = HS_OK;
    for (size_t i0 = 0; i0 < n; i0 += HS_LANES_AT_ONCE) {
        const size_t m = n - i0 < HS_LANES_AT_ONCE ? n - i0 : HS_LANES_AT_ONCE;
        hs_instance *together[HS_LANES_AT_ONCE];
        size_t where[HS_LANES_AT_ONCE];
        int stepped[HS_LANES_AT_ONCE];
        int n_together = 0;
        const hs_model *model = NULL;
        for (size_t i = i0; i < i0 + m; i++) {
            status[i] = step_refused(c[i], t, h);
            if (status[i] != HS_OK) continue;
            if (c[i]->model->step_lanes != NULL && (model == NULL || c[i]->model == model)) {
                model = c[i]->model;
                where[n_together] = i;
                together[n_together++] = c[i];
            } else {
                status[i] = step_done(c[i], t, h, c[i]->model->step(c[i], t, h));
            }
        }
        if (n_together > 0) {
            model->step_lanes(together, n_together, t, h, stepped);
            for (int j = 0; j < n_together; j++) status[where[j]] = step_done(together[j], t, h, stepped[j]);
        }
        for (size_t i = i0; i < i0 + m; i++) worst = status[i] > worst ? status[i] : worst;
    }
    return worst;
}

/* -- variables --------------------------------------------------------------------------------- */

/* inlined where it is called: it is most of getting a Real's work per value */
static inline __attribute__((always_inline)) const hs_variable *variable(hs_instance *c, const char *function,
                                                                      unsigned int vr, int type)
{
    const hs_model *m = c->model;
    if (vr >= (unsigned int)m->n_variables) {
        hs_error(c, "%s refused: value reference %u is not a variable of %s (it has %d)", function, vr, m->name,
                 m->n_variables);
        return NULL;
    }
    const hs_variable *v = &m->variables[vr];
    const int kind = v->type == HS_ENUMERATION ? HS_INTEGER : v->type;
    if (kind != type) {
        static const char *names[] = {"a Real", "an Integer", "an Enumeration", "a String"};
        hs_error(c, "%s refused: %s is %s variable", function, v->name, names[v->type]);
        return NULL;
    }
    return v;
}

/* n > 0 values with a null array of references or values: refused, naming the call */
static int arrays_missing(hs_instance *c, const char *function, size_t n, const void *vr, const void *value)
{
    if (n == 0 || (vr != NULL && value != NULL)) return 0;
    hs_error(c, "%s refused: %zu values asked with a null array of %s", function, n,
             vr == NULL ? "value references" : "values");
    return 1;
}

/* May v be set now?  Parameters are fixed: only before initialisation ends. */
static int settable(hs_instance *c, const char *function, const hs_variable *v)
{
    const int mode = c->common->mode;
    if (v->causality == HS_OUTPUT) return hs_error(c, "%s refused: %s is an output", function, v->name);
    if (v->causality == HS_LOCAL)
        return hs_error(c, "%s refused: %s is a local variable, computed by the model (%s)", function, v->name,
                        v->description);
    if (mode == HS_MODE_TERMINATED || mode == HS_MODE_ERROR)
        return refuse(c, function, "no variable can be set now");
    if (v->causality == HS_PARAMETER && mode == HS_MODE_STEP)
        return hs_error(c, "%s refused: parameter %s has variability fixed, so it can be set only before "
                           "initialisation is exited (%s)", function, v->name, v->description);
    return HS_OK;
}

/* The locals, and in Model Exchange the outputs, are computed when read: in co-simulation when a local is
   asked for (the outputs before it in the list are the step's, which refreshing leaves alone), in Model
   Exchange when anything is asked for after the states, the time or an input changed. */
static int refresh(hs_instance *c, int outputs_too)
{
    const int status = c->model->refresh(c, outputs_too);
    if (status >= HS_ERROR) return fail(c, status);
    c->stale = 0;
    return HS_OK;
}

int hs_get_real(hs_instance *c, const unsigned int *vr, size_t n, double *value)
{
    if (arrays_missing(c, "get a Real", n, vr, value)) return HS_ERROR;
    unsigned int first_local = UINT_MAX;  /* co-simulation: a local at or past it is refreshed before it is read */
    if (c->model->refresh != NULL && c->common->mode == HS_MODE_STEP) {
        if (!c->exchange) first_local = c->first_local;
        else if (c->stale && refresh(c, 1) != HS_OK) return HS_ERROR;
    }
    /* the loop of every step: Reals below the first local (nothing to refresh), by the packed table */
    const unsigned int fast = first_local == UINT_MAX ? (unsigned int)c->model->n_variables : first_local;
    size_t i = 0;
    for (; i < n; i++) {
        const unsigned int r = vr[i];
        if (r >= fast || c->access[r].real < 0) break;
        value[i] = c->real[c->access[r].real];
    }
    if (i == n) return HS_OK;
    /* the rest one by one: a local refreshed before it is read, an error named */
    for (; i < n; i++) {
        const hs_variable *v = variable(c, "get a Real", vr[i], HS_REAL);
        if (v == NULL) return HS_ERROR;
        if (vr[i] >= first_local && v->causality == HS_LOCAL) {
            if (refresh(c, 0) != HS_OK) return HS_ERROR;
            first_local = UINT_MAX;
        }
        value[i] = c->real[v->index];
    }
    return HS_OK;
}

int hs_set_real(hs_instance *c, const unsigned int *vr, size_t n, const double *value)
{
    if (arrays_missing(c, "set a Real", n, vr, value)) return HS_ERROR;
    size_t i = 0;
    if (c->common->mode == HS_MODE_STEP) {  /* the inputs of every step, in range, by the packed table */
        for (; i < n; i++) {
            const unsigned int r = vr[i];
            if (r >= (unsigned int)c->model->n_variables) break;
            const hs_access *a = &c->access[r];
            const double x = value[i];
            if (!(a->input && x >= a->min && x <= a->max)) break;
            c->real[a->real] = x;
        }
    }
    /* the rest one by one, checked, the culprit named */
    for (; i < n; i++) {
        const hs_variable *v = variable(c, "set a Real", vr[i], HS_REAL);
        if (v == NULL) return HS_ERROR;
        if (settable(c, "set a Real", v) != HS_OK) return HS_ERROR;
        if (hs_check_real(c, v, value[i]) != HS_OK) return fail(c, HS_ERROR);
        c->real[v->index] = value[i];
    }
    c->stale = 1;
    return HS_OK;
}

int hs_get_integer(hs_instance *c, const unsigned int *vr, size_t n, int *value)
{
    if (arrays_missing(c, "get an Integer", n, vr, value)) return HS_ERROR;
    for (size_t i = 0; i < n; i++) {
        const hs_variable *v = variable(c, "get an Integer", vr[i], HS_INTEGER);
        if (v == NULL) return HS_ERROR;
        value[i] = c->integer[v->index];
    }
    return HS_OK;
}

int hs_set_integer(hs_instance *c, const unsigned int *vr, size_t n, const int *value)
{
    if (arrays_missing(c, "set an Integer", n, vr, value)) return HS_ERROR;
    for (size_t i = 0; i < n; i++) {
        const hs_variable *v = variable(c, "set an Integer", vr[i], HS_INTEGER);
        if (v == NULL) return HS_ERROR;
        if (settable(c, "set an Integer", v) != HS_OK) return HS_ERROR;
        if (check_integer(c, v, value[i]) != HS_OK) return fail(c, HS_ERROR);
        c->integer[v->index] = value[i];
    }
    return HS_OK;
}

int hs_get_boolean(hs_instance *c, const unsigned int *vr, size_t n, int *value)
{
    if (n == 0) return HS_OK;
    if (arrays_missing(c, "get a Boolean", n, vr, value)) return HS_ERROR;
    return hs_error(c, "get a Boolean refused: %s has no Boolean variables (value reference %u)", c->model->name,
                    vr[0]);
}

int hs_set_boolean(hs_instance *c, const unsigned int *vr, size_t n, const int *value)
{
    if (n == 0) return HS_OK;
    if (arrays_missing(c, "set a Boolean", n, vr, value)) return HS_ERROR;
    return hs_error(c, "set a Boolean refused: %s has no Boolean variables (value reference %u)", c->model->name,
                    vr[0]);
}

int hs_get_string(hs_instance *c, const unsigned int *vr, size_t n, const char **value)
{
    if (arrays_missing(c, "get a String", n, vr, value)) return HS_ERROR;
    for (size_t i = 0; i < n; i++) {
        const hs_variable *v = variable(c, "get a String", vr[i], HS_STRING);
        if (v == NULL) return HS_ERROR;
        value[i] = c->string + (size_t)v->index * HS_STRING_CAPACITY;
    }
    return HS_OK;
}

int hs_set_string(hs_instance *c, const unsigned int *vr, size_t n, const char *const *value)
{
    if (arrays_missing(c, "set a String", n, vr, value)) return HS_ERROR;
    for (size_t i = 0; i < n; i++) {
        const hs_variable *v = variable(c, "set a String", vr[i], HS_STRING);
        if (v == NULL) return HS_ERROR;
        if (settable(c, "set a String", v) != HS_OK) return HS_ERROR;
        if (value[i] == NULL) return fail(c, hs_error(c, "parameter %s: the string is a null pointer", v->name));
        if (strlen(value[i]) >= HS_STRING_CAPACITY)
            return fail(c, hs_error(c, "parameter %s: the string is longer than %d characters (%s)", v->name,
                                    HS_STRING_CAPACITY - 1, v->description));
        strcpy(c->string + (size_t)v->index * HS_STRING_CAPACITY, value[i]);
    }
    return HS_OK;
}

/* -- state ----------------------------------------------------------------------------------------- */

size_t hs_state_size(const hs_instance *c) { return c->data_size; }

int hs_get_state(hs_instance *c, void *state)
{
    if (state == NULL) return hs_error(c, "get the state refused: the state is a null pointer");
    memcpy(state, c->data, c->data_size);
    return HS_OK;
}

/* -- checks of a state that comes from outside: every value as if the user had given it ----------------- */

int hs_check_doubles(hs_instance *c, const char *field, const double *x, int n, double lo, double hi)
{
    for (int i = 0; i < n; i++) {
        if (isfinite(x[i]) && x[i] >= lo && x[i] <= hi) continue;
        char name[96];
        if (n > 1) snprintf(name, sizeof name, "%s[%d]", field, i);
        else snprintf(name, sizeof name, "%s", field);
        return hs_error(c, "%s refused: the state's %s field %s = %.17g is %s [%g, %g]", c->checking, c->model->name,
                        name, x[i], isfinite(x[i]) ? "outside its range" : "not a finite number in its range", lo, hi);
    }
    return HS_OK;
}

int hs_check_int(hs_instance *c, const char *field, long long value, long long lo, long long hi)
{
    if (value < lo || value > hi)
        return hs_error(c, "%s refused: the state's %s field %s = %lld is outside its range [%lld, %lld]", c->checking,
                        c->model->name, field, value, lo, hi);
    return HS_OK;
}

int hs_check_derived(hs_instance *c, hs_instance *fresh, const char *field, const void *at, size_t n)
{
    const size_t offset = (size_t)((const unsigned char *)at - (const unsigned char *)c->state);
    if (memcmp(at, (const unsigned char *)fresh->state + offset, n) != 0)
        return hs_error(c, "%s refused: the state's %s field %s is not what its parameters give (initialisation "
                           "computes it from them)", c->checking, c->model->name, field);
    return HS_OK;
}

int hs_refuse_field(hs_instance *c, const char *field, const char *why)
{
    return hs_error(c, "%s refused: the state's %s field %s %s", c->checking, c->model->name, field, why);
}

static int check_common(hs_instance *view)
{
    const hs_common *k = view->common;
    if (hs_check_int(view, "mode", k->mode, HS_MODE_INSTANTIATED, HS_MODE_ERROR) ||
        hs_check_int(view, "tolerance_defined", k->tolerance_defined, 0, 1) ||
        hs_check_int(view, "stop_defined", k->stop_defined, 0, 1) || hs_check_int(view, "started", k->started, 0, 1) ||
        hs_check_int(view, "samples", k->samples, 0, INT64_MAX) || hs_check_int(view, "steps", k->steps, 0, INT64_MAX) ||
        hs_check_doubles(view, "t_start", &k->t_start, 1, -DBL_MAX, DBL_MAX) ||
        hs_check_doubles(view, "t_next", &k->t_next, 1, k->t_start, DBL_MAX) ||
        hs_check_doubles(view, "t_stop", &k->t_stop, 1, k->stop_defined ? k->t_start : -DBL_MAX, DBL_MAX) ||
        hs_check_doubles(view, "tolerance", &k->tolerance, 1, k->tolerance_defined ? DBL_MIN : 0.0, DBL_MAX))
        return HS_ERROR;
    return HS_OK;
}

/* A sampled model's sample counter is derived: it counts the instants t_start + k T_s before t_next (the clock
   samples every instant of a step, hs_sampled_step), so a state's counter must be that count, within the one
   instant rounding may put on either side of t_next.  A counter beyond it would stop the controller silently
   (no instant ever comes), one short of it would sample again what was sampled. */
static int check_sample_counter(hs_instance *view)
{
    const hs_common *k = view->common;
    if (view->model->sample == NULL || view->common->mode == HS_MODE_ERROR) return HS_OK;
    const double period = view->real[0];
    const double elapsed = k->started ? k->t_next - k->t_start : 0.0;
    const double expected = elapsed > 0.0 ? ceil(elapsed / period - 1e-9) : 0.0;
    if (!(fabs((double)k->samples - expected) <= 1.0)) {
        char why[200];
        snprintf(why, sizeof why, "= %lld is not the %.0f sample instants of T_s = %g s from t_start = %.9g s to "
                 "t_next = %.9g s", (long long)k->samples, expected, period, k->t_start, k->t_next);
        return hs_refuse_field(view, "samples", why);
    }
    return HS_OK;
}

static int check_variables(hs_instance *view)
{
    const hs_model *m = view->model;
    const int mode = view->common->mode;
    for (int i = 0; i < m->n_variables; i++) {
        const hs_variable *v = &m->variables[i];
        if (v->type == HS_STRING) {
            if (memchr(view->string + (size_t)v->index * HS_STRING_CAPACITY, '\0', HS_STRING_CAPACITY) == NULL)
                return hs_error(view, "%s refused: the state's %s is not a string of at most %d characters",
                                view->checking, v->name, HS_STRING_CAPACITY - 1);
            continue;
        }
        if (mode == HS_MODE_ERROR) continue;  /* after an error the values are what they were when it happened */
        if (v->type == HS_REAL) {
            if ((v->causality == HS_OUTPUT || v->causality == HS_LOCAL) && mode != HS_MODE_STEP &&
                mode != HS_MODE_TERMINATED)
                continue;
            const double x = view->real[v->index];
            if (!(isfinite(x) && x >= v->min && x <= v->max))
                return hs_error(view, "%s refused: the state's %s %s = %.17g is %s [%g, %g] (%s)", view->checking,
                                (const char *const[]){"parameter", "input", "output", "local"}[v->causality],
                                v->name, x, isfinite(x) ? "outside its range" : "not a finite number in its range",
                                v->min, v->max, v->description);
        } else {
            const long long x = view->integer[v->index];
            if (x >= v->min && x <= v->max) continue;
            if (v->choices != NULL)
                return hs_error(view, "%s refused: the state's parameter %s = %lld is not one of %s (%s)",
                                view->checking, v->name, x, v->choices, v->description);
            return hs_error(view, "%s refused: the state's parameter %s = %lld is outside its range [%.10g, %.10g] "
                                  "(%s)", view->checking, v->name, x, v->min, v->max, v->description);
        }
    }
    return HS_OK;
}

/* An instance of c's model initialised from the parameters of the state view: what the state's derived fields
   must equal.  NULL where its parameters do not initialise the model (the view's message says why). */
static hs_instance *initialised_from(hs_instance *view)
{
    const hs_model *m = view->model;
    hs_instance *fresh = hs_instantiate_model(m, view->name, NULL, NULL, 0);
    if (fresh == NULL) {
        hs_error(view, "%s refused: no memory to check the state", view->checking);
        return NULL;
    }
    for (int i = 0; i < m->n_variables; i++) {
        const hs_variable *v = &m->variables[i];
        if (v->causality != HS_PARAMETER) continue;
        if (v->type == HS_REAL) fresh->real[v->index] = view->real[v->index];
        else if (v->type == HS_STRING)
            memcpy(fresh->string + (size_t)v->index * HS_STRING_CAPACITY,
                   view->string + (size_t)v->index * HS_STRING_CAPACITY, HS_STRING_CAPACITY);
        else fresh->integer[v->index] = view->integer[v->index];
    }
    fresh->common->t_start = view->common->t_start;
    fresh->common->mode = HS_MODE_INITIALIZATION;
    if (m->initialize(fresh) >= HS_ERROR) {
        hs_error(view, "%s refused: the state's parameters do not initialise %s (%s)", view->checking, m->name,
                 fresh->message);
        hs_free_instance(fresh);
        return NULL;
    }
    return fresh;
}

/* A data block of c's model, checked as if every value of it came from the user: its life cycle, every
   variable against its type and range, and in step mode the model's own state.  Logs the refusal, naming
   the field, and returns HS_ERROR; the instance is left as it was. */
static int check_block(hs_instance *c, const void *block, const char *function)
{
    hs_instance view = *c;
    const ptrdiff_t shift = (const unsigned char *)block - c->data;
    view.data = (unsigned char *)block;
    view.common = (hs_common *)view.data;
    view.real = (double *)((unsigned char *)c->real + shift);
    view.integer = (int32_t *)((unsigned char *)c->integer + shift);
    view.string = (char *)c->string + shift;
    view.state = (unsigned char *)c->state + shift;
    view.checking = function;
    int status = HS_OK;
    if (view.common->model_id != c->common->model_id)
        status = hs_error(&view, "%s refused: the state belongs to another model than %s", function, c->model->name);
    else if (check_common(&view) != HS_OK || check_variables(&view) != HS_OK || check_sample_counter(&view) != HS_OK)
        status = HS_ERROR;
    else if (view.common->mode == HS_MODE_STEP && c->model->check_state != NULL) {
        hs_instance *fresh = initialised_from(&view);
        status = fresh == NULL ? HS_ERROR : c->model->check_state(&view, fresh);
        hs_free_instance(fresh);
    }
    memcpy(c->message, view.message, sizeof c->message);
    return status;
}

int hs_set_state(hs_instance *c, const void *state)
{
    if (state == NULL) return hs_error(c, "set the state refused: the state is a null pointer");
    if (check_block(c, state, "set the state") != HS_OK) return HS_ERROR;
    memcpy(c->data, state, c->data_size);
    c->stale = 1;
    return HS_OK;
}

size_t hs_serialized_size(const hs_instance *c) { return sizeof(serial_header) + c->data_size; }

uint64_t hs_serialized_checksum(const void *data, size_t n) { return hs_state_checksum(data, n); }

int hs_serialize(hs_instance *c, const void *state, char *bytes, size_t size)
{
    if (state == NULL || bytes == NULL)
        return hs_error(c, "serialise the state refused: the %s is a null pointer", state == NULL ? "state" : "buffer");
    if (size < hs_serialized_size(c))
        return hs_error(c, "serialise the state refused: %zu bytes are too few (the state needs %zu)", size,
                        hs_serialized_size(c));
    serial_header header = {SERIAL_MAGIC, 0, ((const hs_common *)state)->model_id, c->data_size, 0};
    header.checksum = hs_state_checksum(state, c->data_size);
    memcpy(bytes, &header, sizeof header);
    memcpy(bytes + sizeof header, state, c->data_size);
    return HS_OK;
}

int hs_deserialize(hs_instance *c, const char *bytes, size_t size, void *state)
{
    serial_header header;
    if (bytes == NULL || state == NULL || size < sizeof header)
        return hs_error(c, "deserialise a state refused: %zu bytes are not a serialised state of %s", size,
                        c->model->name);
    memcpy(&header, bytes, sizeof header);
    if (header.magic != SERIAL_MAGIC || header.model_id != c->common->model_id || header.data_size != c->data_size ||
        size != sizeof header + c->data_size)
        return hs_error(c, "deserialise a state refused: the bytes are not a serialised state of this %s model "
                           "(another model, another build, or not a state at all)", c->model->name);
    /* the checksum finds a state damaged in storage; what a state holds is checked below, value by value */
    if (hs_state_checksum(bytes + sizeof header, c->data_size) != header.checksum)
        return hs_error(c, "deserialise a state refused: the serialised state is corrupted (checksum mismatch)");
    /* an aligned copy, checked as if it came from the user, before it is handed out */
    memcpy(state, bytes + sizeof header, c->data_size);
    return check_block(c, state, "deserialise a state");
}

/* -- for the models' C files and the bindings ------------------------------------------------------ */

const hs_model *hs_model_of(const hs_instance *c) { return c->model; }
int hs_mode(const hs_instance *c) { return c->common->mode; }
const char *hs_last_message(const hs_instance *c) { return c->message; }
double *hs_real(hs_instance *c) { return c->real; }
int32_t *hs_integer(hs_instance *c) { return c->integer; }
const char *hs_string(hs_instance *c, int index) { return c->string + (size_t)index * HS_STRING_CAPACITY; }
void *hs_model_state(hs_instance *c) { return c->state; }

/* -- the sample clock of the sampled controllers ------------------------------------------------- */

/* A sampled model samples at its own clock, t_start + k T_s: every sample instant in [t, t + h) is
   taken, each on the inputs held over the step; the outputs are those of the last sample.  A step
   shorter than T_s that holds no instant leaves the outputs held.  T_s is the model's first Real. */

/* the instants a step from t by h takes: refused (the instance as it was) if it holds more than the budget or
   the clock cannot count to it (the instants' numbers are 64-bit integers); else *end (an instant before it is
   this step's) and *first (the first instant this step may take) */
static int sample_window(hs_instance *c, double t, double h, double *end, double *first)
{
    const hs_common *k = c->common;
    const double period = c->real[0];
    *end = t + h - 1e-9 * period;  /* an instant within rounding of t + h belongs to the next step */
    const double span = (*end - k->t_start) / period;
    if (!(span < 9e18))
        return hs_error(c, "step refused: the step to t = %.9g s comes %.3g sample instants of T_s = %g s after "
                           "the start time %.9g s, more than the sample clock counts", t + h, span, period, k->t_start);
    *first = fmax((double)k->samples, ceil((t - k->t_start) / period - 1e-9));
    const double count = ceil(span) - *first;
    if (count > HS_SAMPLE_BUDGET)
        return hs_error(c, "step refused: the step from t = %.9g s over %g s holds %.3g sample instants of "
                           "T_s = %g s, more than the %d one step may take: take shorter communication steps",
                        t, h, count, period, HS_SAMPLE_BUDGET);
    return HS_OK;
}

/* whether the step from t has an instant left to take before end (instants missed, the host having skipped
   time: the clock resumes at first, the first one in this step) */
static int instant_due(hs_instance *c, double t, double end, double first)
{
    hs_common *k = c->common;
    const double period = c->real[0];
    for (;;) {
        const double instant = k->t_start + (double)k->samples * period;
        if (!(instant < end)) return 0;
        if (!(instant < t - 1e-9 * period)) return 1;
        k->samples = (int64_t)first;
    }
}

int hs_sampled_step(hs_instance *c, double t, double h)
{
    /* hs_sampled_step_lanes's clock for one instance, without its batch (a step of PI's loop 46 instructions less) */
    double end, first;
    const int window = sample_window(c, t, h, &end, &first);
    if (window != HS_OK) return window;
    while (instant_due(c, t, end, first)) {
        const int status = c->model->sample(c);
        if (status >= HS_ERROR) return status;
        c->common->samples += 1;
    }
    return HS_OK;
}

/* a law's outputs with every NaN one NaN, the one an invalid operation gives on x86-64 (its sign set: "-nan" in a
   message, as before): which operand's NaN an operation passes on is the compiler's choice of operand order,
   which the lanes' code need not share with the scalar's */
static void one_nan(double *out, int n)
{
    for (int i = 0; i < n; i++)
        if (isnan(out[i])) out[i] = -NAN;
}

int hs_sample_law(hs_instance *c, const hs_sampled_law *s)
{
    double in[HS_LAW_MAX_INPUTS], out[HS_LAW_MAX_OUTPUTS];
    const double *constants;
    const int status = s->before(c, in, &constants);
    if (status >= HS_ERROR) return status;
    s->law->evaluate(in, constants, out);
    one_nan(out, s->law->n_outputs);
    return s->after(c, in, out);
}

#if HS_VECTOR_LANES
/* the samples taken in lanes in this process (hs_law_lanes_done: the tests' proof that they were) */
static int64_t law_lanes_done;

/* one sample of 2 to 4 instances of one model, its law evaluated in lanes: each instance's before and after its
   own, status[l] hs_sample_law's (an instance whose before fails takes no part in the law) */
HS_LANES_TARGET static void sample_law_group(hs_instance *const *c, int m, const hs_sampled_law *s, int *status)
{
    const hs_law *law = s->law;
    double in[HS_LANES][HS_LAW_MAX_INPUTS], out[HS_LANES][HS_LAW_MAX_OUTPUTS];
    const double *constants[HS_LANES];
    hs_v vin[HS_LAW_MAX_INPUTS], vc[HS_LAW_MAX_CONSTANTS], vout[HS_LAW_MAX_OUTPUTS];
    int from = -1;  /* what a lane that takes no part repeats: an instance whose before succeeded */
    for (int l = 0; l < m; l++) {
        status[l] = s->before(c[l], in[l], &constants[l]);
        if (status[l] < HS_ERROR && from < 0) from = l;
    }
    if (from < 0) return;
    const double *x[HS_LANES], *k[HS_LANES];
    for (int l = 0; l < HS_LANES; l++) {
        const int j = l < m && status[l] < HS_ERROR ? l : from;
        x[l] = in[j], k[l] = constants[j];
    }
    /* each value's 4 lanes in one vector, value by value (the constants are most of it) */
    for (int i = 0; i < law->n_inputs; i++) vin[i] = (hs_v){x[0][i], x[1][i], x[2][i], x[3][i]};
    for (int i = 0; i < law->n_constants; i++) vc[i] = (hs_v){k[0][i], k[1][i], k[2][i], k[3][i]};
    law->evaluate_lanes((const double *)vin, (const double *)vc, (double *)vout);
    for (int i = 0; i < law->n_outputs; i++) {
        const hs_v v = vout[i];
        out[0][i] = v[0], out[1][i] = v[1], out[2][i] = v[2], out[3][i] = v[3];
    }
    for (int l = 0; l < m; l++) {
        if (status[l] >= HS_ERROR) continue;
        one_nan(out[l], law->n_outputs);
        status[l] = s->after(c[l], in[l], out[l]);
    }
    __atomic_fetch_add(&law_lanes_done, m, __ATOMIC_RELAXED);
}
#endif

HS_EXPORT int64_t hs_law_lanes_done(void)
{
#if HS_VECTOR_LANES
    return __atomic_load_n(&law_lanes_done, __ATOMIC_RELAXED);
#else
    return -1;
#endif
}

/* one sample of each of n instances of one model: 4 at a time in lanes where the model's law and the machine
   have them (a group of one alone), else each by the model's sample */
static void sample_together(hs_instance *const *c, int n, int *status)
{
#if HS_VECTOR_LANES
    const hs_sampled_law *s = c[0]->model->law;
    if (s != NULL && s->law->evaluate_lanes != NULL && hs_lanes_have_avx2()) {
        for (int i = 0; i < n; i += HS_LANES) {
            const int m = n - i < HS_LANES ? n - i : HS_LANES;
            if (m > 1) sample_law_group(c + i, m, s, status + i);
            else status[i] = c[i]->model->sample(c[i]);
        }
        return;
    }
#endif
    for (int i = 0; i < n; i++) status[i] = c[i]->model->sample(c[i]);
}

void hs_sampled_step_lanes(hs_instance *const *c, int n, double t, double h, int *status)
{
    /* each instance's clock; then, instant by instant, the instances due sample together */
    double end[HS_LANES_AT_ONCE], first[HS_LANES_AT_ONCE];
    for (int i = 0; i < n; i++) status[i] = sample_window(c[i], t, h, &end[i], &first[i]);
    for (;;) {
        hs_instance *due[HS_LANES_AT_ONCE];
        int where[HS_LANES_AT_ONCE], sampled[HS_LANES_AT_ONCE], m = 0;
        for (int i = 0; i < n; i++)
            if (status[i] == HS_OK && instant_due(c[i], t, end[i], first[i])) where[m] = i, due[m++] = c[i];
        if (m == 0) return;
        sample_together(due, m, sampled);
        for (int j = 0; j < m; j++) {
            if (sampled[j] >= HS_ERROR) status[where[j]] = sampled[j];
            else c[where[j]]->common->samples += 1;
        }
    }
}

/* -- Model Exchange ------------------------------------------------------------------------------ */

/* the name of the local variable of state i */
/* the local variable of state i (NULL: none, a model's table that lost it) */
static const hs_variable *state_variable(hs_instance *c, int i)
{
    const hs_model *m = c->model;
    const int index = m->exchange->state_index[i];
    for (int k = 0; k < m->n_variables; k++)
        if (m->variables[k].type == HS_REAL && m->variables[k].index == index) return &m->variables[k];
    return NULL;
}

static const char *state_name(hs_instance *c, int i)
{
    const hs_variable *v = state_variable(c, i);
    return v != NULL ? v->name : "?";
}

int hs_use_model_exchange(hs_instance *c)
{
    if (c->model->exchange == NULL)
        return hs_error(c, "%s offers co-simulation only: it has no Model Exchange interface", c->model->name);
    if (c->common->mode != HS_MODE_INSTANTIATED)
        return refuse(c, "Model Exchange", "an instance becomes one right after instantiation");
    c->exchange = 1;
    return HS_OK;
}

int hs_is_model_exchange(const hs_instance *c) { return c->exchange; }

/* a Model Exchange call: the instance must be one, initialised, and (phase 1) in event mode, (phase 2) in
   continuous-time mode, (0) in either */
static int me_call(hs_instance *c, const char *function, int phase)
{
    if (!c->exchange)
        return hs_error(c, "%s refused: the instance was instantiated for co-simulation (it steps itself)", function);
    if (c->common->mode != HS_MODE_STEP)
        return refuse(c, function, "Model Exchange calls need an initialised instance that is not terminated");
    if (phase == 1 && !c->event_mode)
        return hs_error(c, "%s refused: it needs event mode (the instance is in continuous-time mode; call "
                           "enter event mode first)", function);
    if (phase == 2 && c->event_mode)
        return hs_error(c, "%s refused: it needs continuous-time mode (the instance is in event mode; call "
                           "enter continuous-time mode first)", function);
    return HS_OK;
}

/* the importer's array has as many elements as the model has states (or event indicators) */
static int me_count(hs_instance *c, const char *function, const void *array, size_t n, int wanted, const char *what)
{
    if (n != (size_t)wanted)
        return hs_error(c, "%s refused: %zu %s asked, %s has %d", function, n, what, c->model->name, wanted);
    if (n > 0 && array == NULL) return hs_error(c, "%s refused: the array is a null pointer", function);
    return HS_OK;
}

int hs_me_enter_event_mode(hs_instance *c)
{
    if (me_call(c, "enter event mode", 0) != HS_OK) return HS_ERROR;
    c->event_mode = 1;
    return HS_OK;
}

/* The model has no discrete states and no time events: an event changes no value.  It reports the states'
   values changed all the same, so that the importer restarts its solver behind the event: an event is a kink
   of the right-hand side or an input's step, across which a multistep solver's history is wrong (fmusim and
   FMPy reset CVODE only when told). */
int hs_me_new_discrete_states(hs_instance *c, int *needs_update, int *terminate, int *nominals_changed,
                              int *values_changed, int *next_time_defined, double *next_time)
{
    if (me_call(c, "update the discrete states", 1) != HS_OK) return HS_ERROR;
    *needs_update = *terminate = *nominals_changed = *next_time_defined = 0;
    *values_changed = 1;
    *next_time = 0.0;
    return HS_OK;
}

int hs_me_enter_continuous_time_mode(hs_instance *c)
{
    if (me_call(c, "enter continuous-time mode", 1) != HS_OK) return HS_ERROR;
    c->event_mode = 0;
    return HS_OK;
}

int hs_me_completed_integrator_step(hs_instance *c, int *enter_event_mode, int *terminate)
{
    if (me_call(c, "complete an integrator step", 2) != HS_OK) return HS_ERROR;
    *enter_event_mode = *terminate = 0;
    int status = c->model->exchange->completed_step(c);
    if (status >= HS_ERROR) return fail(c, status);
    status = c->model->refresh(c, 1);
    if (status >= HS_ERROR) return fail(c, status);
    c->stale = 0;
    status = check_outputs(c, hs_time(c));
    return status >= HS_ERROR ? fail(c, status) : HS_OK;
}

int hs_me_set_time(hs_instance *c, double t)
{
    if (me_call(c, "set the time", 0) != HS_OK) return HS_ERROR;
    if (!isfinite(t) || t < c->common->t_start)
        return hs_error(c, "set the time refused: t = %.17g s is not a finite time at or after the start time %.17g s",
                        t, c->common->t_start);
    /* past the stop time is allowed: a variable-step solver's internal steps may overshoot the last output */
    c->common->t_next = t;
    c->common->started = 1;
    c->stale = 1;
    return HS_OK;
}

int hs_me_set_states(hs_instance *c, const double *x, size_t n)
{
    const hs_exchange *e = c->model->exchange;
    if (me_call(c, "set the continuous states", 0) != HS_OK ||
        me_count(c, "set the continuous states", x, n, e->n_states, "states") != HS_OK)
        return HS_ERROR;
    for (size_t i = 0; i < n; i++) {
        if (!isfinite(x[i]))
            return hs_error(c, "set the continuous states refused: state %s = %g is not a finite number",
                            state_name(c, (int)i), x[i]);
        const hs_variable *v = state_variable(c, (int)i);
        if (v != NULL && (x[i] < v->min || x[i] > v->max))
            return hs_error(c, "set the continuous states refused: state %s = %.17g %s is outside its range "
                               "[%g, %g] (%s): an integrator whose step is too long for the model's dynamics "
                               "puts a state there; take a smaller step (or, variable-step, a tighter tolerance)",
                            v->name, x[i], v->unit, v->min, v->max, v->description);
    }
    e->set_states(c, x);
    c->stale = 1;
    return HS_OK;
}

int hs_me_get_states(hs_instance *c, double *x, size_t n)
{
    const hs_exchange *e = c->model->exchange;
    if (me_call(c, "get the continuous states", 0) != HS_OK ||
        me_count(c, "get the continuous states", x, n, e->n_states, "states") != HS_OK)
        return HS_ERROR;
    e->get_states(c, x);
    return HS_OK;
}

int hs_me_nominals(hs_instance *c, double *x, size_t n)
{
    if (!c->exchange)
        return hs_error(c, "get the states' nominals refused: the instance was instantiated for "
                           "co-simulation");
    const hs_exchange *e = c->model->exchange;
    if (me_count(c, "get the states' nominals", x, n, e->n_states, "states") != HS_OK) return HS_ERROR;
    e->nominals(c, x);
    return HS_OK;
}

int hs_me_derivatives(hs_instance *c, double *dx, size_t n)
{
    const hs_exchange *e = c->model->exchange;
    if (me_call(c, "get the derivatives", 0) != HS_OK ||
        me_count(c, "get the derivatives", dx, n, e->n_states, "derivatives") != HS_OK)
        return HS_ERROR;
    const int status = e->derivatives(c, dx);
    return status >= HS_ERROR ? fail(c, status) : status;
}

int hs_me_event_indicators(hs_instance *c, double *z, size_t n)
{
    /* also of a co-simulation instance of such a model (FMI 3 declares event indicators as variables) */
    const hs_exchange *e = c->model->exchange;
    if (e == NULL)
        return hs_error(c, "get the event indicators refused: %s has no event indicators (co-simulation only)",
                        c->model->name);
    if (c->common->mode != HS_MODE_STEP)
        return refuse(c, "get the event indicators", "event indicators need an initialised instance that is not "
                                                   "terminated");
    if (me_count(c, "get the event indicators", z, n, e->n_event_indicators, "event indicators") != HS_OK)
        return HS_ERROR;
    const int status = e->event_indicators(c, z);
    return status >= HS_ERROR ? fail(c, status) : status;
}

int hs_directional_derivative(hs_instance *c, const unsigned int *unknown, size_t n_unknown,
                              const unsigned int *known, size_t n_known, const double *seed, double *out)
{
    const char *function = "get a directional derivative";
    if (c->model->directional == NULL)
        return hs_error(c, "%s is not supported: %s has no directional derivatives", function, c->model->name);
    if (c->common->mode != HS_MODE_STEP)
        return refuse(c, function, "directional derivatives need an initialised instance that is not terminated");
    if (arrays_missing(c, function, n_unknown, unknown, out) || arrays_missing(c, function, n_known, known, seed))
        return HS_ERROR;
    for (size_t i = 0; i < n_unknown + n_known; i++) {
        const unsigned int vr = i < n_unknown ? unknown[i] : known[i - n_unknown];
        if (variable(c, function, vr, HS_REAL) == NULL) return HS_ERROR;
    }
    for (size_t k = 0; k < n_known; k++)
        if (!isfinite(seed[k])) return hs_error(c, "%s refused: the seed of %s is not a finite number", function,
                                                c->model->variables[known[k]].name);
    const int status = c->model->directional(c, unknown, n_unknown, known, n_known, seed, out);
    return status >= HS_ERROR ? HS_ERROR : status;
}
