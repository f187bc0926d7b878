/* The FMI 2.0 logger callback: formats the variadic message and passes the
   text to fmi_host_log (Rust), with the component environment untouched. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

extern void fmi_host_log(void *env, const char *instance, unsigned int status, const char *category,
                         const char *message);

void fmi_host_logger(void *env, const char *instance, unsigned int status, const char *category,
                     const char *format, ...) {
    va_list args;
    va_start(args, format);
    int n = vsnprintf(NULL, 0, format, args);
    va_end(args);
    if (n < 0) {
        fmi_host_log(env, instance, status, category, format);
        return;
    }
    char *buffer = malloc((size_t)n + 1);
    if (buffer == NULL) {
        return;
    }
    va_start(args, format);
    vsnprintf(buffer, (size_t)n + 1, format, args);
    va_end(args);
    fmi_host_log(env, instance, status, category, buffer);
    free(buffer);
}
