/*
 * A firmware's view of a generated controller: this program includes <name>.h and nothing
 * else of the controller (the workspace is the opaque block declared there), and runs a short
 * closed loop. Test code (tests/c/test_codegen_rti.py builds and runs it). The macros such a
 * program sees are the allow-list of tests/helpers/public_headers.py, and no more
 * (test_the_public_headers_define_only_the_public_macros).
 *
 * Compile with the generated directory on the include path and
 *     -DCONTROLLER=<name> -DCONTROLLER_UPPER=<NAME>
 * and link with the controller's .c files and -lm. Prints "phi <start> -> <end>" and "OK",
 * or a line "FAIL ..." and exits with 1.
 *
 * The plant: the small-angle rigid body, eta'' = u / J (the diagonal inertia), by the
 * symplectic Euler rule with the controller's sample time; the state [eta, eta'] is what the
 * controller expects.
 */
#include <math.h>
#include <stdio.h>

#include "../controller_api.h"

typedef API(_real) real;

static API(_workspace) ws; /* static: zeroed, as in a firmware */

static int fail(const char *what, int step, int status)
{
    printf("FAIL %s at step %d (status %d)\n", what, step, status);
    return 1;
}

int main(void)
{
    static const real u_max[3] = CONST(_U_MAX);
    static const real inertia[3] = CONST(_INERTIA);
    const real start = (real)0.02;
    real x[6] = {0}, eta_d[3] = {0}, u[3], bad[6];
    API(_info) info;
    int k, i, status;
    if (sizeof ws != CONST(_WORKSPACE_BYTES)) {
        return fail("sizeof workspace", 0, 0);
    }
    if (CONST(_STATUS_FALLBACK_CTC) != CONST(_STATUS_FALLBACK_LAW)) { /* the former name */
        return fail("the deprecated status name", 0, CONST(_STATUS_FALLBACK_CTC));
    }
    status = API(_step)(&ws, x, eta_d, u, &info);
    if (status != CONST(_STATUS_NOT_INITIALIZED) || u[0] != 0 || u[1] != 0 || u[2] != 0) {
        return fail("a workspace never initialized is refused", 0, status);
    }
    if (API(_init)(&ws) != 0) {
        return fail("init", 0, -1);
    }
    x[0] = start;
    for (k = 0; k < 300; ++k) {
        status = API(_step)(&ws, x, eta_d, u, &info);
        if (status < 0 || status != info.status) {
            return fail("step", k, status);
        }
        for (i = 0; i < 3; ++i) {
            if (!(fabs((double)u[i]) <= (double)u_max[i])) {
                return fail("|u_i| <= u_max_i", k, status);
            }
            x[3 + i] += CONST(_SAMPLE_TIME) * u[i] / inertia[i];
            x[i] += CONST(_SAMPLE_TIME) * x[3 + i];
        }
        if (k == 100) { /* bad input between valid calls: refused, u = 0 */
            for (i = 0; i < 6; ++i) {
                bad[i] = x[i];
            }
            bad[1] = (real)NAN;
            status = API(_step)(&ws, bad, eta_d, u, &info);
            if (status != CONST(_STATUS_NON_FINITE_STATE) || u[0] != 0 || u[1] != 0 ||
                u[2] != 0) {
                return fail("a non-finite state is refused", k, status);
            }
        }
    }
    printf("phi %.6g -> %.6g\n", (double)start, (double)x[0]);
    if (!(fabs((double)x[0]) < 1e-3 * (double)start)) { /* it settles within 1-2 s */
        return fail("the closed loop brings phi towards 0", k, status);
    }
    printf("OK\n");
    return 0;
}
