/*
 * A PD position controller written by hand, with no part of this project's core: the tests' stand-in for a
 * controller FMU exported by another tool.  pd_fmi2.c and pd_fmi3.c give it the two FMI interfaces.
 *
 *     i_v = clip(K_p (y_r - y_m) + K_d (y_r_d1 - v_m), -i_max, i_max), sampled every T_s
 *
 * Its parameter "fault" injects what a foreign binary may do at t >= t_fault: 1 an error status with a
 * message, 2 a segmentation fault, 3 a doStep that never returns (it sleeps for ever).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

enum { VR_T_S, VR_K_P, VR_K_D, VR_I_MAX, VR_Y_R, VR_Y_R_D1, VR_Y_M, VR_V_M, VR_I_V, VR_T_FAULT, N_REALS };
enum { VR_FAULT = 100 };

typedef struct {
    double r[N_REALS];
    double start[N_REALS];
    int fault;
    double next;          /* the next sample instant */
    char message[256];
} pd_model;

/* the start values the modelDescription declares, compiled in as another tool's export would (a variant of the
   tests compiles its own: tests/foreign/build.py) */
#ifndef PD_I_MAX
#define PD_I_MAX 0.005
#endif
#ifndef PD_FAULT
#define PD_FAULT 0
#endif

static void pd_defaults(pd_model *m)
{
    static const double start[N_REALS] = {1e-3, 0.1, 0.0005, PD_I_MAX, 0, 0, 0, 0, 0, 0.5};
    memcpy(m->r, start, sizeof start);
    memcpy(m->start, start, sizeof start);
    m->fault = PD_FAULT;
    m->next = 0.0;
    m->message[0] = 0;
}

/* 0: done; 1: an error, m->message says which */
static int pd_step(pd_model *m, double t, double h)
{
    if (m->fault && t + 1e-12 >= m->r[VR_T_FAULT]) {
        if (m->fault == 1) {
            snprintf(m->message, sizeof m->message, "injected fault: the controller gives up at t = %g s", t);
            return 1;
        }
        if (m->fault == 2) {
            volatile int *nowhere = NULL;
            *nowhere = 1;
        }
        if (m->fault == 3) {
            /* blocked for good, as on a lock never released: the master's time limit is wall-clock, so it finds this
               as it finds an endless loop, and the tests' hung runs burn no CPU while it runs out */
            for (;;)
                sleep(1);
        }
    }
    if (!(m->r[VR_T_S] > 0.0)) {
        snprintf(m->message, sizeof m->message, "T_s = %g s must be positive", m->r[VR_T_S]);
        return 1;
    }
    while (m->next <= t + h - 1e-12) {  /* every sample instant k T_s within [t, t + h) */
        double u = m->r[VR_K_P] * (m->r[VR_Y_R] - m->r[VR_Y_M]) + m->r[VR_K_D] * (m->r[VR_Y_R_D1] - m->r[VR_V_M]);
        double limit = m->r[VR_I_MAX];
        m->r[VR_I_V] = u > limit ? limit : (u < -limit ? -limit : u);
        m->next += m->r[VR_T_S];
    }
    return 0;
}
