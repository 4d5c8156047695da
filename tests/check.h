/* check.h — every test's assertions. CHECK reports a failed condition and goes on; REQUIRE is for
 * the set-up the rest needs (a render, a file, a device, an allocation): it fails the test and
 * stops it there, where going on would only check nothing. main returns th_exit_status(). */
#ifndef SNELL_TEST_CHECK_H
#define SNELL_TEST_CHECK_H

#include <stdio.h>

extern int th_failures, th_checks;
/* At most this many failures are printed (0: every one); all are counted. */
extern int th_print_limit;

void th_fail(const char *file, int line, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
_Noreturn void th_stop(void);
/* 0 when every check passed; else says how many failed, and 1. */
int th_exit_status(void);

#define CHECK(cond, ...)                                            \
    do {                                                            \
        ++th_checks;                                                \
        if (!(cond)) th_fail(__FILE__, __LINE__, __VA_ARGS__);      \
    } while (0)
#define REQUIRE(cond, ...)                                          \
    do {                                                            \
        ++th_checks;                                                \
        if (!(cond)) {                                              \
            th_fail(__FILE__, __LINE__, __VA_ARGS__);               \
            th_stop();                                              \
        }                                                           \
    } while (0)

#endif
