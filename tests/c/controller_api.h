/*
 * controller_api.h: the names of a generated controller for the C test programs that are
 * built against any of them (tests/c/harness, tests/c/public). Compile with
 * -DCONTROLLER=<name> -DCONTROLLER_UPPER=<NAME>; then API(_step) is <name>_step,
 * CONST(_NX) is <NAME>_NX, and <name>.h is included.
 */
#ifndef NMPC_TEST_CONTROLLER_API_H
#define NMPC_TEST_CONTROLLER_API_H

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define STR_(a) #a
#define STR(a) STR_(a)
#define API(suffix) CAT(CONTROLLER, suffix)
#define CONST(suffix) CAT(CONTROLLER_UPPER, suffix)

#include STR(CONTROLLER.h)

#endif /* NMPC_TEST_CONTROLLER_API_H */
