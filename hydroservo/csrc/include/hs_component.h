/*
 * The component layer of the hydroservo core: one model instance with the life cycle,
 * variable access, validation, errors and state of an FMI 2.0 co-simulation slave.
 *
 * Every function has the shape of its fmi2 namesake and returns an fmi2Status code, so
 * the native FMU glue (fmus/native/fmi2.c) is a mapping of names, the pythonfmu glue is
 * a ctypes call, and a co-simulation stepper can drive a core instance and an FMU alike.
 *
 * A model is a hs_model: its variable table (generated from its spec in Python, with the
 * physical range of every variable) and its functions.  The instance keeps every value in
 * one contiguous block (reals, integers, strings, the model's own state), so FMU states
 * are copies of that block.
 *
 * Errors: an illegal call (wrong mode, wrong type, an output set, an unknown value
 * reference, a garbled serialised state, a communication point that does not follow the
 * previous step) returns HS_ERROR with a message and leaves the instance as it was.  A
 * bad value (outside its physical range, not finite) and a failure of the model put the
 * instance into the error mode, from which only reset, a restored state and free lead out.
 */
#ifndef HS_COMPONENT_H
#define HS_COMPONENT_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The core's functions are exported from a library of the core (HS_LIBRARY: the in-process core, the pythonfmu
   FMUs' bundles; the Python binding calls them) and hidden in an FMU's binary, which exports its FMI functions
   only, whatever flags it is compiled with (a plain `cc -shared` of its sources/ too): two FMUs of different
   builds in one process, loaded with RTLD_GLOBAL, then never bind to each other's core.  HS_HIDDEN_BEGIN and
   HS_HIDDEN_END enclose the core's declarations in each of its headers; the linker gives a symbol the most
   constraining visibility of any declaration of it, so one hidden declaration hides it. */
#if defined(HS_LIBRARY)
#if defined(_WIN32)
#define HS_EXPORT __declspec(dllexport)
#else
#define HS_EXPORT __attribute__((visibility("default")))
#endif
#define HS_HIDDEN_BEGIN
#define HS_HIDDEN_END
#elif defined(__GNUC__) && !defined(_WIN32)
#define HS_EXPORT __attribute__((visibility("hidden")))
#define HS_HIDDEN_BEGIN _Pragma("GCC visibility push(hidden)")
#define HS_HIDDEN_END _Pragma("GCC visibility pop")
#else /* a Windows DLL exports what is marked dllexport (the FMI functions) only */
#define HS_EXPORT
#define HS_HIDDEN_BEGIN
#define HS_HIDDEN_END
#endif

HS_HIDDEN_BEGIN

/* status codes: those of fmi2Status */
enum { HS_OK = 0, HS_WARNING = 1, HS_DISCARD = 2, HS_ERROR = 3, HS_FATAL = 4 };
enum { HS_REAL = 0, HS_INTEGER = 1, HS_ENUMERATION = 2, HS_STRING = 3 };
enum { HS_PARAMETER = 0, HS_INPUT = 1, HS_OUTPUT = 2, HS_LOCAL = 3 };
/* life cycle of an instance */
enum { HS_MODE_INSTANTIATED = 0, HS_MODE_INITIALIZATION = 1, HS_MODE_STEP = 2, HS_MODE_TERMINATED = 3,
       HS_MODE_ERROR = 4 };

/* longest String value a variable takes (with its terminating zero) */
#define HS_STRING_CAPACITY 4096
/* most sample instants a sampled model takes in one fmi2DoStep: a longer step is refused, naming it, so that
   no legal step keeps the host waiting (about a second of work) */
#define HS_SAMPLE_BUDGET 1000000
/* the instances hs_do_step_lanes hands a model's step_lanes at once, at most (more go in turns) */
#define HS_LANES_AT_ONCE 64

typedef struct {
    const char *name;
    int type;          /* HS_REAL, HS_INTEGER, HS_ENUMERATION, HS_STRING */
    int causality;     /* HS_PARAMETER (fixed), HS_INPUT, HS_OUTPUT */
    int discrete;      /* an output that changes at sample instants only */
    int index;         /* position in the instance's array of its type */
    double start, min, max;
    const char *start_string;
    const char *unit, *description;
    const char *choices;   /* enumerations: "0 = linear, 1 = lugre", for messages */
} hs_variable;

