/*
 * Hardening harness of a generated controller (test code, not part of the product). Built
 * with AddressSanitizer + UndefinedBehaviorSanitizer (tests/c/test_sanitizers.py) and without
 * sanitizers under valgrind memcheck (tests/c/test_valgrind.py). No Python in the process.
 *
 * Compile with the generated directory on the include path and
 *     -DCONTROLLER=<name> -DCONTROLLER_UPPER=<NAME>
 * and link with the controller's .c files and -lm.
 *
 * harness SETPOINTS...   closed loops, one per file, then the adversarial calls
 * harness --self-test-overflow   lets the controller write past a too small u (must be caught)
 * harness --self-test-ub         a signed integer overflow in the harness (must be caught)
 *
 * A set-point file holds the number of steps, then one line "phi_d theta_d psi_d" (rad) per
 * step. Its closed loop starts level at rest; the plant is the rigid body (1)-(2) in body
 * rates with the controller's nominal inertia, integrated by RK4 (10 substeps per sample, as
 * generator/simulation/plant.py), and the controller receives x = [eta, W^-1(eta) omega]
 * computed by <name>_eta_dot_from_body_rates. Every buffer the controller gets is a heap
 * block of its exact size, so that a write or read past it is a sanitizer (or memcheck)
 * error.
 *
 * Checked on every call (a failed check prints a line "FAIL <check> ..." and the exit status
 * is 3): the status equals info.status and has a known message; u is finite and |u_i| <=
 * u_max_i; closed-loop statuses are >= 0 and the plant stays finite with |theta| < 90 deg;
 * bad input (NaN/Inf in x or eta_d, |phi_d| or |theta_d| >= the angle limit, rates of 1e6
 * rad/s and more, NULL pointers, a workspace init never set up) gets a negative status,
 * u = 0, and leaves the workspace's bytes unchanged; the valid call after a bad one gives
 * exactly what a workspace that never saw it gives (each bad input is tried on its own: the
 * workspace gets the clean one's bytes back after it). Prints one line per closed loop
 * ("loop <file> steps <n> status <code>:<count>...") and "DONE" at the end.
 */
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../controller_api.h"

typedef API(_real) real;
typedef API(_workspace) workspace;
typedef API(_info) info_t;

#if CONST(_SINGLE_PRECISION)
#define REAL_MAX FLT_MAX
#else
#define REAL_MAX DBL_MAX
#endif

#define SUBSTEPS 10
#define STATUS_SLOTS 16 /* status codes -8 .. 7 are counted */

static const real u_max[3] = CONST(_U_MAX);
static const real inertia_real[3] = CONST(_INERTIA);
static int failures = 0;

static void fail(const char *check, const char *where, int step, int status)
{
    ++failures;
    printf("FAIL %s: %s, call %d, status %d\n", check, where, step, status);
}

static void *allocate(size_t size)
{
    void *p = malloc(size);
    if (p == NULL) {
        fprintf(stderr, "harness: out of memory\n");
        exit(2);
    }
    return p;
}

/* ---- the plant: the rigid body (1)-(2), state [eta, omega] in double ------------------ */

static void euler_rates(const double s[6], double eta_dot[3])
{
    const double sp = sin(s[0]), cp = cos(s[0]), ct = cos(s[1]), tt = tan(s[1]);
    eta_dot[0] = s[3] + sp * tt * s[4] + cp * tt * s[5];
    eta_dot[1] = cp * s[4] - sp * s[5];
    eta_dot[2] = (sp * s[4] + cp * s[5]) / ct;
}

static void derivative(const double s[6], const double u[3], double ds[6])
{
    const double jx = (double)inertia_real[0], jy = (double)inertia_real[1],
                 jz = (double)inertia_real[2];
    euler_rates(s, ds);
    ds[3] = ((jy - jz) * s[4] * s[5] + u[0]) / jx;
    ds[4] = ((jz - jx) * s[5] * s[3] + u[1]) / jy;
    ds[5] = ((jx - jy) * s[3] * s[4] + u[2]) / jz;
}

