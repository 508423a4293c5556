/*
 * Forged serialised states against a native FMU, in a host of plain C (and, built with the sanitizers, under
 * AddressSanitizer and UndefinedBehaviorSanitizer: tools/sanitizers.sh).
 *
 *     state_fuzz BINARY MODEL GUID [FLIPS [WORDS]]
 *
 * It runs the FMU for 20 ms, serialises its state, and then, for every aligned 4-byte word of the state's data,
 * sets it to INT32_MAX, INT32_MIN and all ones; for every aligned 8-byte word, to NaN, infinity, -1e308, all
 * ones and zero (unless WORDS is 0); and FLIPS times (default 2000, seeded) flips 1 to 8 random bits.  Each time it writes the
 * checksum anew (as anyone can: it is not a secret) and asks the FMU to deserialise the bytes, set the state and take a
 * step.  What is wanted: every call returns (no crash, no hang); a refusal is fmi2Error with a message; a state
 * the FMU takes steps to finite outputs.  It prints one line of counts and exits 1 if any case went wrong.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "hs_component.h" /* hs_state_checksum: the core's own checksum of a state's data */

static int errors_logged = 0;
static char last[1024];

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env, (void)name, (void)category;
    if (status >= fmi2Error) errors_logged++;
    snprintf(last, sizeof last, "%s", message ? message : "");
}

#define HEADER 32 /* magic, reserved, model id, data size, checksum */
#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name)

