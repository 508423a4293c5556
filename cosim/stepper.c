/*
 * The co-simulation master's stepping loop, compiled.
 *
 * It knows FMI 2.0 and 3.0 co-simulation functions and columns of a table, nothing of what
 * the participants model: each participant is a component pointer with its fmi2SetReal,
 * fmi2DoStep and fmi2GetReal (an FMU's, or anything with their shapes) or, where its abi is
 * CS_ABI_FMI3, its fmi3SetFloat64, fmi3DoStep and fmi3GetFloat64 (CS_ABI_CLOCKED:
 * fmi3ActivateModelPartition of its clock in place of fmi3DoStep, a Scheduled Execution FMU
 * ticked once per step), the columns its
 * inputs read and the column where its outputs start.  cosim/master.py plans the columns
 * and calls this function chunk by chunk.
 *
 * Row j of the table holds every output at the communication point t_(k0+j); the points
 * lie on a grid of whole nanoseconds, t_k = (t0_ns + k h_ns) / 1e9 (the times of libcosim,
 * to the last bit), and each step goes from one point to the next exactly.
 *
 * Schemes: Jacobi steps every participant on row k.  Gauss-Seidel steps them in order on
 * row k too, except that a participant's discrete outputs (a sampled controller's held
 * command) are copied back into row k as soon as it has stepped, so the participants after
 * it read the command of this step: the sampled-data loop without computation delay.
 */
#include <stddef.h>
#include <stdint.h>

#if defined(_WIN32)
#define CS_EXPORT __declspec(dllexport)
#else
#define CS_EXPORT __attribute__((visibility("default")))
#endif

typedef int (*cs_set_real)(void *c, const unsigned int *vr, size_t n, const double *value);
typedef int (*cs_get_real)(void *c, const unsigned int *vr, size_t n, double *value);
typedef int (*cs_do_step)(void *c, double t, double h, int no_set_state_prior);
/* FMI 3.0's shapes: a count of values beside the value references, and doStep's out-arguments */
typedef int (*cs_set_float64)(void *c, const unsigned int *vr, size_t n, const double *value, size_t n_values);
typedef int (*cs_get_float64)(void *c, const unsigned int *vr, size_t n, double *value, size_t n_values);
typedef int (*cs_do_step3)(void *c, double t, double h, _Bool no_set_state_prior, _Bool *event_handling_needed,
                           _Bool *terminate, _Bool *early_return, double *last_successful_time);
typedef int (*cs_activate)(void *c, unsigned int clock, double t);

/* the shapes of a participant's functions (cosim.master.ABI: the same numbers): fmi2's; fmi3's; fmi3's with
   a clock's activation (Scheduled Execution) in place of its step */
typedef enum { CS_ABI_FMI2 = 2, CS_ABI_FMI3 = 3, CS_ABI_CLOCKED = 4 } cs_abi;

typedef struct {
    void *component;
    cs_set_real set_real;
    cs_get_real get_real;
    cs_do_step do_step;
    int64_t n_inputs;
    const unsigned int *input_vr;
    const int64_t *input_column;
    int64_t n_outputs;
    const unsigned int *output_vr;
    int64_t output_column;        /* the outputs fill columns output_column ... + n_outputs - 1 */
    int64_t n_discrete;
    const int64_t *discrete_column;
    int64_t abi;                  /* the shapes of its functions: one of cs_abi */
    int64_t clock;                /* CS_ABI_CLOCKED: the value reference of the clock do_step activates */
    const int64_t *output_columns; /* the column of each output read, where the master reads only some of them
                                      (nothing records or consumes the others); NULL: all, from output_column on */
    const double *input_scale;    /* per input, the participant's value per unit of the connection's (a port
                                     renamed into another unit); NULL: every input as it comes */
    const double *output_scale;   /* per output read, the connection's value per unit of the participant's;
                                     NULL: every output as it comes */
} cs_participant;

/* the calls of participant q on one of its instances, component (q->component, or a lane's: cs_run_lanes) */
static int set_inputs(const cs_participant *q, void *component, const double *values)
{
    if (q->abi != CS_ABI_FMI2)
        return ((cs_set_float64)(void *)q->set_real)(component, q->input_vr, (size_t)q->n_inputs, values,
                                                    (size_t)q->n_inputs);
    return q->set_real(component, q->input_vr, (size_t)q->n_inputs, values);
}