static void plant_advance(double s[6], const double u[3])
{
    const double h = (double)CONST(_SAMPLE_TIME) / SUBSTEPS;
    double k1[6], k2[6], k3[6], k4[6], t[6];
    int n, i;
    for (n = 0; n < SUBSTEPS; ++n) {
        derivative(s, u, k1);
        for (i = 0; i < 6; ++i) t[i] = s[i] + 0.5 * h * k1[i];
        derivative(t, u, k2);
        for (i = 0; i < 6; ++i) t[i] = s[i] + 0.5 * h * k2[i];
        derivative(t, u, k3);
        for (i = 0; i < 6; ++i) t[i] = s[i] + h * k3[i];
        derivative(t, u, k4);
        for (i = 0; i < 6; ++i) s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/* ---- one checked call ------------------------------------------------------------------ */

/* Heap blocks of their exact sizes: x[6], eta_d[3], u[3], info. */
typedef struct {
    real *x, *eta_d, *u;
    info_t *info;
} buffers;

static buffers new_buffers(void)
{
    buffers b;
    b.x = allocate(6 * sizeof(real));
    b.eta_d = allocate(3 * sizeof(real));
    b.u = allocate(3 * sizeof(real));
    b.info = allocate(sizeof(info_t));
    return b;
}

static void free_buffers(buffers *b)
{
    free(b->x);
    free(b->eta_d);
    free(b->u);
    free(b->info);
}

/* The checks of every call that got the four buffers. */
static void check_call(const buffers *b, int status, const char *where, int call)
{
    const char *message = API(_status_message)(status);
    int finite = 1, bounded = 1, i;
    if (b->info->status != status) fail("info.status differs from the status", where, call, status);
    if (message == NULL || strcmp(message, "unknown status") == 0) {
        fail("status without a message", where, call, status);
    }
    for (i = 0; i < 3; ++i) {
        finite = finite && isfinite(b->u[i]);
        bounded = bounded && fabs((double)b->u[i]) <= (double)u_max[i];
    }
    if (!finite) fail("non-finite torque", where, call, status);
    else if (!bounded) fail("|u| > u_max", where, call, status);
}

static void set(real *to, const double *from, int n)
{
    int i;
    for (i = 0; i < n; ++i) to[i] = (real)from[i];
}

/* ---- closed loop on a set-point file ---------------------------------------------------- */

static void closed_loop(const char *path)
{
    FILE *f = fopen(path, "r");
    workspace *ws = allocate(sizeof(workspace)); /* not zeroed: init must set up all it reads */
    buffers b = new_buffers();
    long counts[STATUS_SLOTS] = {0};
    double s[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    int steps = 0, k, i;
    if (f == NULL || fscanf(f, "%d", &steps) != 1 || steps < 1) {
        fprintf(stderr, "harness: cannot read the set-point file %s\n", path);
        exit(2);
    }
    if (API(_init)(ws) != 0) fail("init", path, 0, -99);
    for (k = 0; k < steps; ++k) {
        double eta_d[3], u[3];
        real eta[3], omega[3];
        int status;
        if (fscanf(f, "%lf %lf %lf", &eta_d[0], &eta_d[1], &eta_d[2]) != 3) {
            fprintf(stderr, "harness: %s: bad row %d\n", path, k + 1);
            exit(2);
        }
        set(eta, s, 3);
        set(omega, s + 3, 3);
        set(b.x, s, 3);
        API(_eta_dot_from_body_rates)(eta, omega, b.x + 3);
        set(b.eta_d, eta_d, 3);
        status = API(_step)(ws, b.x, b.eta_d, b.u, b.info);
        check_call(&b, status, path, k);
        if (status < 0) fail("closed-loop input refused", path, k, status);
        if (status >= -8 && status < STATUS_SLOTS - 8) ++counts[status + 8];
        for (i = 0; i < 3; ++i) u[i] = (double)b.u[i];
        plant_advance(s, u);
        for (i = 0; i < 6; ++i) {
            if (!isfinite(s[i])) break;
        }
        if (i < 6 || fabs(s[1]) >= 0.5 * 3.14159265358979323846) {
            fail("the plant left the domain of (1)-(3)", path, k, status);
            break;
        }
    }
    printf("loop %s steps %d status", path, k);
    for (i = 0; i < STATUS_SLOTS; ++i) {
        if (counts[i]) printf(" %d:%ld", i - 8, counts[i]);
    }
    printf("\n");
    fclose(f);
    free_buffers(&b);
    free(ws);
}

/* ---- adversarial calls ------------------------------------------------------------------ */

static const double level[6] = {0.01, -0.02, 0.1, 0.3, -0.2, 0.1};
static const double target[3] = {0.02, -0.01, 0.2};

/* A bad call on ws: negative status, u = 0, the workspace's bytes unchanged. */
static void refused(workspace *ws, buffers *b, const double x[6], const double eta_d[3],
                    const char *what, int call)
{
    unsigned char *before = allocate(sizeof(workspace));
    int status;
    memcpy(before, ws, sizeof(workspace));
    set(b->x, x, 6);
    set(b->eta_d, eta_d, 3);
    status = (call % 2 == 0 ? API(_step) : API(_feedback))(ws, b->x, b->eta_d, b->u, b->info);
    check_call(b, status, what, call);
    if (status >= 0) {
        fail("bad input accepted", what, call, status);
    } else {
        if (b->u[0] != (real)0 || b->u[1] != (real)0 || b->u[2] != (real)0) {
            fail("u is not zero after bad input", what, call, status);
        }
        if (memcmp(before, ws, sizeof(workspace)) != 0) {
            fail("bad input changed the workspace", what, call, status);
        }
    }
    free(before);
}

/* The n-th bad input (x, eta_d and a description); 0 once there are no more. Non-finite
   entries, set points at and beyond the angle limit, absurd rates. */
static int adversarial_values(int n, double x[6], double eta_d[3], char *what, size_t size)
{
    const double non_finite[3] = {NAN, INFINITY, -INFINITY};
    const double limit = (double)CONST(_ANGLE_MAX);
    const double beyond[5] = {limit, -limit, 1.5 * limit, -1e30, (double)REAL_MAX};
    const double absurd[4] = {1e6, -1e6, (double)REAL_MAX, -(double)REAL_MAX};
    memcpy(x, level, sizeof(level));
    memcpy(eta_d, target, sizeof(target));
    if (n < 18) {
        x[n / 3] = non_finite[n % 3];
        snprintf(what, size, "x[%d] = %g", n / 3, x[n / 3]);
    } else if (n < 27) {
        eta_d[(n - 18) / 3] = non_finite[(n - 18) % 3];
        snprintf(what, size, "eta_d[%d] = %g", (n - 18) / 3, eta_d[(n - 18) / 3]);
    } else if (n < 37) {
        eta_d[(n - 27) / 5] = beyond[(n - 27) % 5];
        snprintf(what, size, "eta_d[%d] = %g", (n - 27) / 5, eta_d[(n - 27) / 5]);
    } else if (n < 49) {
        x[3 + (n - 37) / 4] = absurd[(n - 37) % 4];
        snprintf(what, size, "x[%d] = %g", 3 + (n - 37) / 4, x[3 + (n - 37) / 4]);
    } else {
        return 0;
    }
    return 1;
}

static void null_pointers(workspace *ws, buffers *b)
{
    real *u = b->u;
    int status;
    unsigned char *before = allocate(sizeof(workspace));
    set(b->x, level, 6);
    set(b->eta_d, target, 3);
    memcpy(before, ws, sizeof(workspace));
    if (API(_init)(NULL) >= 0) fail("init(NULL) accepted", "NULL", 0, 0);
    if (API(_prepare)(NULL) >= 0) fail("prepare(NULL) accepted", "NULL", 0, 0);
    status = API(_step)(NULL, b->x, b->eta_d, u, b->info);
    if (status >= 0) fail("NULL workspace accepted", "NULL ws", 0, status);
    status = API(_step)(ws, NULL, b->eta_d, u, b->info);
    if (status >= 0) fail("NULL x accepted", "NULL x", 0, status);
    status = API(_step)(ws, b->x, NULL, u, b->info);
    if (status >= 0) fail("NULL eta_d accepted", "NULL eta_d", 0, status);
    status = API(_step)(ws, b->x, b->eta_d, NULL, b->info);
    if (status >= 0) fail("NULL u accepted", "NULL u", 0, status);
    status = API(_feedback)(ws, NULL, NULL, NULL, NULL);
    if (status >= 0) fail("all NULL accepted", "NULL x, eta_d, u, info", 0, status);
    if (memcmp(before, ws, sizeof(workspace)) != 0) {
        fail("a NULL argument changed the workspace", "NULL", 0, status);
    }
    free(before);
}

/* Workspaces init never set up: zeros, ones, and pseudo-random bytes (a fixed LCG). */
static void never_initialized(buffers *b)
{
    workspace *ws = allocate(sizeof(workspace));
    unsigned char *bytes = (unsigned char *)ws, *before = allocate(sizeof(workspace));
    unsigned long seed = 12345UL;
    int fill, status;
    size_t i;
    set(b->x, level, 6);
    set(b->eta_d, target, 3);
    for (fill = 0; fill < 4; ++fill) {
        for (i = 0; i < sizeof(workspace); ++i) {
            seed = (seed * 1103515245UL + 12345UL) & 0x7fffffffUL;
            bytes[i] = fill == 0 ? 0x00 : fill == 1 ? 0xff : (unsigned char)(seed >> 16);
        }
        memcpy(before, ws, sizeof(workspace));
        status = API(_step)(ws, b->x, b->eta_d, b->u, b->info);
        check_call(b, status, "workspace never initialized", fill);
        if (status >= 0) fail("uninitialized workspace accepted", "step", fill, status);
        if (API(_prepare)(ws) >= 0) fail("uninitialized workspace accepted", "prepare", fill, 0);
        status = API(_feedback)(ws, b->x, b->eta_d, b->u, b->info);
        if (status >= 0) fail("uninitialized workspace accepted", "feedback", fill, status);
        if (memcmp(before, ws, sizeof(workspace)) != 0) {
            fail("an uninitialized workspace was written", "step", fill, status);
        }
    }
    free(before);
    free(ws);
}

static void adversarial_calls(void)
{
    /* zeroed (as a static workspace), so that their bytes compare, padding included */
    workspace *disturbed = calloc(1, sizeof(workspace)), *clean = calloc(1, sizeof(workspace));
    buffers b = new_buffers(), r = new_buffers();
    double x[6], eta_d[3];
    char what[64];
    int n, status, reference;
    if (disturbed == NULL || clean == NULL) {
        fprintf(stderr, "harness: out of memory\n");
        exit(2);
    }
    API(_init)(disturbed);
    API(_init)(clean);
    for (n = 0; adversarial_values(n, x, eta_d, what, sizeof(what)); ++n) {
        /* a valid call on both workspaces, then a bad one on `disturbed` only */
        const double shift = 1e-3 * n;
        double x_ok[6];
        memcpy(x_ok, level, sizeof(level));
        x_ok[0] += shift;
        set(b.x, x_ok, 6);
        set(b.eta_d, target, 3);
        set(r.x, x_ok, 6);
        set(r.eta_d, target, 3);
        status = API(_step)(disturbed, b.x, b.eta_d, b.u, b.info);
        reference = API(_step)(clean, r.x, r.eta_d, r.u, r.info);
        check_call(&b, status, "valid call between bad ones", n);
        if (status < 0) fail("valid input refused", "between bad ones", n, status);
        if (status != reference || memcmp(b.u, r.u, 3 * sizeof(real)) != 0 ||
            memcmp(disturbed, clean, sizeof(workspace)) != 0) {
            fail("a bad call changed the next valid one", what, n, status);
        }
        refused(disturbed, &b, x, eta_d, what, n);
        memcpy(disturbed, clean, sizeof(workspace)); /* each bad input on its own */
    }
    null_pointers(disturbed, &b);
    never_initialized(&b);
    printf("adversarial calls %d\n", n);
    free_buffers(&b);
    free_buffers(&r);
    free(disturbed);
    free(clean);
}

/* ---- negative controls: the sanitizers (or memcheck) must catch these -------------------- */

static int self_test_overflow(void)
{
    workspace *ws = allocate(sizeof(workspace));
    buffers b = new_buffers();
    real *u_short = allocate(2 * sizeof(real)); /* the controller writes u[2] past it */
    int status;
    API(_init)(ws);
    set(b.x, level, 6);
    set(b.eta_d, target, 3);
    status = API(_step)(ws, b.x, b.eta_d, u_short, b.info);
    free(u_short);
    free_buffers(&b);
    free(ws);
    return status >= 0 ? 0 : 1;
}

static int self_test_ub(int argc)
{
    volatile int big = INT_MAX;
    const int sum = big + argc; /* signed overflow: undefined behaviour */
    return sum == 0;
}

int main(int argc, char **argv)
{
    int i;
    if (argc == 2 && strcmp(argv[1], "--self-test-overflow") == 0) return self_test_overflow();
    if (argc == 2 && strcmp(argv[1], "--self-test-ub") == 0) return self_test_ub(argc);
    for (i = 1; i < argc; ++i) closed_loop(argv[i]);
    adversarial_calls();
    printf("DONE %d failed checks\n", failures);
    return failures ? 3 : 0;
}