typedef struct hs_instance hs_instance;

/* The Model Exchange interface of a model that offers it: its continuous states are n_states of its local
   Real variables (state_index: their positions in the instance's Real array) with their derivatives
   (derivative_index); the importer integrates them.  The component layer keeps the life cycle (event and
   continuous-time modes) and checks every call; these functions are the model's own. */
typedef struct {
    int n_states;
    int n_event_indicators;
    const int *state_index;
    const int *derivative_index;
    /* at exit of initialisation of a Model Exchange instance: refuse what Model Exchange cannot do */
    int (*start)(hs_instance *c);
    void (*get_states)(hs_instance *c, double *x);
    void (*set_states)(hs_instance *c, const double *x);
    void (*nominals)(hs_instance *c, double *x);
    int (*derivatives)(hs_instance *c, double *dx);
    int (*event_indicators)(hs_instance *c, double *z);
    /* after an integrator step was accepted: HS_ERROR where the states left the model's domain */
    int (*completed_step)(hs_instance *c);
} hs_exchange;

typedef struct hs_model {
    const char *name;
    int n_variables;
    const hs_variable *variables;   /* value reference = position */
    int n_real, n_integer, n_string;
    size_t state_size;              /* bytes of the model's own state */
    /* at exit of initialisation: check the relations between parameters, build the state,
       write the initial outputs */
    int (*initialize)(hs_instance *c);
    /* advance from t by h with the inputs held, write the outputs */
    int (*step)(hs_instance *c, double t, double h);
    /* sampled models (step = hs_sampled_step): one sample, inputs -> outputs, state over T_s */
    int (*sample)(hs_instance *c);
    /* a state set or deserialised in step mode, its variables checked already: check the model's own state,
       every field as if it came from the user; fresh is an instance initialised from the state's parameters,
       whose derived fields the state's must equal.  NULL: the model keeps no state of its own. */
    int (*check_state)(hs_instance *c, hs_instance *fresh);
    /* the local variables (and, with outputs_too, the outputs) from the model's state and the inputs: called
       before a local is read, and in Model Exchange before any value is read after the states, the time or
       an input changed.  NULL: the model has no locals. */
    int (*refresh)(hs_instance *c, int outputs_too);
    /* d unknown / d known of the model's equations at its current state, each of the n_unknown unknowns (state
       derivatives, outputs, states) along the seed over the n_known knowns (states, inputs): value
       references, validated by the caller to be Reals.  NULL: no directional derivatives. */
    int (*directional)(hs_instance *c, const unsigned int *unknown, size_t n_unknown, const unsigned int *known,
                       size_t n_known, const double *seed, double *out);
    const hs_exchange *exchange;    /* NULL: co-simulation only */
    /* n <= HS_LANES_AT_ONCE instances of this model stepped at once from t by h (the core library's
       hs_do_step_lanes; their common checks done): status[i] as step would return it for c[i], its results
       step's to the bit.  NULL: each instance by step. */
    void (*step_lanes)(hs_instance *const *c, int n, double t, double h, int *status);
    /* a sampled model whose sample is a generated law between two parts of its own (hs_law.h; sample is then
       hs_sample_law of it): with step_lanes = hs_sampled_step_lanes, several instances sampled at the same
       instant evaluate the law at once, in lanes.  NULL: each instance by sample. */
    const struct hs_sampled_law *law;
} hs_model;

typedef void (*hs_logger)(void *env, const char *instance, int status, const char *category,
                          const char *message);

/* -- life cycle (the fmi2 functions' shapes) -------------------------------------------- */
HS_EXPORT const hs_model *hs_find_model(const char *name);
HS_EXPORT hs_instance *hs_instantiate(const char *model, const char *instance_name, hs_logger logger,
                                      void *logger_env, int debug_logging);
HS_EXPORT hs_instance *hs_instantiate_model(const hs_model *model, const char *instance_name, hs_logger logger,
                                            void *logger_env, int debug_logging);
