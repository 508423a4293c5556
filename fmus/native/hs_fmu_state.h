/*
 * FMU states of the native glue (fmi2.c, fmi3.c): an allocated copy of the instance's values behind a tag
 * (what it is, of which model, how long), so that a pointer that is not such a copy, or one of another model,
 * is refused before it is read.  Each function is its fmi2 and fmi3 namesakes' body; function is the name of
 * the call, for its messages.
 */
#ifndef HS_FMU_STATE_H
#define HS_FMU_STATE_H

#include <stdint.h>
#include <stdlib.h>

#include "hs_component.h"

#define HS_FMU_STATE_TAG 0x74735348u /* "HSst" */
typedef struct {
    uint32_t tag;
    uint32_t pad;
    const hs_model *model;
    size_t size;
    double data[];            /* hs_state_size bytes, aligned for the doubles they hold */
} hs_fmu_state;

static hs_fmu_state *hs_fmu_state_of(hs_instance *core, void *state, const char *function)
{
    hs_fmu_state *s = (hs_fmu_state *)state;
    if (s == NULL) {
        hs_error(core, "%s refused: the state is a null pointer", function);
        return NULL;
    }
    if (s->tag != HS_FMU_STATE_TAG || s->model != hs_model_of(core) || s->size != hs_state_size(core)) {
        hs_error(core, "%s refused: the pointer is not an FMU state of %s (of another model, freed, or not a "
                       "state at all)", function, hs_model_of(core)->name);
        return NULL;
    }
    return s;
}

static hs_fmu_state *hs_fmu_state_new(hs_instance *core)
{
    hs_fmu_state *s = (hs_fmu_state *)malloc(sizeof(hs_fmu_state) + hs_state_size(core));
    if (s == NULL) return NULL;
    s->tag = HS_FMU_STATE_TAG;
    s->pad = 0;
    s->model = hs_model_of(core);
    s->size = hs_state_size(core);
    return s;
}

/* a new state at *state, or the one there overwritten */
static int hs_fmu_get_state(hs_instance *core, void **state, const char *function)
{
    if (state == NULL) return hs_error(core, "%s refused: the state's address is null", function);
    hs_fmu_state *s = *state != NULL ? hs_fmu_state_of(core, *state, function) : hs_fmu_state_new(core);
    if (s == NULL) return HS_ERROR;
    *state = s;
    return hs_get_state(core, s->data);
}

static int hs_fmu_set_state(hs_instance *core, void *state, const char *function)
{
    hs_fmu_state *s = hs_fmu_state_of(core, state, function);
    return s == NULL ? HS_ERROR : hs_set_state(core, s->data);
}

static int hs_fmu_free_state(hs_instance *core, void **state, const char *function)
{
    if (state == NULL || *state == NULL) return HS_OK;
    hs_fmu_state *s = hs_fmu_state_of(core, *state, function);
    if (s == NULL) return HS_ERROR;
    s->tag = 0;
    free(s);
    *state = NULL;
    return HS_OK;
}

static int hs_fmu_serialized_size(hs_instance *core, void *state, size_t *size, const char *function)
{
    if (hs_fmu_state_of(core, state, function) == NULL) return HS_ERROR;
    if (size == NULL) return hs_error(core, "%s refused: size is a null pointer", function);
    *size = hs_serialized_size(core);
    return HS_OK;
}

static int hs_fmu_serialize(hs_instance *core, void *state, char *bytes, size_t size, const char *function)
{
    hs_fmu_state *s = hs_fmu_state_of(core, state, function);
    return s == NULL ? HS_ERROR : hs_serialize(core, s->data, bytes, size);
}

static int hs_fmu_deserialize(hs_instance *core, const char *bytes, size_t size, void **state, const char *function)
{
    if (state == NULL) return hs_error(core, "%s refused: the state's address is null", function);
    hs_fmu_state *s = hs_fmu_state_new(core);
    if (s == NULL) return HS_ERROR;
    const int status = hs_deserialize(core, bytes, size, s->data);
    if (status != HS_OK) {
        free(s);
        return status;
    }
    *state = s;
    return HS_OK;
}

#endif
