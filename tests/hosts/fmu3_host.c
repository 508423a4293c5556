/*
 * A minimal FMI 3.0 co-simulation host, for the tests: the FMI 2 host's twin (fmu_host.c), one source for
 * Linux (dlopen) and Windows (LoadLibrary; cross-compiled with mingw-w64 and run under wine64).
 *
 *     fmu3_host BINARY TOKEN STEPS STEP_SIZE INPUT_VR AMPLITUDE FREQUENCY OUTPUT_VR...
 *
 * Instantiates the FMU's binary, initialises it, then for each step sets the Float64 input INPUT_VR to
 * AMPLITUDE sin(2 pi FREQUENCY t) (no input if INPUT_VR is -1), calls fmi3DoStep and prints t and the
 * Float64 outputs OUTPUT_VR... as one CSV line with 17 significant digits.  Exit status 0, or the failing
 * call's status; messages go to stderr.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi3Functions.h"

#if defined(_WIN32)
#include <windows.h>
#define OPEN(path) ((void *)LoadLibraryA(path))
#define SYMBOL(lib, name) ((void *)GetProcAddress((HMODULE)(lib), name))
#else
#include <dlfcn.h>
#define OPEN(path) dlopen(path, RTLD_NOW | RTLD_LOCAL)
#define SYMBOL(lib, name) dlsym(lib, name)
#endif

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env;
    fprintf(stderr, "[%d %s] %s\n", (int)status, category, message);
}

#define LOAD(type, name)                                                        \
    type *name = (type *)SYMBOL(lib, #name);                                    \
    if (name == NULL) {                                                         \
        fprintf(stderr, "fmu3_host: %s missing in %s\n", #name, argv[1]);        \
        return 2;                                                               \
    }

int main(int argc, char **argv)
{
    if (argc < 9) {
        fprintf(stderr, "usage: fmu3_host BINARY TOKEN STEPS STEP_SIZE INPUT_VR AMPLITUDE FREQUENCY OUTPUT_VR...\n");
        return 2;
    }
    void *lib = OPEN(argv[1]);
    if (lib == NULL) {
        fprintf(stderr, "fmu3_host: cannot load %s\n", argv[1]);
        return 2;
    }
    LOAD(fmi3InstantiateCoSimulationTYPE, fmi3InstantiateCoSimulation);
    LOAD(fmi3EnterInitializationModeTYPE, fmi3EnterInitializationMode);
    LOAD(fmi3ExitInitializationModeTYPE, fmi3ExitInitializationMode);
    LOAD(fmi3SetFloat64TYPE, fmi3SetFloat64);
    LOAD(fmi3GetFloat64TYPE, fmi3GetFloat64);
    LOAD(fmi3DoStepTYPE, fmi3DoStep);
    LOAD(fmi3TerminateTYPE, fmi3Terminate);
    LOAD(fmi3FreeInstanceTYPE, fmi3FreeInstance);
    const long steps = atol(argv[3]);
    const double h = atof(argv[4]);
    const long input = atol(argv[5]);
    const double amplitude = atof(argv[6]), frequency = atof(argv[7]);
    const int n_out = argc - 8;
    fmi3ValueReference *out_vr = (fmi3ValueReference *)calloc((size_t)n_out, sizeof(fmi3ValueReference));
    fmi3Float64 *out = (fmi3Float64 *)calloc((size_t)n_out, sizeof(fmi3Float64));
    for (int j = 0; j < n_out; j++) out_vr[j] = (fmi3ValueReference)atol(argv[8 + j]);
    fmi3Instance c = fmi3InstantiateCoSimulation("host", argv[2], "", fmi3False, fmi3False, fmi3False, fmi3False,
                                                 NULL, 0, NULL, logger, NULL);
    if (c == NULL) return 3;
    int status = fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0);
    if (status <= fmi3Warning) status = fmi3ExitInitializationMode(c);
    if (status > fmi3Warning) return status;
    for (long k = 0; k <= steps; k++) {
        const double t = (double)k * h;
        if (fmi3GetFloat64(c, out_vr, (size_t)n_out, out, (size_t)n_out) > fmi3Warning) return 3;
        printf("%.17g", t);
        for (int j = 0; j < n_out; j++) printf(",%.17g", out[j]);
        printf("\n");
        if (k == steps) break;
        if (input >= 0) {
            const fmi3ValueReference vr = (fmi3ValueReference)input;
            const fmi3Float64 value = amplitude * sin(2.0 * 3.141592653589793 * frequency * t);
            if (fmi3SetFloat64(c, &vr, 1, &value, 1) > fmi3Warning) return 3;
        }
        fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
        fmi3Float64 last = 0.0;
        status = fmi3DoStep(c, t, (double)(k + 1) * h - t, fmi3True, &event, &terminate, &early, &last);
        if (status > fmi3Warning) return status;
    }
    fmi3Terminate(c);
    fmi3FreeInstance(c);
    return 0;
}
