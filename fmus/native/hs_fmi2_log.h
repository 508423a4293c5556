/*
 * A message to an FMI 2 host's logger as formatted text, every '%' of it written "%%" (the logger may take it
 * as its format, as FMI has it, or print it as it is): what the native glue (fmi2.c) logs before it has an
 * instance, and what the pythonfmu FMUs' status shim (fmus/python/status_shim.c) logs of its own.
 */
#ifndef HS_FMI2_LOG_H
#define HS_FMI2_LOG_H

#include <stdarg.h>
#include <stdio.h>

#include "fmi2Functions.h"

static void hs_fmi2_log_text(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, fmi2String name,
                             fmi2Status status, const char *category, const char *format, ...)
{
    char text[2048], escaped[4096];
    size_t j = 0;
    va_list args;
    if (logger == NULL) return;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    for (const char *p = text; *p != '\0' && j + 2 < sizeof escaped; p++) {
        escaped[j++] = *p;
        if (*p == '%') escaped[j++] = '%';
    }
    escaped[j] = '\0';
    logger(env, name, status, category, escaped);
}

#endif
