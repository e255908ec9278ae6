/*
 * nmpc_controller.h: what the C of both backends (c_runtime/rti/, c_runtime/ipopt/) shares,
 * copied verbatim into every generated controller: the controller's names, its real type
 * and dimensions, the view of the opaque workspace, the checks of <name>_step's arguments
 * and the status messages.
 *
 * Include it from the backend's own header (rti.h, nmpc_ipopt.h), after the generated
 * configuration header of the backend (nmpc_rti_config.h, nmpc_ipopt_config.h), which
 * defines
 *     NMPC_API_PREFIX      the controller's name and an underscore, e.g. paper_quad_
 *     NMPC_CONFIG_PREFIX   its upper-case macro prefix, e.g. PAPER_QUAD_
 * and includes <name>_internal.h (the internal dimensions and constants, the workspace's
 * layout <name>_workspace_layout, the declaration of the configuration's arrays
 * <name>_data, and the status messages <NAME>_STATUS_MESSAGES(X), with <name>.h and
 * <name>_config.h). Then
 *     NMPC_API(init)       -> paper_quad_init         (the exported API)
 *     NMPC_CONFIG(N)       -> PAPER_QUAD_N            (the macros of the two headers)
 *     DATA.u_max           -> paper_quad_data.u_max   (the arrays, in <name>_data.c)
 * Everything here is a macro, a type or a static inline function: no symbol of its own.
 */
#ifndef NMPC_CONTROLLER_H
#define NMPC_CONTROLLER_H

#include <math.h>
#include <stddef.h>

#if !defined(NMPC_API_PREFIX) || !defined(NMPC_CONFIG_PREFIX)
#error "the backend's configuration header must define NMPC_API_PREFIX and NMPC_CONFIG_PREFIX"
#endif

/* Two levels, so that the prefix macro is expanded before it is pasted. */
#define NMPC_PASTE2(a, b) a##b
#define NMPC_PASTE(a, b) NMPC_PASTE2(a, b)
#define NMPC_API(name) NMPC_PASTE(NMPC_API_PREFIX, name)
#define NMPC_CONFIG(name) NMPC_PASTE(NMPC_CONFIG_PREFIX, name)

/* Compile-time checks (C99 has no static_assert): a negative array size fails the build. */
#define NMPC_CHECK(condition, name) typedef char name[(condition) ? 1 : -1]

typedef NMPC_API(real) real;
typedef NMPC_API(workspace_layout) workspace;

/* The configuration's arrays (u_max, the weights, ...), defined once in <name>_data.c. */
#define DATA NMPC_API(data)

/* Enumerators, not macros: NMPC_CONFIG(N) must not see an N macro. */
enum {
    N = NMPC_CONFIG(N),   /* horizon steps */
    NX = NMPC_CONFIG(NX), /* state [phi, theta, psi, dphi, dtheta, dpsi] */
    NU = NMPC_CONFIG(NU), /* torques */
    INITIALIZED = NMPC_CONFIG(INITIALIZED_MARK) /* ws->initialized once init has run */
};

/* The layout behind the opaque <name>_workspace: the controller's C is its one reader, and
   always through this view. The layout fits the public block and needs no stricter
   alignment than it has (the offset of a member after a char is its alignment). */
static inline workspace *layout_of(NMPC_API(workspace) *ws)
{
    return (workspace *)(void *)ws;
}
struct nmpc_layout_alignment {
    char c;
    workspace layout;
};
struct nmpc_storage_alignment {
    char c;
    NMPC_API(workspace) storage;
};
NMPC_CHECK(sizeof(workspace) <= sizeof(NMPC_API(workspace)), workspace_storage_fits);
NMPC_CHECK(offsetof(struct nmpc_layout_alignment, layout) <=
               offsetof(struct nmpc_storage_alignment, storage),
           workspace_storage_is_aligned);

static inline int all_finite(int n, const real *v)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

/* |v| < bound (false for a NaN), with no maths function: the same in float and double. */
static inline int below(real v, real bound)
{
    return v < bound && v > -bound;
}

/* The set point's yaw made the heading nearest the measured yaw psi: psi_d moved by whole
   turns to within pi of psi, so that the controller turns the short way (yaw has no limit
   and the model does not depend on it: a whole turn changes nothing else). It is psi_d,
   bit for bit, when that is within pi of psi already, and psi_d too beyond 1e9 rad (float
   has no whole turns there). */
static inline real nearest_heading(real psi_d, real psi)
{
    const real pi = (real)3.14159265358979323846;
    const real d = psi_d - psi;
    if (below(d, pi) || !below(d, (real)1e9)) {
        return psi_d;
    }
    {
        const long turns = (long)((d + (d > 0 ? pi : -pi)) / (2 * pi)); /* rounded */
        return psi_d - (real)turns * (2 * pi);
    }
}

/* 0, or the negative status that refuses these arguments of <name>_step (after the
   backend's check of the workspace), in the order of statuses.py. */
static inline int check_arguments(const real x[NX], const real eta_d[3], const real u[NU])
{
    int i;
    if (x == 0 || eta_d == 0 || u == 0) {
        return NMPC_CONFIG(STATUS_NULL_POINTER);
    }
    if (!all_finite(NX, x)) {
        return NMPC_CONFIG(STATUS_NON_FINITE_STATE);
    }
    if (!all_finite(3, eta_d)) {
        return NMPC_CONFIG(STATUS_NON_FINITE_SETPOINT);
    }
    /* (33) needs |phi_d|, |theta_d| < phi_max: on or beyond it, no terminal set exists. */
    if (!below(eta_d[0], NMPC_CONFIG(ANGLE_MAX)) || !below(eta_d[1], NMPC_CONFIG(ANGLE_MAX))) {
        return NMPC_CONFIG(STATUS_SETPOINT_OUT_OF_RANGE);
    }
    for (i = 3; i < NX; ++i) {
        if (!below(x[i], NMPC_CONFIG(RATE_INPUT_MAX))) {
            return NMPC_CONFIG(STATUS_ABSURD_RATE);
        }
    }
    return 0;
}

#define NMPC_MESSAGE_CASE(code, message) \
    case code:                           \
        return message;

/* The body of <name>_status_message: a static string for each status code. */
static inline const char *status_message(int status)
{
    switch (status) {
        NMPC_CONFIG(STATUS_MESSAGES)(NMPC_MESSAGE_CASE)
    default:
        return "unknown status";
    }
}

#endif /* NMPC_CONTROLLER_H */