HS_EXPORT void hs_free_instance(hs_instance *c);
HS_EXPORT int hs_set_debug_logging(hs_instance *c, int on);
HS_EXPORT int hs_setup_experiment(hs_instance *c, int tolerance_defined, double tolerance, double start_time,
                                  int stop_time_defined, double stop_time);
HS_EXPORT int hs_enter_initialization_mode(hs_instance *c);
HS_EXPORT int hs_exit_initialization_mode(hs_instance *c);
HS_EXPORT int hs_terminate(hs_instance *c);
HS_EXPORT int hs_reset(hs_instance *c);
HS_EXPORT int hs_do_step(hs_instance *c, double current_time, double step_size, int no_set_state_prior);
/* hs_do_step of n instances from one communication point: status[i] what hs_do_step(c[i], ...) returns, its
   results to the bit; instances of a model with step_lanes are stepped together (the Plant: 4 at once, in the
   lanes of AVX2).  Returns the worst status. */
HS_EXPORT int hs_do_step_lanes(hs_instance *const *c, size_t n, double current_time, double step_size, int *status);

/* -- variables ---------------------------------------------------------------------------- */
HS_EXPORT int hs_get_real(hs_instance *c, const unsigned int *vr, size_t n, double *value);
HS_EXPORT int hs_set_real(hs_instance *c, const unsigned int *vr, size_t n, const double *value);
HS_EXPORT int hs_get_integer(hs_instance *c, const unsigned int *vr, size_t n, int *value);
HS_EXPORT int hs_set_integer(hs_instance *c, const unsigned int *vr, size_t n, const int *value);
HS_EXPORT int hs_get_boolean(hs_instance *c, const unsigned int *vr, size_t n, int *value);
HS_EXPORT int hs_set_boolean(hs_instance *c, const unsigned int *vr, size_t n, const int *value);
HS_EXPORT int hs_get_string(hs_instance *c, const unsigned int *vr, size_t n, const char **value);
HS_EXPORT int hs_set_string(hs_instance *c, const unsigned int *vr, size_t n, const char *const *value);

/* -- state: a copy of the instance's values, and its serialised form ------------------- */
HS_EXPORT size_t hs_state_size(const hs_instance *c);
HS_EXPORT int hs_get_state(hs_instance *c, void *state);
HS_EXPORT int hs_set_state(hs_instance *c, const void *state);
HS_EXPORT size_t hs_serialized_size(const hs_instance *c);
HS_EXPORT int hs_serialize(hs_instance *c, const void *state, char *bytes, size_t size);
HS_EXPORT int hs_deserialize(hs_instance *c, const char *bytes, size_t size, void *state);
/* hs_state_checksum below, exported: the checksum a serialised state carries, for those who forge states */
HS_EXPORT uint64_t hs_serialized_checksum(const void *data, size_t n);

/* The checksum of a serialised state's data block (hs_serialize, hs_deserialize): FNV-1a over 8-byte
   little-endian words (the tail byte by byte), each step followed by h ^= h >> 32 so that a word's high bits reach
   the low ones.  Each step is a bijection of h, so a block that differs from the one summed in one word never has
   its checksum.  Eight bytes a step: a state of the Reference (36 kB, its spline's table) sums in 13 us, not
   FNV-1a's 47 byte by byte (and the state fuzz runs 1.5x faster).  Inline here, so that a host forging states
   (tests/hosts/state_fuzz.c) sums them with this very function; hs_serialized_checksum exports it. */
static inline uint64_t hs_state_checksum(const void *bytes, size_t n)
{
    const unsigned char *p = (const unsigned char *)bytes;
    uint64_t h = 1469598103934665603ull;
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
        uint64_t w = 0;
        for (int b = 7; b >= 0; b--) w = (w << 8) | p[i + (size_t)b];
        h = (h ^ w) * 1099511628211ull;
        h ^= h >> 32;
    }
    for (; i < n; i++) {
        h = (h ^ p[i]) * 1099511628211ull;
        h ^= h >> 32;
    }
    return h;
}