static int do_step(const cs_participant *q, void *component, double t, double h)
{
    if (q->abi == CS_ABI_CLOCKED) return ((cs_activate)(void *)q->do_step)(component, (unsigned int)q->clock, t);
    if (q->abi == CS_ABI_FMI3) {
        _Bool event, terminate, early;
        double last;
        return ((cs_do_step3)(void *)q->do_step)(component, t, h, 1, &event, &terminate, &early, &last);
    }
    return q->do_step(component, t, h, 1);
}

static int get_outputs(const cs_participant *q, void *component, double *values)
{
    if (q->abi != CS_ABI_FMI2)
        return ((cs_get_float64)(void *)q->get_real)(component, q->output_vr, (size_t)q->n_outputs, values,
                                                    (size_t)q->n_outputs);
    return q->get_real(component, q->output_vr, (size_t)q->n_outputs, values);
}

/* an instance's inputs from the row now, scaled: its set call's status (0 where it has no inputs) */
static inline int inputs_from(const cs_participant *q, void *component, const double *now, double *buffer)
{
    if (q->n_inputs == 0) return 0;
    for (int64_t j = 0; j < q->n_inputs; j++) buffer[j] = now[q->input_column[j]];
    if (q->input_scale != NULL)
        for (int64_t j = 0; j < q->n_inputs; j++) buffer[j] *= q->input_scale[j];
    return set_inputs(q, component, buffer);
}

/* an instance's outputs into the row next, scaled, and in Gauss-Seidel its discrete ones back into now: its get
   call's status */
static inline int outputs_into(const cs_participant *q, void *component, double *now, double *next, double *buffer,
                               int64_t gauss_seidel)
{
    int status;
    if (q->output_columns == NULL) {
        status = get_outputs(q, component, next + q->output_column);
        if (q->output_scale != NULL)
            for (int64_t j = 0; j < q->n_outputs; j++) next[q->output_column + j] *= q->output_scale[j];
    } else {
        status = get_outputs(q, component, buffer);
        for (int64_t j = 0; j < q->n_outputs; j++)
            next[q->output_columns[j]] = q->output_scale != NULL ? buffer[j] * q->output_scale[j] : buffer[j];
    }
    if (status <= 1 && gauss_seidel)
        for (int64_t j = 0; j < q->n_discrete; j++) now[q->discrete_column[j]] = next[q->discrete_column[j]];
    return status;
}

/* where a run stopped: the step, the participant, the call (0 fmi2SetReal, 1 fmi2DoStep, 2 fmi2GetReal) */
typedef struct {
    int64_t step;
    int64_t participant;
    int64_t call;
    int64_t status;
} cs_failure;

/* Step k0 ... k1 - 1.  rows holds k1 - k0 + 1 rows of n_columns; row 0 (the point k0) must be filled.
   buffer has room for the largest participant's inputs and for the outputs it reads of any participant whose
   output_columns are given.  Returns 0, or the status (> fmi2Warning) of
   the call that failed, described in failure; *done counts the completed steps. */
CS_EXPORT int64_t cs_run(const cs_participant *p, int64_t n_participants, int64_t gauss_seidel, int64_t t0_ns,
                         int64_t h_ns, int64_t k0, int64_t k1, double *rows, int64_t n_columns, double *buffer,
                         cs_failure *failure, int64_t *done)
{
    *done = 0;
    for (int64_t k = k0; k < k1; k++) {
        const double t = (double)(t0_ns + k * h_ns) / 1e9;
        const double h = (double)(t0_ns + (k + 1) * h_ns) / 1e9 - t;
        double *now = rows + (k - k0) * n_columns;
        double *next = now + n_columns;
        for (int64_t i = 0; i < n_participants; i++) {
            const cs_participant *q = &p[i];
            int status = inputs_from(q, q->component, now, buffer);
            if (status > 1) {
                failure->step = k, failure->participant = i, failure->call = 0, failure->status = status;
                return status;
            }
            status = do_step(q, q->component, t, h);
            if (status > 1) {
                failure->step = k, failure->participant = i, failure->call = 1, failure->status = status;
                return status;
            }
            status = outputs_into(q, q->component, now, next, buffer, gauss_seidel);
            if (status > 1) {
                failure->step = k, failure->participant = i, failure->call = 2, failure->status = status;
                return status;
            }
        }
        *done += 1;
    }
    return 0;
}

