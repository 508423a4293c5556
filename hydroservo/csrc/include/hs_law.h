/*
 * A generated control law, as the Python binding and the tests see it: named gains,
 * inputs and outputs over arrays of doubles (the generated header names every index).
 */
#ifndef HS_LAW_H
#define HS_LAW_H

#include "hs_component.h"

typedef struct {
    const char *name;
    int n_gains;
    const char *const *gains;
    int n_inputs;
    const char *const *inputs;
    int n_outputs;
    const char *const *outputs;
    int n_constants;
    /* the parts that depend on gains and model constants only: once per run */
    void (*constants)(const double *gains, double *c);
    /* each sample */
    void (*evaluate)(const double *in, const double *c, double *out);
} hs_law;

HS_EXPORT const hs_law *hs_law_at(int k);   /* NULL past the last */

#endif
