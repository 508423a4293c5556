/*
 * The Reference model: y_r(t) with its first five time derivatives, exact.
 *
 * Sine: offset + amplitude sin(2 pi f t + phase).  Point-to-point: levels joined by
 * transitions of the degree-11 "smoothstep" polynomial whose first five derivatives
 * vanish at both ends, so y_r ... y_r^(5) are continuous (the sixth derivative jumps,
 * which no controller uses).
 */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hs_component.h"
#include "reference_vars.h"

#define MAX_LEVELS 256
#define N_OUT 6
#define N_COEFF 12   /* degree 11 */

typedef struct {
    int32_t n_levels;
    int32_t pad;
    double levels[MAX_LEVELS];
    double times[MAX_LEVELS];
    double omega;
    /* the smoothstep polynomial and its derivatives 1..5, ascending powers */
    double s[N_OUT][N_COEFF];
} reference_state;

static void smoothstep(reference_state *p)
{
    /* S(0) = 0, S(1) = 1, S^(k)(0) = S^(k)(1) = 0 for k <= 5: coefficients of tau^(6 + k) */
    const int n = 5;
    double binomial[12][12];
    for (int i = 0; i < 12; i++) {
        binomial[i][0] = 1.0;
        for (int j = 1; j <= i; j++) binomial[i][j] = binomial[i - 1][j - 1] + (j < i ? binomial[i - 1][j] : 0.0);
    }
    memset(p->s, 0, sizeof p->s);
    for (int k = 0; k <= n; k++)
        p->s[0][n + 1 + k] = binomial[n + k][k] * binomial[2 * n + 1][n - k] * (k % 2 ? -1.0 : 1.0);
    for (int d = 1; d < N_OUT; d++)
        for (int j = 1; j < N_COEFF; j++) p->s[d][j - 1] = p->s[d - 1][j] * j;
}

/* Horner's rule from the top coefficient, as numpy's polyval */
static double polyval(const double *c, int n, double x)
{
    double acc = c[n - 1];
    for (int i = n - 2; i >= 0; i--) acc = c[i] + acc * x;
    return acc;
}

/* Parse the numbers of a String parameter (separated by spaces or commas). */
static int parse_list(hs_instance *c, const char *name, const char *text, double *out, int capacity, int *count)
{
    const char *p = text;
    int n = 0;
    for (;;) {
        while (*p == ' ' || *p == ',' || *p == '\t' || *p == '\n' || *p == '\r') p++;
        if (*p == '\0') break;
        if (n == capacity)
            return hs_error(c, "parameter %s: more than %d values in \"%.60s\"", name, capacity, text);
        char *end = NULL;
        /* decimal numbers only: strtod would also read hexadecimal ("0x10") and words ("inf", "nan") */
        const char *digits = p + (*p == '+' || *p == '-');
        const int decimal = (*digits >= '0' && *digits <= '9') || (*digits == '.' && digits[1] >= '0' && digits[1] <= '9');
        const int hexadecimal = digits[0] == '0' && (digits[1] == 'x' || digits[1] == 'X');
        errno = 0;
        const double value = decimal && !hexadecimal ? strtod(p, &end) : 0.0;
        if (!decimal || hexadecimal || end == p ||
            (*end != '\0' && *end != ' ' && *end != ',' && *end != '\t' && *end != '\n' && *end != '\r'))
            return hs_error(c, "parameter %s: \"%.60s\" is not a list of decimal numbers (at \"%.20s\")", name, text,
                            p);
        /* ERANGE also marks an underflow (1e-320 is a subnormal, 1e-400 rounds to zero): finite numbers both */
        if (!isfinite(value) || (errno == ERANGE && fabs(value) > 1.0))
            return hs_error(c, "parameter %s: %.20s is not a finite number", name, p);
        out[n++] = value;
        p = end;
    }
    *count = n;
    return HS_OK;
}

