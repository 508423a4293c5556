/*
 * A generated control law, as the Python binding and the tests see it: named gains,
 * inputs and outputs over arrays of doubles (the generated header names every index).
 */
#ifndef HS_LAW_H
#define HS_LAW_H

#include "hs_component.h"
#include "hs_lanes.h"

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
    /* evaluate of 4 instances at once, in lanes (hs_lanes.h): in, c and out hold [n][4] doubles, lane l of each
       value at [i][l] (an array of hs_v), each lane's results evaluate's to the bit.  NULL without lanes. */
    void (*evaluate_lanes)(const double *in, const double *c, double *out);
} hs_law;

/* a generated law's lanes function where the build has lanes, else none (the generated hs_law's last field) */
#if HS_VECTOR_LANES
#define HS_LAW_LANES(function) function
#else
#define HS_LAW_LANES(function) NULL
#endif

/* the most inputs, outputs and constants a law has (hs_sample_law's arrays; each generated law checks its own
   sizes against them when it is compiled) */
enum { HS_LAW_MAX_INPUTS = 32, HS_LAW_MAX_OUTPUTS = 32, HS_LAW_MAX_CONSTANTS = 160 };

/* A sampled model's sample that evaluates one generated law between two parts of its own: before, from the
   instance's inputs and state, the law's inputs (and where its constants are); after, on the law's inputs
   and outputs, the state and outputs.  The model's sample is hs_sample_law; several instances' samples
   evaluate the law at once, in lanes (hs_sampled_step_lanes, the model's law). */
typedef struct hs_sampled_law {
    const hs_law *law;
    int (*before)(hs_instance *c, double *in, const double **constants);
    int (*after)(hs_instance *c, const double *in, const double *out);
} hs_sampled_law;

HS_HIDDEN_BEGIN
/* one sample of c by its law s: before, the law, after */
int hs_sample_law(hs_instance *c, const hs_sampled_law *s);
HS_HIDDEN_END

HS_EXPORT const hs_law *hs_law_at(int k);   /* NULL past the last */
/* how many samples the batched step took with their law in lanes in this process (-1: a core without lanes) */
HS_EXPORT int64_t hs_law_lanes_done(void);

#endif