/* A batched step of one participant's instances in several lanes at once: n components from one communication
   point, status[i] what do_step would return for components[i] (a core library's hs_do_step_lanes). */
typedef int (*cs_step_lanes)(void *const *components, size_t n, double t, double h, int *status);

/* lane l failed at step k in participant i's call (0 set, 1 step, 2 get) with status: it stops */
static void fail_lane(cs_failure *failure, int64_t *alive, int64_t *live, int64_t k, int64_t i, int64_t call,
                      int64_t status)
{
    failure->step = k, failure->participant = i, failure->call = call, failure->status = status;
    *alive = 0;
    *live -= 1;
}

/* cs_run of n_lanes loops of the same participants at once, in lockstep: lane l's instance of participant i is
   components[i * n_lanes + l] (the functions and columns of p[i] serve every lane).  A participant with
   step_lanes[i] steps its live lanes in one call; the others lane by lane.  rows holds n_lanes tables of
   lane_rows >= k1 - k0 + 1 rows of n_columns one after another, row 0 of each filled; alive[l] is 1 for a lane that steps,
   and set to 0 where a call of it fails (failure[l] says where); done[l] counts its completed steps.  A lane
   that fails stops; the others go on.  Returns the number of lanes alive at the end. */
CS_EXPORT int64_t cs_run_lanes(const cs_participant *p, int64_t n_participants, void *const *components,
                               const cs_step_lanes *step_lanes, int64_t n_lanes, int64_t gauss_seidel,
                               int64_t t0_ns, int64_t h_ns, int64_t k0, int64_t k1, double *rows, int64_t lane_rows,
                               int64_t n_columns, double *buffer, int64_t *alive, cs_failure *failure, int64_t *done)
{
    void *together[n_lanes > 0 ? n_lanes : 1];
    int64_t lane_of[n_lanes > 0 ? n_lanes : 1];
    int status_of[n_lanes > 0 ? n_lanes : 1];
    const int64_t table = lane_rows * n_columns;
    int64_t live = 0;
    for (int64_t l = 0; l < n_lanes; l++) {
        done[l] = 0;
        live += alive[l] != 0;
    }
    for (int64_t k = k0; k < k1 && live > 0; k++) {
        const double t = (double)(t0_ns + k * h_ns) / 1e9;
        const double h = (double)(t0_ns + (k + 1) * h_ns) / 1e9 - t;
        for (int64_t i = 0; i < n_participants; i++) {
            const cs_participant *q = &p[i];
            void *const *instance = components + i * n_lanes;
            /* its inputs, lane by lane; its step, the live lanes at once or one by one; its outputs */
            for (int64_t l = 0; l < n_lanes; l++) {
                if (!alive[l]) continue;
                const int status = inputs_from(q, instance[l], rows + l * table + (k - k0) * n_columns, buffer);
                if (status > 1) fail_lane(&failure[l], &alive[l], &live, k, i, 0, status);
            }
            int64_t m = 0;
            for (int64_t l = 0; l < n_lanes; l++)
                if (alive[l]) together[m] = instance[l], lane_of[m++] = l;
            if (step_lanes != NULL && step_lanes[i] != NULL) {
                if (m > 0) step_lanes[i](together, (size_t)m, t, h, status_of);
            } else {
                for (int64_t j = 0; j < m; j++) status_of[j] = do_step(q, together[j], t, h);
            }
            for (int64_t j = 0; j < m; j++)
                if (status_of[j] > 1) fail_lane(&failure[lane_of[j]], &alive[lane_of[j]], &live, k, i, 1, status_of[j]);
            for (int64_t l = 0; l < n_lanes; l++) {
                if (!alive[l]) continue;
                double *now = rows + l * table + (k - k0) * n_columns;
                const int status = outputs_into(q, instance[l], now, now + n_columns, buffer, gauss_seidel);
                if (status > 1) fail_lane(&failure[l], &alive[l], &live, k, i, 2, status);
            }
        }
        for (int64_t l = 0; l < n_lanes; l++) done[l] += alive[l] != 0;
    }
    return live;
}
