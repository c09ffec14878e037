/* Shared check macro of the hand-written C unit tests (test code: stdio allowed). */
#ifndef RESMPC_TEST_CHECK_H
#define RESMPC_TEST_CHECK_H
#include <stdio.h>

static int failures = 0;
static int checks = 0;

#define CHECK(cond, ...)                                                     \
    do {                                                                     \
        ++checks;                                                            \
        if (!(cond)) {                                                       \
            ++failures;                                                      \
            printf("FAIL %s:%d: %s: ", __FILE__, __LINE__, #cond);           \
            printf(__VA_ARGS__);                                             \
            printf("\n");                                                    \
        }                                                                    \
    } while (0)

#endif
