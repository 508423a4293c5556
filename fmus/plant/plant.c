/*
 * The Plant model: the hydraulic-mechanical system of the paper.  Its equations are
 * generated (plant_equations.c, from hydroservo/plant_model.py); this file checks the
 * relations between its parameters, sets up the state, and integrates it over each
 * communication step with RODAS.
 */
#include <float.h>
#include <math.h>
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
    double stroke;            /* |y| at which a chamber keeps 1 % of its mid-stroke volume */
    double floor;             /* gauge pressure at the vapour pressure (aerated chambers) */
    int32_t variant;
    int32_t aerated;
    hs_rodas rodas;
} plant_state;

static const char *const state_names[HS_N_STATES] = {"y", "v", "p_A", "p_B", "x_v", "v_v", "z"};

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
    for (int j = 0; j < HS_PLANT_N_SENSED; j++) {
        const double now = r[hs_plant_sensed[j][0]];
        if (first || tau <= 0.0) {
            m->lagged[j] = now;
        } else {
            const double a = h / tau, decay = exp(-a);
            const double ramp = a > 1e-8 ? 1.0 - (1.0 - decay) / a : 0.5 * a;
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
    hs_plant_variants[p->variant].outputs(p->s, r);
    p->sensor.modelled = k[HS_PLANT_sensors] == HS_SENSORMODEL_MODELLED;
    p->sensor.rng = (uint64_t)k[HS_PLANT_noise_seed] * 0x2545F4914F6CDD1DULL + 1u;
    sense(r, &p->sensor, 0.0, 1);
    return HS_OK;
}

static int plant_step(hs_instance *c, double t, double h)
{
    double *r = hs_real(c);
    plant_state *p = (plant_state *)hs_model_state(c);
    const hs_plant_equations *eq = &hs_plant_variants[p->variant];
    const int64_t budget = (int64_t)fmin(WORK_BUDGET_FIXED + WORK_BUDGET_PER_SECOND * h, WORK_BUDGET_MAX);
    const int status = hs_rodas_advance(&p->rodas, p->s, h, r, eq->rhs, eq->jacobian, r[HS_PLANT_rtol], p->atol,
                                        budget, outside_domain, beyond_stroke, p);
    eq->outputs(p->s, r);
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

/* A state set from outside: what initialisation derives from the parameters as it derives it, the states
   finite and inside the model's domain, the integrator's proposal and counters sane (its other arrays are
   workspace, written before they are read). */
static int plant_check_state(hs_instance *c, hs_instance *fresh)
{
    const plant_state *p = (const plant_state *)hs_model_state(c), *f = (const plant_state *)hs_model_state(fresh);
    if (hs_check_derived(c, fresh, "atol", p->atol, sizeof p->atol) ||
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
        hs_check_doubles(c, "rodas.h", &p->rodas.h, 1, DBL_MIN, DBL_MAX) ||
        hs_check_int(c, "rodas.accepted", p->rodas.accepted, 0, INT64_MAX) ||
        hs_check_int(c, "rodas.rejected", p->rodas.rejected, 0, INT64_MAX) ||
        hs_check_int(c, "rodas.worst", p->rodas.worst, 0, HS_N_STATES - 1))
        return HS_ERROR;
    return HS_OK;
}

const hs_model hs_model_plant = {
    "Plant", HS_PLANT_N_VARIABLES, hs_plant_variables, HS_PLANT_N_REAL, HS_PLANT_N_INTEGER, HS_PLANT_N_STRING,
    sizeof(plant_state), plant_initialize, plant_step, NULL, plant_check_state,
};

/* -- direct access for the tests and the Python binding: the equations of a variant -------------------- */

HS_EXPORT int hs_plant_n_states(void) { return HS_N_STATES; }

HS_EXPORT int hs_plant_n_variants(void) { return HS_PLANT_N_VARIANTS; }

HS_EXPORT const char *hs_plant_variant_name(int variant) { return hs_plant_variants[variant].name; }

HS_EXPORT void hs_plant_rhs(int variant, const double *s, const double *r, double *ds)
{
    hs_plant_variants[variant].rhs(s, r, ds);
}

HS_EXPORT void hs_plant_jacobian(int variant, const double *s, const double *r, double *jac)
{
    hs_plant_variants[variant].jacobian(s, r, jac);
}

HS_EXPORT void hs_plant_outputs(int variant, const double *s, double *r)
{
    hs_plant_variants[variant].outputs(s, r);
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
