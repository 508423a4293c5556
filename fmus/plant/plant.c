/*
 * The Plant model: the hydraulic-mechanical system of the paper.  Its equations are
 * generated (plant_equations.c, from fmus/plant/model.py); this file checks the
 * relations between its parameters, sets up the state, and integrates it over each
 * communication step with RODAS.
 */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hs_component.h"
#include "hs_plant.h"
#include "hs_rodas.h"
#include "plant_equations.h"
#include "plant_vars.h"

/* The integrator's work budget per communication step: integration steps (accepted and
   rejected), a fixed part plus a part per second of the step.  A normal 1 ms step takes 1 to
   50; a run that needs more is stiff beyond the model's range and ends with an error instead
   of hanging the host. */
#define WORK_BUDGET_FIXED 20000
#define WORK_BUDGET_PER_SECOND 2e6
/* and at most this in any one step, however long: a second or so of work, never a host kept waiting */
#define WORK_BUDGET_MAX 2000000

typedef struct {
    double lagged[HS_PLANT_N_SENSED];  /* each sensor's first-order lag (hs_plant_sensed: what it measures) */
    double before[HS_PLANT_N_SENSED];  /* the physical values at the last communication point */
    uint64_t rng;             /* splitmix64 state of the pressure noise */
    int32_t modelled;
    int32_t pad;
} sensor_state;

typedef struct {
    sensor_state sensor;
    double s[HS_N_STATES];
    double atol[HS_N_STATES];
    double k[HS_PLANT_N_CONSTANTS];  /* the equations' constants, from the parameters (plant_equations.h) */
    double stroke;            /* |y| at which a chamber keeps 1 % of its mid-stroke volume */
    double floor;             /* gauge pressure at the vapour pressure (aerated chambers) */
    int32_t variant;
    int32_t aerated;
    hs_rodas rodas;
} plant_state;

static const char *const state_names[HS_N_STATES] = {"y", "v", "p_A", "p_B", "x_v", "v_v", "z"};

/* Where the second-order valve's spool can be.  Its command u = clip(K_v i_v, x_v_max) moves within
   a = x_v_max; from rest at one command (as initialisation puts it) and every later command within +-a,
   |x_v| <= a (1 + 2 L1) and |v_v| <= 2 a TV, where L1 is the L1 norm of the spool's impulse response h from
   command to position (unit static gain) and TV that of its derivative (h's total variation): for D < 1,
   with q = sqrt(1 - D^2), L1 = coth(pi D / (2 q)) and TV = 2 omega_v exp(-D atan(q/D)/q) / (1 - exp(-pi D/q));
   for D >= 1, L1 = 1 and TV <= 2 omega_v / e.  A state beyond, by 1 percent, no command history reaches: a
   forged state, or an integrator's step too long for the valve. */
#define HS_PI 3.14159265358979323846
static void spool_bounds(const double *r, double *x_max, double *v_max)
{
    const double a = r[HS_PLANT_x_v_max], d = r[HS_PLANT_D], w = r[HS_PLANT_omega_v];
    double l1 = 1.0, tv = 2.0 * w / exp(1.0);
    if (d < 1.0) {
        const double q = sqrt(1.0 - d * d);
        l1 = 1.0 / tanh(HS_PI * d / (2.0 * q));
        tv = 2.0 * w * exp(-d * atan2(q, d) / q) / (1.0 - exp(-HS_PI * d / q));
    }
    *x_max = 1.01 * a * (1.0 + 2.0 * l1);
    *v_max = 1.01 * 2.0 * a * tv;
}

/* 0 if the spool is where it can be (or has no dynamics), else 1 + the state beyond */
static int spool_beyond(const hs_instance *c, const double *s)
{
    if (hs_integer((hs_instance *)c)[HS_PLANT_valve] != HS_VALVEMODEL_SECOND_ORDER) return 0;
    double x_max, v_max;
    spool_bounds(hs_real((hs_instance *)c), &x_max, &v_max);
    if (!(fabs(s[HS_S_X_V]) <= x_max)) return 1 + HS_S_X_V;
    if (!(fabs(s[HS_S_V_V]) <= v_max)) return 1 + HS_S_V_V;
    return 0;
}

static int beyond_stroke(const double *s, const void *context)
{
    return fabs(s[HS_S_Y]) >= ((const plant_state *)context)->stroke;
}

