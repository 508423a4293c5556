/*
 * The Reference model: y_r(t) with its first five time derivatives, exact.
 *
 * Sine: offset + amplitude sin(2 pi f t + phase).  Point-to-point: levels joined by
 * transitions of the degree-11 "smoothstep" polynomial whose first five derivatives
 * vanish at both ends, so y_r ... y_r^(5) are continuous (the sixth derivative jumps,
 * which no controller uses).  Table: the quintic spline through (table_times,
 * table_values), y_r ... y_r^(4) continuous at every time of the table (y_r^(5) is
 * piecewise linear), at rest at both ends (y_r^(1) = y_r^(2) = 0 there: the duty cycle
 * starts and ends standing), held at its first value before the first time and at its
 * last after the last; at those two ends y_r^(3) and y_r^(4) may step.
 */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hs_component.h"
#include "reference_vars.h"

#define MAX_LEVELS 256
#define MAX_TABLE 256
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
    /* the table's spline: its times and, per piece, the quintic in s = (t - t_i)/(t_(i+1) - t_i), ascending */
    int32_t n_table;
    int32_t pad2;
    double table_end;         /* the table's last position, held after its last time */
    double table_t[MAX_TABLE];
    double table_a[MAX_TABLE - 1][6];
} reference_state;

/* The quintic on [t0, t0 + h] with value, slope and curvature y, m, c at both ends, as ascending coefficients in
   s = (t - t0)/h (the quintic Hermite form) */
static void quintic(double y0, double m0, double c0, double y1, double m1, double c1, double h, double *a)
{
    const double d = y1 - y0, hm0 = h * m0, hm1 = h * m1, hc0 = h * h * c0, hc1 = h * h * c1;
    a[0] = y0;
    a[1] = hm0;
    a[2] = 0.5 * hc0;
    a[3] = 10.0 * d - 6.0 * hm0 - 4.0 * hm1 - 1.5 * hc0 + 0.5 * hc1;
    a[4] = -15.0 * d + 8.0 * hm0 + 7.0 * hm1 + 1.5 * hc0 - hc1;
    a[5] = 6.0 * d - 3.0 * hm0 - 3.0 * hm1 - 0.5 * hc0 + 0.5 * hc1;
}

/* The third and fourth derivatives of that quintic at its end s = 1 (left) or its start s = 0, as coefficients over
   (y0, m0, c0, y1, m1, c1) */
static void jerk_rows(double h, int left, double *third, double *fourth)
{
    const double a3[6] = {-10.0, -6.0 * h, -1.5 * h * h, 10.0, -4.0 * h, 0.5 * h * h};
    const double a4[6] = {15.0, 8.0 * h, 1.5 * h * h, -15.0, 7.0 * h, -h * h};
    const double a5[6] = {-6.0, -3.0 * h, -0.5 * h * h, 6.0, -3.0 * h, 0.5 * h * h};
    const double h3 = h * h * h, h4 = h3 * h;
    for (int j = 0; j < 6; j++) {
        third[j] = (left ? 6.0 * a3[j] + 24.0 * a4[j] + 60.0 * a5[j] : 6.0 * a3[j]) / h3;
        fourth[j] = (left ? 24.0 * a4[j] + 120.0 * a5[j] : 24.0 * a4[j]) / h4;
    }
}

/* The spline through (t_i, y_i): the slopes and curvatures at the n - 2 inner times such that the third and fourth
   derivatives are continuous there, slope and curvature zero at both ends; Gaussian elimination with partial
   pivoting of the 2 (n - 2) equations */
static int table_spline(hs_instance *c, reference_state *p, const double *y)
{
    const int n = p->n_table, N = 2 * (n - 2);
    double *m = (double *)calloc((size_t)(2 * n), sizeof(double));
    double *A = N > 0 ? (double *)calloc((size_t)N * (size_t)(N + 1), sizeof(double)) : NULL;
    if (m == NULL || (N > 0 && A == NULL)) {
        free(m);
        free(A);
        return hs_error(c, "parameter table_times: no memory for the spline of %d points", n);
    }
    double *cv = m + n;
#define AT(r, k) A[(size_t)(r) * (size_t)(N + 1) + (size_t)(k)]
    for (int i = 1; i < n - 1; i++) {
        double l3[6], l4[6], r3[6], r4[6];
        jerk_rows(p->table_t[i] - p->table_t[i - 1], 1, l3, l4);
        jerk_rows(p->table_t[i + 1] - p->table_t[i], 0, r3, r4);
        for (int row = 0; row < 2; row++) {
            const double *L = row ? l4 : l3, *R = row ? r4 : r3;
            const int r = 2 * (i - 1) + row;
            /* the left piece's unknowns are those of knots (i - 1, i), the right one's of (i, i + 1): L - R = 0 */
            const int knots[3] = {i - 1, i, i + 1};
            const double coef[3][3] = {{L[0], L[1], L[2]}, {L[3] - R[0], L[4] - R[1], L[5] - R[2]},
                                       {-R[3], -R[4], -R[5]}};
            for (int q = 0; q < 3; q++) {
                const int knot = knots[q];
                AT(r, N) -= coef[q][0] * y[knot];
                if (knot >= 1 && knot <= n - 2) {
                    AT(r, 2 * (knot - 1)) += coef[q][1];
                    AT(r, 2 * (knot - 1) + 1) += coef[q][2];
                }
            }
        }
    }
    int singular = 0;
    for (int col = 0; col < N && !singular; col++) {
        int best = col;
        for (int r = col + 1; r < N; r++)
            if (fabs(AT(r, col)) > fabs(AT(best, col))) best = r;
        if (!(fabs(AT(best, col)) > 0.0)) {
            singular = 1;
            break;
        }
        if (best != col)
            for (int k = col; k <= N; k++) {
                const double swap = AT(col, k);
                AT(col, k) = AT(best, k);
                AT(best, k) = swap;
            }
        for (int r = col + 1; r < N; r++) {
            const double f = AT(r, col) / AT(col, col);
            if (f == 0.0) continue;
            for (int k = col; k <= N; k++) AT(r, k) -= f * AT(col, k);
        }
    }
    if (!singular) {
        for (int r = N - 1; r >= 0; r--) {
            double acc = AT(r, N);
            for (int k = r + 1; k < N; k++) acc -= AT(r, k) * AT(k, N);
            AT(r, N) = acc / AT(r, r);
        }
        for (int i = 1; i < n - 1; i++) {
            m[i] = AT(2 * (i - 1), N);
            cv[i] = AT(2 * (i - 1) + 1, N);
        }
        for (int i = 0; i < n - 1; i++)
            quintic(y[i], m[i], cv[i], y[i + 1], m[i + 1], cv[i + 1], p->table_t[i + 1] - p->table_t[i],
                    p->table_a[i]);
    }
#undef AT
    free(m);
    free(A);
    if (singular) return hs_error(c, "parameter table_times: the spline's equations are singular");
    for (int i = 0; i < n - 1; i++)
        for (int j = 0; j < 6; j++)
            if (!isfinite(p->table_a[i][j]))
                return hs_error(c, "parameter table_values: the spline through the table is not finite");
    return HS_OK;
}