static void evaluate(const hs_instance *c, const reference_state *p, const double *r, const int32_t *k, double t,
                     double *out)
{
    (void)c;
    if (k[HS_REFERENCE_shape] == HS_REFERENCESHAPE_SINE) {
        const double arg = p->omega * t + r[HS_REFERENCE_phase];
        const double s = sin(arg), co = cos(arg), a = r[HS_REFERENCE_amplitude], w = p->omega;
        /* d^n/dt^n sin = sin, cos, -sin, -cos, sin, cos ... times w^n */
        out[0] = r[HS_REFERENCE_offset] + a * s;
        out[1] = a * w * co;
        out[2] = -a * (w * w) * s;
        out[3] = -a * (w * w * w) * co;
        out[4] = a * (w * w * w * w) * s;
        out[5] = a * (w * w * w * w * w) * co;
        return;
    }
    const double transition = r[HS_REFERENCE_transition];
    out[0] = p->levels[0];
    for (int j = 1; j < N_OUT; j++) out[j] = 0.0;
    for (int i = 0; i < p->n_levels - 1; i++) {
        const double start = p->times[i];
        if (t < start) break;
        const double step = p->levels[i + 1] - p->levels[i];
        const double tau = (t - start) / transition;
        if (tau >= 1.0) {
            out[0] += step;
            continue;
        }
        double scale = step;
        for (int d = 0; d < N_OUT; d++) {
            out[d] += scale * polyval(p->s[d], N_COEFF - d, tau);
            scale /= transition;
        }
    }
}

static void publish(hs_instance *c, double t)
{
    double out[N_OUT];
    double *r = hs_real(c);
    evaluate(c, (const reference_state *)hs_model_state(c), r, hs_integer(c), t, out);
    r[HS_REFERENCE_y_r] = out[0];
    r[HS_REFERENCE_y_r_d1] = out[1];
    r[HS_REFERENCE_y_r_d2] = out[2];
    r[HS_REFERENCE_y_r_d3] = out[3];
    r[HS_REFERENCE_y_r_d4] = out[4];
    r[HS_REFERENCE_y_r_d5] = out[5];
}

static int reference_initialize(hs_instance *c)
{
    reference_state *p = (reference_state *)hs_model_state(c);
    const double *r = hs_real(c);
    int n_times = 0;
    memset(p, 0, sizeof *p);
    /* both lists are checked whatever the shape, so that a malformed one never waits for a switch */
    if (parse_list(c, "levels", hs_string(c, HS_REFERENCE_levels), p->levels, MAX_LEVELS, &p->n_levels) != HS_OK ||
        parse_list(c, "times", hs_string(c, HS_REFERENCE_times), p->times, MAX_LEVELS, &n_times) != HS_OK)
        return HS_ERROR;
    if (p->n_levels < 1) return hs_error(c, "parameter levels: needs at least one level");
    for (int i = 0; i < p->n_levels; i++)
        if (fabs(p->levels[i]) > 1.0)
            return hs_error(c, "parameter levels: level %d = %g m lies outside [-1, 1] m", i, p->levels[i]);
    if (n_times != p->n_levels - 1)
        return hs_error(c, "parameter times: needs one switching time fewer than levels (%d levels, %d times)",
                        p->n_levels, n_times);
    for (int i = 0; i < n_times; i++) {
        if (fabs(p->times[i]) > 1e9)
            return hs_error(c, "parameter times: switching time %d = %g s lies outside [-1e9, 1e9] s", i, p->times[i]);
        if (i > 0 && p->times[i] - p->times[i - 1] < r[HS_REFERENCE_transition])
            return hs_error(c, "parameter times: switching times %g s and %g s are closer than the transition time "
                               "%g s", p->times[i - 1], p->times[i], r[HS_REFERENCE_transition]);
    }
    p->omega = 2.0 * 3.141592653589793 * r[HS_REFERENCE_frequency];
    smoothstep(p);
    publish(c, hs_start_time(c));
    return HS_OK;
}

static int reference_step(hs_instance *c, double t, double h)
{
    publish(c, t + h);
    return HS_OK;
}

/* A state set from outside: everything the Reference keeps is what initialisation derives from its parameters. */
static int reference_check_state(hs_instance *c, hs_instance *fresh)
{
    const reference_state *p = (const reference_state *)hs_model_state(c);
    return hs_check_derived(c, fresh, "levels, times and polynomials", p, sizeof *p);
}

const hs_model hs_model_reference = {
    .name = "Reference", .n_variables = HS_REFERENCE_N_VARIABLES, .variables = hs_reference_variables,
    .n_real = HS_REFERENCE_N_REAL, .n_integer = HS_REFERENCE_N_INTEGER, .n_string = HS_REFERENCE_N_STRING,
    .state_size = sizeof(reference_state), .initialize = reference_initialize, .step = reference_step,
    .check_state = reference_check_state,
};