/* -- Model Exchange (a model with an exchange), and directional derivatives ---------------------
   hs_use_model_exchange turns a just instantiated instance into a Model Exchange one (it is then never
   stepped); after initialisation it is in event mode.  The functions have the shapes of their fmi2 namesakes
   (fmi2NewDiscreteStates: the flags of fmi2EventInfo). */
HS_EXPORT int hs_use_model_exchange(hs_instance *c);
HS_EXPORT int hs_is_model_exchange(const hs_instance *c);
HS_EXPORT int hs_me_enter_event_mode(hs_instance *c);
HS_EXPORT int hs_me_new_discrete_states(hs_instance *c, int *needs_update, int *terminate, int *nominals_changed,
                                        int *values_changed, int *next_time_defined, double *next_time);
HS_EXPORT int hs_me_enter_continuous_time_mode(hs_instance *c);
HS_EXPORT int hs_me_completed_integrator_step(hs_instance *c, int *enter_event_mode, int *terminate);
HS_EXPORT int hs_me_set_time(hs_instance *c, double t);
HS_EXPORT int hs_me_set_states(hs_instance *c, const double *x, size_t n);
HS_EXPORT int hs_me_get_states(hs_instance *c, double *x, size_t n);
HS_EXPORT int hs_me_nominals(hs_instance *c, double *x, size_t n);
HS_EXPORT int hs_me_derivatives(hs_instance *c, double *dx, size_t n);
HS_EXPORT int hs_me_event_indicators(hs_instance *c, double *z, size_t n);
HS_EXPORT int hs_directional_derivative(hs_instance *c, const unsigned int *unknown, size_t n_unknown,
                                        const unsigned int *known, size_t n_known, const double *seed,
                                        double *out);

/* -- introspection, for hosts that are not FMI tools (the Python binding) ----------------- */
HS_EXPORT const hs_model *hs_model_of(const hs_instance *c);
HS_EXPORT int hs_mode(const hs_instance *c);
HS_EXPORT const char *hs_last_message(const hs_instance *c);
HS_EXPORT double hs_time(const hs_instance *c);  /* where the next step starts (the start time before the first) */
HS_EXPORT const hs_model *hs_model_at(int k);   /* NULL past the last */

/* -- for the models' own C files ----------------------------------------------------------- */
double *hs_real(hs_instance *c);
int32_t *hs_integer(hs_instance *c);
const char *hs_string(hs_instance *c, int index);
void *hs_model_state(hs_instance *c);
double hs_start_time(const hs_instance *c);
/* log with the instance's name; returns status (HS_ERROR for hs_error) */
int hs_log(hs_instance *c, int status, const char *category, const char *format, ...);
int hs_error(hs_instance *c, const char *format, ...);
/* the one validator: value against the physical range of variable v; logs and returns HS_ERROR if outside */
int hs_check_real(hs_instance *c, const hs_variable *v, double value);
/* for the models' check_state: every one of n doubles finite and within [lo, hi]; an integer within [lo, hi];
   n bytes equal to those of the fresh instance's state at the same place (a field derived from the parameters).
   Each logs the refusal naming the model's field and returns HS_ERROR. */
int hs_check_doubles(hs_instance *c, const char *field, const double *x, int n, double lo, double hi);
int hs_check_int(hs_instance *c, const char *field, long long value, long long lo, long long hi);
int hs_check_derived(hs_instance *c, hs_instance *fresh, const char *field, const void *at, size_t n);
/* the refusal of a field for another reason: "... the state's <model> field <field> <why>" */
int hs_refuse_field(hs_instance *c, const char *field, const char *why);
/* the sample clock of every sampled controller (model.step of a model with a sample function) */
int hs_sampled_step(hs_instance *c, double t, double h);
/* the sample clock of n <= HS_LANES_AT_ONCE instances of one sampled model (its step_lanes): the instances that sample at one instant sample together, their law evaluated at once where the
   model has one (its law), status[i] and every result as for c[i] alone */
void hs_sampled_step_lanes(hs_instance *const *c, int n, double t, double h, int *status);

HS_HIDDEN_END

#ifdef __cplusplus
}
#endif

#endif