/* y_r and its derivatives 1..5 on the table's spline at t */
static void table_evaluate(const reference_state *p, double t, double *out)
{
    const int n = p->n_table;
    for (int d = 0; d < N_OUT; d++) out[d] = 0.0;
    if (t <= p->table_t[0]) {
        out[0] = p->table_a[0][0];
        return;
    }
    if (t >= p->table_t[n - 1]) {
        out[0] = p->table_end;
        return;
    }
    int lo = 0, hi = n - 1;  /* table_t[lo] <= t < table_t[hi] */
    while (hi - lo > 1) {
        const int mid = (lo + hi) / 2;
        if (p->table_t[mid] <= t) lo = mid;
        else hi = mid;
    }
    const double h = p->table_t[lo + 1] - p->table_t[lo], s = (t - p->table_t[lo]) / h;
    const double *a = p->table_a[lo];
    double scale = 1.0;
    for (int d = 0; d < N_OUT; d++) {
        /* the d-th derivative in s of sum a_j s^j by Horner's rule, then per second */
        double acc = 0.0;
        for (int j = 5; j >= d; j--) {
            double falling = 1.0;
            for (int q = 0; q < d; q++) falling *= (double)(j - q);
            acc = acc * s + falling * a[j];
        }
        out[d] = acc * scale;
        scale /= h;
    }
}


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
        /* between two numbers: blanks and at most one comma (two commas leave a number out) */
        int commas = 0;
        while (*p == ' ' || *p == ',' || *p == '\t' || *p == '\n' || *p == '\r') commas += *p++ == ',';
        if (commas > (n > 0 && *p != '\0' ? 1 : 0))
            return hs_error(c, "parameter %s: \"%.60s\" leaves a number out (a comma with none before or after it)",
                            name, text);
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
    if (k[HS_REFERENCE_shape] == HS_REFERENCESHAPE_TABLE) {
        table_evaluate(p, t, out);
        return;
    }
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
    double values[MAX_TABLE];
    int n_values = 0;
    if (parse_list(c, "table_times", hs_string(c, HS_REFERENCE_table_times), p->table_t, MAX_TABLE, &p->n_table) !=
            HS_OK ||
        parse_list(c, "table_values", hs_string(c, HS_REFERENCE_table_values), values, MAX_TABLE, &n_values) != HS_OK)
        return HS_ERROR;
    if (p->n_table < 2) return hs_error(c, "parameter table_times: a table needs at least two times");
    for (int i = 0; i < p->n_table; i++) {
        if (fabs(p->table_t[i]) > 1e9)
            return hs_error(c, "parameter table_times: time %d = %g s lies outside [-1e9, 1e9] s", i, p->table_t[i]);
        if (i > 0 && !(p->table_t[i] - p->table_t[i - 1] >= 1e-6))
            return hs_error(c, "parameter table_times: time %d = %.9g s does not follow time %d = %.9g s by at least "
                               "1e-6 s (the times must increase)", i, p->table_t[i], i - 1, p->table_t[i - 1]);
    }
    if (n_values != p->n_table)
        return hs_error(c, "parameter table_values: needs one value per time of table_times (%d times, %d values)",
                        p->n_table, n_values);
    for (int i = 0; i < p->n_table; i++)
        if (fabs(values[i]) > 1.0)
            return hs_error(c, "parameter table_values: value %d = %g m lies outside [-1, 1] m", i, values[i]);
    if (table_spline(c, p, values) != HS_OK) return HS_ERROR;
    p->table_end = values[p->n_table - 1];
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
    return hs_check_derived(c, fresh, "levels, times, table and polynomials", p, sizeof *p);
}

const hs_model hs_model_reference = {
    .name = "Reference", .n_variables = HS_REFERENCE_N_VARIABLES, .variables = hs_reference_variables,
    .n_real = HS_REFERENCE_N_REAL, .n_integer = HS_REFERENCE_N_INTEGER, .n_string = HS_REFERENCE_N_STRING,
    .state_size = sizeof(reference_state), .initialize = reference_initialize, .step = reference_step,
    .check_state = reference_check_state,
};
