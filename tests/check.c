/* check.c — the counters and messages behind check.h. */
#include "check.h"

#include <stdarg.h>
#include <stdlib.h>

int th_failures, th_checks, th_print_limit;

void th_fail(const char *file, int line, const char *fmt, ...)
{
    if (++th_failures > th_print_limit && th_print_limit) return;
    fprintf(stderr, "FAIL %s:%d: ", file, line);
    va_list ap;
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
}

void th_stop(void)
{
    fprintf(stderr, "stopped: the test cannot go on without that\n");
    exit(th_exit_status());
}

int th_exit_status(void)
{
    if (th_failures) {
        fprintf(stderr, "%d of %d checks failed\n", th_failures, th_checks);
        return 1;
    }
    printf("all %d checks passed\n", th_checks);
    return 0;
}