int main(int argc, char **argv)
{
    if (argc < 4) {
        fprintf(stderr, "usage: state_fuzz BINARY MODEL GUID [FLIPS]\n");
        return 2;
    }
    const long flips = argc > 4 ? atol(argv[4]) : 2000;
    const int sweep = argc > 5 ? atoi(argv[5]) : 1;
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "cannot load %s: %s\n", argv[1], dlerror());
        return 2;
    }
    LOAD(fmi2Instantiate);
    LOAD(fmi2SetupExperiment);
    LOAD(fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationMode);
    LOAD(fmi2DoStep);
    LOAD(fmi2GetFMUstate);
    LOAD(fmi2SetFMUstate);
    LOAD(fmi2FreeFMUstate);
    LOAD(fmi2SerializedFMUstateSize);
    LOAD(fmi2SerializeFMUstate);
    LOAD(fmi2DeSerializeFMUstate);
    LOAD(fmi2GetReal);
    LOAD(fmi2FreeInstance);
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    /* the FMU's resources: BINARY is <folder>/binaries/linux64/<model>.so */
    char resources[4096];
    snprintf(resources, sizeof resources, "file://%s", argv[1]);
    for (int up = 0; up < 3; up++) {
        char *slash = strrchr(resources, '/');
        if (slash != NULL) *slash = '\0';
    }
    strncat(resources, "/resources", sizeof resources - strlen(resources) - 1);
    fmi2Component c = fmi2Instantiate("fuzz", fmi2CoSimulation, argv[3], resources, &callbacks, fmi2False, fmi2False);
    if (c == NULL) {
        fprintf(stderr, "%s: fmi2Instantiate failed: %s\n", argv[2], last);
        return 2;
    }
    const double h = 1e-3;
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) || fmi2EnterInitializationMode(c) ||
        fmi2ExitInitializationMode(c)) {
        fprintf(stderr, "%s: initialisation failed: %s\n", argv[2], last);
        return 2;
    }
    double t = 0.0;
    for (int k = 0; k < 20; k++, t += h)
        if (fmi2DoStep(c, t, h, fmi2True) != fmi2OK) {
            fprintf(stderr, "%s: step failed: %s\n", argv[2], last);
            return 2;
        }
    fmi2FMUstate good = NULL;
    size_t size = 0;
    if (fmi2GetFMUstate(c, &good) || fmi2SerializedFMUstateSize(c, good, &size) || size <= HEADER) return 2;
    unsigned char *bytes = malloc(size), *forged = malloc(size);
    if (fmi2SerializeFMUstate(c, good, (fmi2Byte *)bytes, size)) return 2;
    /* the values to read after a step: those of value references 0 .. 255 that are Reals (a variable's type is the
       model's, whatever a state holds: asked once here, where the others are refused, harmlessly) */
    fmi2ValueReference vr[256];
    unsigned n_vr = 0;
    for (unsigned i = 0; i < 256; i++) {
        double x;
        const fmi2ValueReference one = i;
        if (fmi2GetReal(c, &one, 1, &x) == fmi2OK) vr[n_vr++] = i;
    }

    long cases = 0, refused = 0, taken = 0, wrong = 0;
    const size_t data = size - HEADER;
    uint64_t rng = 0x9E3779B97F4A7C15ull;
    const long words4 = sweep ? (long)(data / 4) : 0, words8 = sweep ? (long)(data / 8) : 0;
    const long total = 3 * words4 + 5 * words8 + flips;
    for (long n = 0; n < total; n++) {
        memcpy(forged, bytes, size);
        unsigned char *d = forged + HEADER;
        if (n < 3 * words4) {
            const int32_t values[3] = {INT32_MAX, INT32_MIN, -1};
            memcpy(d + 4 * (n / 3), &values[n % 3], 4);
        } else if (n < 3 * words4 + 5 * words8) {
            const long m = n - 3 * words4;
            double x[5] = {NAN, INFINITY, -1e308, 0.0, 0.0};
            unsigned char ones[8];
            memset(ones, 0xFF, 8);
            if (m % 5 == 4) memcpy(d + 8 * (m / 5), ones, 8);
            else memcpy(d + 8 * (m / 5), &x[m % 5], 8);
        } else {
            rng ^= rng << 13, rng ^= rng >> 7, rng ^= rng << 17;
            const int bits = 1 + (int)(rng % 8);
            for (int b = 0; b < bits; b++) {
                rng ^= rng << 13, rng ^= rng >> 7, rng ^= rng << 17;
                const uint64_t at = rng % (8 * data);
                d[at / 8] ^= (unsigned char)(1u << (at % 8));
            }
        }
        const uint64_t sum = hs_state_checksum(d, data);
        memcpy(forged + 24, &sum, 8);
        cases++;
        errors_logged = 0;
        fmi2FMUstate state = NULL;
        fmi2Status status = fmi2DeSerializeFMUstate(c, (const fmi2Byte *)forged, size, &state);
        if (status == fmi2OK) status = fmi2SetFMUstate(c, state);
        if (status == fmi2OK) {
            status = fmi2DoStep(c, t, h, fmi2True);
            if (status == fmi2OK) {
                double out[256];
                for (unsigned i = 0; i < n_vr; i++)
                    if (fmi2GetReal(c, &vr[i], 1, &out[i]) == fmi2OK && !isfinite(out[i])) {
                        fprintf(stderr, "%s: case %ld: output %u = %g after fmi2OK\n", argv[2], n, vr[i], out[i]);
                        wrong++;
                        break;
                    }
                taken++;
            }
        }
        if (status != fmi2OK) {
            if (status != fmi2Error || errors_logged == 0 || last[0] == '\0') {
                fprintf(stderr, "%s: case %ld: status %d with %d error messages (%s)\n", argv[2], n, status,
                        errors_logged, last);
                wrong++;
            }
            refused++;
        }
        if (state != NULL) fmi2FreeFMUstate(c, &state);
        if (fmi2SetFMUstate(c, good) != fmi2OK) {
            fprintf(stderr, "%s: case %ld: the good state no longer sets: %s\n", argv[2], n, last);
            return 1;
        }
    }
    printf("%s: %ld forged states, %ld refused, %ld taken, %ld wrong\n", argv[2], cases, refused, taken, wrong);
    fmi2FreeFMUstate(c, &good);
    fmi2FreeInstance(c);
    free(bytes);
    free(forged);
    return wrong ? 1 : 0;
}
