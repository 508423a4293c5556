/*
 * A minimal FMI 2.0 co-simulation host, for the tests: one source for Linux (dlopen) and
 * Windows (LoadLibrary; cross-compiled with mingw-w64 and run under wine64).
 *
 *     fmu_host BINARY GUID STEPS STEP_SIZE INPUT_VR AMPLITUDE FREQUENCY OUTPUT_VR...
 *
 * Instantiates the FMU's binary, initialises it, then for each step sets the Real input
 * INPUT_VR to AMPLITUDE sin(2 pi FREQUENCY t) (no input if INPUT_VR is -1), calls
 * fmi2DoStep and prints t and the Real outputs OUTPUT_VR... as one CSV line with 17
 * significant digits.  Exit status 0, or the failing call's status; messages go to stderr.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

#if defined(_WIN32)
#include <windows.h>
#define OPEN(path) ((void *)LoadLibraryA(path))
#define SYMBOL(lib, name) ((void *)GetProcAddress((HMODULE)(lib), name))
#else
#include <dlfcn.h>
#define OPEN(path) dlopen(path, RTLD_NOW | RTLD_LOCAL)
#define SYMBOL(lib, name) dlsym(lib, name)
#endif

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s %d %s] ", name, (int)status, category);
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

#define LOAD(type, name)                                                        \
    type *name = (type *)SYMBOL(lib, #name);                                    \
    if (name == NULL) {                                                         \
        fprintf(stderr, "fmu_host: %s missing in %s\n", #name, argv[1]);         \
        return 2;                                                               \
    }

int main(int argc, char **argv)
{
    if (argc < 9) {
        fprintf(stderr, "usage: fmu_host BINARY GUID STEPS STEP_SIZE INPUT_VR AMPLITUDE FREQUENCY OUTPUT_VR...\n");
        return 2;
    }
    void *lib = OPEN(argv[1]);
    if (lib == NULL) {
        fprintf(stderr, "fmu_host: cannot load %s\n", argv[1]);
        return 2;
    }
    LOAD(fmi2InstantiateTYPE, fmi2Instantiate);
    LOAD(fmi2SetupExperimentTYPE, fmi2SetupExperiment);
    LOAD(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode);
    LOAD(fmi2SetRealTYPE, fmi2SetReal);
    LOAD(fmi2GetRealTYPE, fmi2GetReal);
    LOAD(fmi2DoStepTYPE, fmi2DoStep);
    LOAD(fmi2TerminateTYPE, fmi2Terminate);
    LOAD(fmi2FreeInstanceTYPE, fmi2FreeInstance);
    const long steps = atol(argv[3]);
    const double h = atof(argv[4]);
    const long input = atol(argv[5]);
    const double amplitude = atof(argv[6]), frequency = atof(argv[7]);
    const int n_out = argc - 8;
    fmi2ValueReference *out_vr = (fmi2ValueReference *)calloc((size_t)n_out, sizeof(fmi2ValueReference));
    fmi2Real *out = (fmi2Real *)calloc((size_t)n_out, sizeof(fmi2Real));
    for (int j = 0; j < n_out; j++) out_vr[j] = (fmi2ValueReference)atol(argv[8 + j]);
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
    if (c == NULL) return 3;
    int status = fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    if (status <= fmi2Warning) status = fmi2EnterInitializationMode(c);
    if (status <= fmi2Warning) status = fmi2ExitInitializationMode(c);
    if (status > fmi2Warning) return status;
    for (long k = 0; k <= steps; k++) {
        const double t = (double)k * h;
        if (fmi2GetReal(c, out_vr, (size_t)n_out, out) > fmi2Warning) return 3;
        printf("%.17g", t);
        for (int j = 0; j < n_out; j++) printf(",%.17g", out[j]);
        printf("\n");
        if (k == steps) break;
        if (input >= 0) {
            const fmi2ValueReference vr = (fmi2ValueReference)input;
            const fmi2Real value = amplitude * sin(2.0 * 3.141592653589793 * frequency * t);
            if (fmi2SetReal(c, &vr, 1, &value) > fmi2Warning) return 3;
        }
        status = fmi2DoStep(c, t, (double)(k + 1) * h - t, fmi2True);
        if (status > fmi2Warning) return status;
    }
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    return 0;
}