/* the aerated chambers' equations hold above the vapour pressure only */
static int outside_domain(const double *s, const void *context)
{
    const plant_state *p = (const plant_state *)context;
    if (!p->aerated) return 0;
    if (!(s[HS_S_P_A] > p->floor)) return 1 + HS_S_P_A;
    if (!(s[HS_S_P_B] > p->floor)) return 1 + HS_S_P_B;
    return 0;
}

/* -- the sensors ------------------------------------------------------------------------------- */

static uint64_t splitmix64(uint64_t *x)
{
    uint64_t z = (*x += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

/* a standard normal number (Box-Muller on two uniform numbers in (0, 1)) */
static double gaussian(uint64_t *x)
{
    const double u1 = ((double)(splitmix64(x) >> 11) + 0.5) * 0x1.0p-53;
    const double u2 = ((double)(splitmix64(x) >> 11) + 0.5) * 0x1.0p-53;
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

/* The measurement outputs from the physical ones.  Ideal: the same.  Modelled: each value through a
   first-order lag of time constant tau_sensor, exact for a signal linear in time over the step; then
   the position quantised to y_resolution, and white noise of RMS p_noise on p_A and p_B (one new value
   per communication point; p_L_m is p_A_m - p_B_m, as from two transducers). */
static void sense(double *r, sensor_state *m, double h, int first)
{
    if (!m->modelled) {
        for (int j = 0; j < HS_PLANT_N_SENSED; j++) r[hs_plant_sensed[j][1]] = r[hs_plant_sensed[j][0]];
        return;
    }
    const double tau = r[HS_PLANT_tau_sensor];
    const int lag = !first && tau > 0.0;
    /* the lag's weights over this step, the same for every sensor: one exp a step */
    const double a = lag ? h / tau : 0.0, decay = lag ? exp(-a) : 0.0;
    const double ramp = a > 1e-8 ? 1.0 - (1.0 - decay) / a : 0.5 * a;
    for (int j = 0; j < HS_PLANT_N_SENSED; j++) {
        const double now = r[hs_plant_sensed[j][0]];
        if (!lag) {
            m->lagged[j] = now;
        } else {
            m->lagged[j] = decay * m->lagged[j] + (1.0 - decay) * m->before[j] + ramp * (now - m->before[j]);
        }
        m->before[j] = now;
        r[hs_plant_sensed[j][1]] = m->lagged[j];
    }
    const double q = r[HS_PLANT_y_resolution];
    if (q > 0.0) r[HS_PLANT_y_m] = q * nearbyint(r[HS_PLANT_y_m] / q);
    const double noise = r[HS_PLANT_p_noise];
    if (noise > 0.0) {
        r[HS_PLANT_p_A_m] += noise * gaussian(&m->rng);
        r[HS_PLANT_p_B_m] += noise * gaussian(&m->rng);
    }
    r[HS_PLANT_p_L_m] = r[HS_PLANT_p_A_m] - r[HS_PLANT_p_B_m];
}

static int plant_initialize(hs_instance *c)
{
    double *r = hs_real(c);
    const int32_t *k = hs_integer(c);
    plant_state *p = (plant_state *)hs_model_state(c);
    const double supply = r[HS_PLANT_p_s] - r[HS_PLANT_p_T];
    if (!(r[HS_PLANT_p_T] < r[HS_PLANT_p_s]))
        return hs_error(c, "parameter p_T = %g Pa: the tank pressure must be below the supply pressure "
                           "p_s = %g Pa", r[HS_PLANT_p_T], r[HS_PLANT_p_s]);
    if (fabs(r[HS_PLANT_p_L0]) > supply)
        return hs_error(c, "parameter p_L0 = %g Pa: the initial load pressure is beyond supply (|p_L0| must not "
                           "exceed p_s - p_T = %g Pa)", r[HS_PLANT_p_L0], supply);
    if (k[HS_PLANT_hydraulics] == HS_HYDRAULICSMODEL_TWO_CHAMBER_AERATED) {
        if (!(r[HS_PLANT_p_vap] < r[HS_PLANT_p_atm]))
            return hs_error(c, "parameter p_vap = %g Pa: the vapour pressure must be below the atmospheric pressure "
                               "p_atm = %g Pa", r[HS_PLANT_p_vap], r[HS_PLANT_p_atm]);
        if (!(r[HS_PLANT_p_crit] > r[HS_PLANT_p_atm]))
            return hs_error(c, "parameter p_crit = %g Pa: the pressure at which the air is dissolved must be above "
                               "the atmospheric pressure p_atm = %g Pa", r[HS_PLANT_p_crit], r[HS_PLANT_p_atm]);
    }
    const double half_stroke = r[HS_PLANT_V_t] / (2.0 * r[HS_PLANT_A]);
    if (fabs(r[HS_PLANT_y0]) >= half_stroke)
        return hs_error(c, "parameter y0 = %g m: the initial position leaves a chamber without volume (|y0| must be "
                           "below V_t/(2A) = %.4g m)", r[HS_PLANT_y0], half_stroke);
    memset(p, 0, sizeof *p);
    p->variant = HS_PLANT_VARIANT(k[HS_PLANT_friction], k[HS_PLANT_hydraulics], k[HS_PLANT_valve]);
    hs_plant_variants[p->variant].constants(r, p->k);
    p->stroke = 0.99 * half_stroke;
    p->aerated = k[HS_PLANT_hydraulics] == HS_HYDRAULICSMODEL_TWO_CHAMBER_AERATED;
    p->floor = r[HS_PLANT_p_vap] - r[HS_PLANT_p_atm];
    p->s[HS_S_Y] = r[HS_PLANT_y0];
    p->s[HS_S_V] = r[HS_PLANT_v0];
    if (k[HS_PLANT_hydraulics] != HS_HYDRAULICSMODEL_LOAD_PRESSURE) {
        const double mean = 0.5 * (r[HS_PLANT_p_s] + r[HS_PLANT_p_T]);
        p->s[HS_S_P_A] = mean + 0.5 * r[HS_PLANT_p_L0];
        p->s[HS_S_P_B] = mean - 0.5 * r[HS_PLANT_p_L0];
    } else {
        p->s[HS_S_P_A] = r[HS_PLANT_p_L0];
    }
    for (int i = 0; i < HS_N_STATES; i++) p->atol[i] = hs_state_scale[i] * r[HS_PLANT_rtol];
    p->rodas.n = HS_N_STATES;
    p->rodas.h = 1e-4;
    hs_plant_variants[p->variant].outputs(p->s, p->k, r);
    p->sensor.modelled = k[HS_PLANT_sensors] == HS_SENSORMODEL_MODELLED;
    p->sensor.rng = (uint64_t)k[HS_PLANT_noise_seed] * 0x2545F4914F6CDD1DULL + 1u;
    sense(r, &p->sensor, 0.0, 1);
    return HS_OK;
}

/* RODAS compiled for the Plant's states and the structure of its Jacobian (plant_equations.h: the valve's
   states lead), unrolled for them; a function of its own, so that benchmarks/breakdown.py can count it */
static __attribute__((noinline)) int plant_integrate(hs_rodas *w, double *s, double duration, const double *r,
                                                     const hs_plant_equations *eq, const double *atol,
                                                     int64_t budget, const plant_state *p)
{
    return hs_rodas_advance(w, s, duration, r, p->k, eq->rhs, eq->jacobian_and_rhs, r[HS_PLANT_rtol], atol, budget,
                            outside_domain, beyond_stroke, p, HS_N_STATES, HS_PLANT_N_LEAD, hs_plant_solve_order);
}

/* after the integration of a step: the outputs and sensors, and the integrator's status as the step's */
static int plant_finish(hs_instance *c, int status, double t, double h, int64_t budget)
{
    double *r = hs_real(c);
    plant_state *p = (plant_state *)hs_model_state(c);
    hs_plant_variants[p->variant].outputs(p->s, p->k, r);
    sense(r, &p->sensor, h, 0);
    switch (status) {
    case HS_RODAS_OK: return HS_OK;
    case HS_RODAS_STOPPED:
        return hs_error(c, "the piston reached the end of the stroke at y = %.6g m, t = %.9g s (a chamber kept less "
                           "than 1 percent of its volume V_t/2 -+ A y)", p->s[HS_S_Y], t + h);
    case HS_RODAS_STEP_UNDERFLOW:
        return hs_error(c, "the integrator's step size fell below 1e-14 s in the step from t = %.9g s (error "
                           "control failed on state %s)", t, state_names[p->rodas.worst]);
    default:
        if (budget == WORK_BUDGET_MAX)
            return hs_error(c, "the integrator took its %lld steps of one communication step, from t = %.9g s over "
                               "%g s, before reaching its end: take shorter communication steps (state %s)",
                            (long long)budget, t, h, state_names[p->rodas.worst]);
        return hs_error(c, "the integrator exceeded its work budget of %lld steps in the step from t = %.9g s of "
                           "%g s: the plant is too stiff to integrate (state %s; check beta, p_s, sigma_0 and "
                           "rtol)", (long long)budget, t, h, state_names[p->rodas.worst]);
    }
}

static int64_t plant_budget(double h)
{
    return (int64_t)fmin(WORK_BUDGET_FIXED + WORK_BUDGET_PER_SECOND * h, WORK_BUDGET_MAX);
}

static int plant_step(hs_instance *c, double t, double h)
{
    double *r = hs_real(c);
    plant_state *p = (plant_state *)hs_model_state(c);
    const int64_t budget = plant_budget(h);
    const int status = plant_integrate(&p->rodas, p->s, h, r, &hs_plant_variants[p->variant], p->atol, budget, p);
    return plant_finish(c, status, t, h, budget);
}

#if HS_VECTOR_LANES
/* the plants' steps integrated in lanes in this process (hs_plant_lanes_done: the tests' proof that they were) */
static int64_t lanes_done;

/* Up to 4 plants of one variant at once (the component layer's hs_do_step_lanes, the core library's batched
   step): their intervals integrated in lanes (hs_rodas_lanes_advance), then each plant's outputs, sensors and
   status as plant_step's.  A plant's results are plant_step's to the bit. */
HS_LANES_TARGET static void plant_step_group(hs_instance *const *c, int m, double t, double h, int *status)
{
    hs_rodas *w[HS_LANES];
    double *s[HS_LANES], rtol[HS_LANES];
    const double *atol[HS_LANES];
    const void *context[HS_LANES];
    hs_v r[HS_PLANT_N_REAL], k[HS_PLANT_N_CONSTANTS];
    int integrated[HS_LANES];
    for (int l = 0; l < HS_LANES; l++) {
        /* a lane beyond the group's plants repeats the first one, and takes no part */
        hs_instance *cl = c[l < m ? l : 0];
        plant_state *p = (plant_state *)hs_model_state(cl);
        const double *rl = hs_real(cl);
        w[l] = &p->rodas, s[l] = p->s, atol[l] = p->atol, context[l] = p, rtol[l] = rl[HS_PLANT_rtol];
        for (int i = 0; i < HS_PLANT_N_REAL; i++) r[i][l] = rl[i];
        for (int i = 0; i < HS_PLANT_N_CONSTANTS; i++) k[i][l] = p->k[i];
    }
    const plant_state *first = (const plant_state *)hs_model_state(c[0]);
    const hs_plant_lanes_equations *eq = &hs_plant_lanes_variants[first->variant];
    const int64_t budget = plant_budget(h);
    hs_rodas_lanes_advance(w, s, (1 << m) - 1, h, r, k, eq->rhs, eq->jacobian_and_rhs, rtol, atol, budget,
                           outside_domain, beyond_stroke, context, integrated, HS_N_STATES, HS_PLANT_N_LEAD,
                           hs_plant_solve_order);
    __atomic_fetch_add(&lanes_done, m, __ATOMIC_RELAXED);
    for (int l = 0; l < m; l++) status[l] = plant_finish(c[l], integrated[l], t, h, budget);
}

static void plant_step_lanes(hs_instance *const *c, int n, double t, double h, int *status)
{
    for (int i = 0; i < n;) {
        const int variant = ((const plant_state *)hs_model_state(c[i]))->variant;
        int m = 1;
        while (m < HS_LANES && i + m < n && ((const plant_state *)hs_model_state(c[i + m]))->variant == variant) m++;
        if (m == 1 || !hs_lanes_have_avx2()) {
            for (int l = 0; l < m; l++) status[i + l] = plant_step(c[i + l], t, h);
        } else {
            plant_step_group(c + i, m, t, h, status + i);
        }
        i += m;
    }
}
#endif

/* A state set from outside: what initialisation derives from the parameters as it derives it, the states
   finite and inside the model's domain, the integrator's proposal and counters sane (its other arrays are
   workspace, written before they are read). */
static int plant_check_state(hs_instance *c, hs_instance *fresh)
{
    const plant_state *p = (const plant_state *)hs_model_state(c), *f = (const plant_state *)hs_model_state(fresh);
    if (hs_check_derived(c, fresh, "atol", p->atol, sizeof p->atol) ||
        hs_check_derived(c, fresh, "k (the equations' constants)", p->k, sizeof p->k) ||
        hs_check_derived(c, fresh, "stroke", &p->stroke, sizeof p->stroke) ||
        hs_check_derived(c, fresh, "floor", &p->floor, sizeof p->floor) ||
        hs_check_derived(c, fresh, "variant", &p->variant, sizeof p->variant) ||
        hs_check_derived(c, fresh, "aerated", &p->aerated, sizeof p->aerated) ||
        hs_check_derived(c, fresh, "sensor.modelled", &p->sensor.modelled, sizeof p->sensor.modelled) ||
        hs_check_derived(c, fresh, "rodas.n", &p->rodas.n, sizeof p->rodas.n))
        return HS_ERROR;
    (void)f;
    if (hs_check_doubles(c, "s", p->s, HS_N_STATES, -DBL_MAX, DBL_MAX) ||
        hs_check_doubles(c, "s[y]", &p->s[HS_S_Y], 1, -p->stroke, p->stroke) ||
        (p->aerated && (hs_check_doubles(c, "s[p_A]", &p->s[HS_S_P_A], 1, nextafter(p->floor, HUGE_VAL), DBL_MAX) ||
                        hs_check_doubles(c, "s[p_B]", &p->s[HS_S_P_B], 1, nextafter(p->floor, HUGE_VAL), DBL_MAX))) ||
        hs_check_doubles(c, "sensor.lagged", p->sensor.lagged, HS_PLANT_N_SENSED, -DBL_MAX, DBL_MAX) ||
        hs_check_doubles(c, "sensor.before", p->sensor.before, HS_PLANT_N_SENSED, -DBL_MAX, DBL_MAX) ||
        hs_check_doubles(c, "rodas.h", &p->rodas.h, 1, HS_RODAS_H_MIN, DBL_MAX) ||
        hs_check_int(c, "rodas.accepted", p->rodas.accepted, 0, INT64_MAX) ||
        hs_check_int(c, "rodas.rejected", p->rodas.rejected, 0, INT64_MAX) ||
        hs_check_int(c, "rodas.worst", p->rodas.worst, 0, HS_N_STATES - 1))
        return HS_ERROR;
    const int spool = spool_beyond(c, p->s);
    if (spool) {
        double x_max, v_max;
        spool_bounds(hs_real(c), &x_max, &v_max);
        char why[200];
        snprintf(why, sizeof why, "= %.6g %s is beyond where the valve's commands can take it (at most %.6g %s from "
                 "commands within +-x_v_max, omega_v and D)", p->s[spool - 1], spool - 1 == HS_S_X_V ? "m" : "m/s",
                 spool - 1 == HS_S_X_V ? x_max : v_max, spool - 1 == HS_S_X_V ? "m" : "m/s");
        return hs_refuse_field(c, spool - 1 == HS_S_X_V ? "s[x_v]" : "s[v_v]", why);
    }
    return HS_OK;
}

/* -- the state as variables, Model Exchange and the directional derivatives ------------------------------

   The equations' domain ends at the stroke (a chamber without volume) and, in the aerated chambers, at the
   vapour pressure.  An integrator's trial state may lie beyond: there the equations are evaluated at the
   nearest state inside (a continuous extension), and an accepted step that ends beyond is an error, as it is
   in co-simulation.  The right-hand side is continuous across every switch of its form (plant_structure.json:
   the generated switches), so the relations are evaluated, never frozen: the event indicators make a
   variable-step solver stop at each kink and restart behind it. */

static const int state_local[HS_N_STATES] = {HS_PLANT_s_y, HS_PLANT_s_v, HS_PLANT_s_p_A, HS_PLANT_s_p_B,
                                             HS_PLANT_s_x_v, HS_PLANT_s_v_v, HS_PLANT_s_z};
static const int derivative_local[HS_N_STATES] = {HS_PLANT_der_s_y, HS_PLANT_der_s_v, HS_PLANT_der_s_p_A,
                                                  HS_PLANT_der_s_p_B, HS_PLANT_der_s_x_v, HS_PLANT_der_s_v_v,
                                                  HS_PLANT_der_s_z};
enum { N_INDICATORS = HS_PLANT_N_SWITCHES + 4 };

/* the state inside the domain nearest to p's (the same state where it is inside) */
static void inside(const plant_state *p, double *s)
{
    memcpy(s, p->s, sizeof p->s);
    s[HS_S_Y] = hs_clip(s[HS_S_Y], p->stroke);
    if (p->aerated) {
        const double above = nextafter(p->floor, HUGE_VAL);
        s[HS_S_P_A] = fmax(s[HS_S_P_A], above);
        s[HS_S_P_B] = fmax(s[HS_S_P_B], above);
    }
}

static int derivatives_at(hs_instance *c, const double *s, double *ds)
{
    const plant_state *p = (const plant_state *)hs_model_state(c);
    hs_plant_variants[p->variant].rhs(s, hs_real(c), p->k, ds);
    for (int i = 0; i < HS_N_STATES; i++)
        if (!isfinite(ds[i]))
            return hs_error(c, "the derivative of state %s is not a finite number at t = %.9g s (y = %g m, p_A = %g "
                               "Pa, p_B = %g Pa)", state_names[i], hs_time(c), s[HS_S_Y], s[HS_S_P_A], s[HS_S_P_B]);
    return HS_OK;
}

static int plant_refresh(hs_instance *c, int outputs_too)
{
    double *r = hs_real(c);
    plant_state *p = (plant_state *)hs_model_state(c);
    double s[HS_N_STATES], ds[HS_N_STATES];
    inside(p, s);
    if (outputs_too) {
        hs_plant_variants[p->variant].outputs(s, p->k, r);
        sense(r, &p->sensor, 0.0, 1);  /* Model Exchange: ideal sensors (plant_me_start) */
    }
    const int status = derivatives_at(c, s, ds);
    if (status >= HS_ERROR) return status;
    for (int i = 0; i < HS_N_STATES; i++) {
        r[state_local[i]] = p->s[i];
        r[derivative_local[i]] = ds[i];
    }
    return HS_OK;
}

static int plant_me_start(hs_instance *c)
{
    if (((const plant_state *)hs_model_state(c))->sensor.modelled)
        return hs_error(c, "parameter sensors = modelled: the sensors' lag, quantisation and noise are sampled at "
                           "communication points, which Model Exchange has none of; take sensors = ideal (or the "
                           "co-simulation interface)");
    return HS_OK;
}

static void plant_get_states(hs_instance *c, double *x)
{
    memcpy(x, ((const plant_state *)hs_model_state(c))->s, sizeof(double) * HS_N_STATES);
}

static void plant_set_states(hs_instance *c, const double *x)
{
    memcpy(((plant_state *)hs_model_state(c))->s, x, sizeof(double) * HS_N_STATES);
}

static void plant_nominals(hs_instance *c, double *x)
{
    (void)c;
    memcpy(x, hs_state_scale, sizeof hs_state_scale);
}

static int plant_derivatives(hs_instance *c, double *dx)
{
    double s[HS_N_STATES];
    inside((const plant_state *)hs_model_state(c), s);
    return derivatives_at(c, s, dx);
}

/* the generated switches of the equations, then both ends of the stroke (in mm) and each aerated chamber's
   floor (in MPa): dimensionless, as the generated ones are */
static int plant_event_indicators(hs_instance *c, double *z)
{
    const plant_state *p = (const plant_state *)hs_model_state(c);
    hs_plant_variants[p->variant].switches(p->s, hs_real(c), z);
    z[HS_PLANT_N_SWITCHES] = (p->stroke - p->s[HS_S_Y]) * 1e3;
    z[HS_PLANT_N_SWITCHES + 1] = (p->stroke + p->s[HS_S_Y]) * 1e3;
    z[HS_PLANT_N_SWITCHES + 2] = p->aerated ? (p->s[HS_S_P_A] - p->floor) * 1e-6 : 1.0;
    z[HS_PLANT_N_SWITCHES + 3] = p->aerated ? (p->s[HS_S_P_B] - p->floor) * 1e-6 : 1.0;
    return HS_OK;
}

static int plant_completed_step(hs_instance *c)
{
    const plant_state *p = (const plant_state *)hs_model_state(c);
    const int spool = spool_beyond(c, p->s);
    if (spool)
        return hs_error(c, "the valve spool's %s = %.6g at t = %.9g s is beyond where its commands can take it: the "
                           "integrator's step is too long for the valve's dynamics (omega_v = %g rad/s): take a "
                           "smaller step (a fixed-step solver) or a tighter tolerance", state_names[spool - 1],
                        p->s[spool - 1], hs_time(c), hs_real(c)[HS_PLANT_omega_v]);
    if (!beyond_stroke(p->s, p)) {
        const int chamber = outside_domain(p->s, p);
        if (chamber == 0) return HS_OK;
        return hs_error(c, "chamber %s reached the oil's vapour pressure at t = %.9g s (%s = %.6g Pa, the floor is "
                           "p_vap - p_atm = %.6g Pa): the integrator stepped out of the equations' domain; take a "
                           "tighter tolerance (a variable-step solver) or a smaller step (a fixed-step one)", chamber == 1 + HS_S_P_A ? "A" : "B", hs_time(c),
                        chamber == 1 + HS_S_P_A ? "p_A" : "p_B", p->s[chamber - 1], p->floor);
    }
    return hs_error(c, "the piston reached the end of the stroke at y = %.6g m, t = %.9g s (a chamber kept less "
                       "than 1 percent of its volume V_t/2 -+ A y)", p->s[HS_S_Y], hs_time(c));
}

/* What a value reference is to the equations: a state (0..n-1), an input (n..n+1), a physical output (its
   row + 100), a state derivative (its state + 200); -1 otherwise. */
static int role(hs_instance *c, unsigned int vr)
{
    const hs_variable *v = &hs_model_of(c)->variables[vr];
    const plant_state *p = (const plant_state *)hs_model_state(c);
    for (int i = 0; i < HS_N_STATES; i++) {
        if (v->index == state_local[i]) return i;
        if (v->index == derivative_local[i]) return 200 + i;
    }
    for (int k = 0; k < HS_PLANT_N_INPUTS; k++)
        if (v->index == hs_plant_inputs[k]) return HS_N_STATES + k;
    for (int j = 0; j < HS_PLANT_N_SENSED; j++)  /* a measured output is its physical one when sensors = ideal */
        if (v->index == hs_plant_sensed[j][1] && !p->sensor.modelled) {
            for (int row = 0; row < HS_PLANT_N_OUTPUT_ROWS; row++)
                if (hs_plant_output_rows[row] == hs_plant_sensed[j][0]) return 100 + row;
        }
    for (int row = 0; row < HS_PLANT_N_OUTPUT_ROWS; row++)
        if (v->index == hs_plant_output_rows[row]) return 100 + row;
    return -1;
}

/* d unknown / d known at the current state (inside the domain): the generated Jacobians of the right-hand
   side and of the outputs, with respect to the states and the inputs */
static int plant_directional(hs_instance *c, const unsigned int *unknown, size_t n_unknown, const unsigned int *known,
                             size_t n_known, const double *seed, double *out)
{
    enum { W = HS_N_STATES + HS_PLANT_N_INPUTS };
    const plant_state *p = (const plant_state *)hs_model_state(c);
    const hs_plant_equations *eq = &hs_plant_variants[p->variant];
    const double *r = hs_real(c);
    const hs_variable *vars = hs_model_of(c)->variables;
    double s[HS_N_STATES], ds[HS_N_STATES], jx[HS_N_STATES * HS_N_STATES], ju[HS_N_STATES * HS_PLANT_N_INPUTS];
    double jy[HS_PLANT_N_OUTPUT_ROWS * W];
    int columns[64];
    if (n_known > 64) return hs_error(c, "get a directional derivative refused: %zu knowns, at most 64", n_known);
    for (size_t k = 0; k < n_known; k++) {
        columns[k] = role(c, known[k]);
        if (columns[k] < 0 || columns[k] >= W)
            return hs_error(c, "get a directional derivative refused: %s is not a known of the equations (a state "
                               "s_* or an input)", vars[known[k]].name);
    }
    inside(p, s);
    eq->jacobian_and_rhs(s, r, p->k, jx, ds);
    eq->input_jacobian(s, r, ju);
    eq->output_jacobian(s, r, jy);
    for (size_t i = 0; i < n_unknown; i++) {
        const int row = role(c, unknown[i]);
        if (row < 0 || (row >= HS_N_STATES && row < 100))
            return hs_error(c, "get a directional derivative refused: %s is not an unknown of the equations (a "
                               "derivative der(s_*), an output%s or a state)", vars[unknown[i]].name,
                            p->sensor.modelled ? " other than the sensors' *_m with sensors = modelled" : "");
        double sum = 0.0;
        for (size_t k = 0; k < n_known; k++) {
            const int col = columns[k];
            double d;
            if (row < HS_N_STATES) d = row == col;
            else if (row >= 200) d = col < HS_N_STATES ? jx[(row - 200) * HS_N_STATES + col]
                                                       : ju[(row - 200) * HS_PLANT_N_INPUTS + col - HS_N_STATES];
            else d = jy[(row - 100) * W + col];
            sum += d * seed[k];
        }
        out[i] = sum;
    }
    return HS_OK;
}

static const hs_exchange plant_exchange = {
    HS_N_STATES, N_INDICATORS, state_local, derivative_local, plant_me_start, plant_get_states, plant_set_states,
    plant_nominals, plant_derivatives, plant_event_indicators, plant_completed_step,
};

const hs_model hs_model_plant = {
    .name = "Plant", .n_variables = HS_PLANT_N_VARIABLES, .variables = hs_plant_variables,
    .n_real = HS_PLANT_N_REAL, .n_integer = HS_PLANT_N_INTEGER, .n_string = HS_PLANT_N_STRING,
    .state_size = sizeof(plant_state), .initialize = plant_initialize, .step = plant_step,
    .check_state = plant_check_state, .refresh = plant_refresh, .directional = plant_directional,
    .exchange = &plant_exchange,
#if HS_VECTOR_LANES
    .step_lanes = plant_step_lanes,
#endif
};

/* -- direct access for the tests and the Python binding: the equations of a variant -------------------- */

/* how many plant steps the batched step took in lanes in this process (-1: a core without lanes) */
HS_EXPORT int64_t hs_plant_lanes_done(void)
{
#if HS_VECTOR_LANES
    return __atomic_load_n(&lanes_done, __ATOMIC_RELAXED);
#else
    return -1;
#endif
}

HS_EXPORT int hs_plant_n_states(void) { return HS_N_STATES; }

HS_EXPORT int hs_plant_n_variants(void) { return HS_PLANT_N_VARIANTS; }

HS_EXPORT const char *hs_plant_variant_name(int variant) { return hs_plant_variants[variant].name; }

/* (each with its constants from the parameters in r, as initialisation computes them) */
HS_EXPORT void hs_plant_rhs(int variant, const double *s, const double *r, double *ds)
{
    double k[HS_PLANT_N_CONSTANTS];
    hs_plant_variants[variant].constants(r, k);
    hs_plant_variants[variant].rhs(s, r, k, ds);
}

HS_EXPORT void hs_plant_jacobian(int variant, const double *s, const double *r, double *jac)
{
    double k[HS_PLANT_N_CONSTANTS], ds[HS_N_STATES];
    hs_plant_variants[variant].constants(r, k);
    hs_plant_variants[variant].jacobian_and_rhs(s, r, k, jac, ds);
}

HS_EXPORT void hs_plant_outputs(int variant, const double *s, double *r)
{
    double k[HS_PLANT_N_CONSTANTS];
    hs_plant_variants[variant].constants(r, k);
    hs_plant_variants[variant].outputs(s, k, r);
}

/* the state of an instance (for tests that check the integrator against a reference solver) */
HS_EXPORT int hs_plant_state(hs_instance *c, double *s, int64_t *counters)
{
    const plant_state *p = (const plant_state *)hs_model_state(c);
    memcpy(s, p->s, sizeof p->s);
    counters[0] = p->rodas.accepted;
    counters[1] = p->rodas.rejected;
    return HS_OK;
}

/* the orifice's signed square root (for the tests of its shape) */
HS_EXPORT double hs_plant_signed_sqrt(double dp, double dp_lam) { return hs_ssqrt(dp, dp_lam); }

/* the equations' exp (for the test of its accuracy) */
HS_EXPORT double hs_plant_exp(double x) { return hs_exp(x); }
