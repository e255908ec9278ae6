/*
 * rti.h: internal header of the SQP-RTI controller (c_runtime/rti/), shared by its files:
 *     condensing.c   linearize the RK4 model along the plan and condense (H, the rows, G_N)
 *     feedback_qp.c  the parts of the QP that depend on the measurement; the hard and the
 *                    soft (exact-penalty) subproblem solved by the QCQP of c_runtime/qp/
 *     certificate.c  the nonlinear rollout of a plan and the test of (12b)-(12c); costs (11)
 *     ladder.c       the feedback's subproblems and the fallback ladder's rungs
 *     fallback_law.c the law of the last rung: CTC that keeps the angle and rate limits
 *     api.c          <name>_init/prepare/feedback/step/..., the checks of the input, refusal
 *     observer.c     (c_runtime/rti_disturbance/, with a [disturbance] table only) the
 *                    disturbance observer's step (reference/observer.py)
 * The algorithm is python-rti's (generator/controllers/python_rti.py, problem/subproblem.py,
 * plan_check.py), operation for operation: the lockstep compares the two.
 *
 * Configuration: one controller per build of these files. The generator writes, next to
 * them, the fixed-name header "nmpc_rti_config.h", which defines the prefixes of
 * c_runtime/common/nmpc_controller.h (NMPC_API, NMPC_CONFIG: the names, the real type, the
 * dimensions, the checks of the input shared with the Ipopt backend) and includes
 * <name>_internal.h (the internal constants, the workspace's layout and the declaration of the
 * configuration's arrays of <name>_data.c, with <name>.h and <name>_config.h) and
 * <name>_model_calls.h (typed wrappers of the CasADi model functions, model_*). Internal
 * symbols shared by these files have the prefix of the QP runtime (nmpc_rt.h):
 *     NMPC_RT(rti_linearize) -> paper_quad_rt_rti_linearize
 * The public <name>_workspace is an opaque, aligned block; these files see it through its
 * layout (layout_of, checked at compile time to fit).
 *
 * With a [disturbance] table, nmpc_rti_config.h also defines NMPC_RTI_DISTURBANCE: the
 * workspace then holds the estimate d_hat (ws->disturbance), the model sees u + d_hat
 * (net_torque, predict) and the terminal law is u_CTC - d_hat (saturated_ctc). Without it
 * these helpers reduce to the nominal model calls.
 */
#ifndef NMPC_RTI_H
#define NMPC_RTI_H

#include "nmpc_rti_config.h"
#include "nmpc_controller.h"
#include "qcqp.h"

#include <math.h>

#if NMPC_RT_SINGLE_PRECISION != NMPC_CONFIG(SINGLE_PRECISION)
#error "nmpc_rt_config.h and <name>_config.h disagree on the precision"
#endif

typedef NMPC_API(info) info_t;

/* The prediction state: the measured x (NX = 6) or, with an [actuator] table
   (NMPC_RTI_LAG), [x, tau] with the applied torque tau, which the controller estimates from
   its own commands (ws->applied_torque; problem/model.py). */
#ifdef NMPC_RTI_LAG
enum { NXP = NMPC_CONFIG(NX_PREDICTION) };
#else
enum { NXP = NX };
#endif

#define LIT(x) NMPC_RT_LITERAL(x)
#define ABS(x) NMPC_RT_FABS(x)

enum {
    NZ = NMPC_CONFIG(NZ),
    NROWS = NMPC_CONFIG(NROWS),
    SOFT_NZ = NMPC_CONFIG(SOFT_NZ),
    SOFT_ROWS = NMPC_CONFIG(SOFT_ROWS),
    NELLIPSOID = NMPC_CONFIG(NELLIPSOID),
    ROWS_PER_STAGE = NMPC_CONFIG(ROWS_PER_STAGE) /* phi, theta, omega_x, omega_y */
};

/* The worst-case stack (target-report) is the deepest chain of frames: the helpers with
   arrays or calls of their own stay out of their callers' frames. */
#define NOINLINE NMPC_RT_NOINLINE

/* The QP runtime's workspace lives in ws->solver_storage. */
typedef struct {
    NMPC_RT(qcqp_workspace) qcqp;
    NMPC_RT(qcqp_result) result;
    NMPC_RT(qp_working_set) warm_start;
} solver_state;

static inline solver_state *solver(workspace *ws)
{
    return (solver_state *)(void *)ws->solver_storage;
}

/* ---- small helpers ------------------------------------------------------------------ */

static inline void copy(int n, const real *restrict from, real *restrict to)
{
    int i;
    for (i = 0; i < n; ++i) {
        to[i] = from[i];
    }
}

static inline void fill(int n, real value, real *to)
{
    int i;
    for (i = 0; i < n; ++i) {
        to[i] = value;
    }
}

/* np.clip(v, -bound, bound) */
static inline real clip(real v, real bound)
{
    return v > bound ? bound : (v < -bound ? -bound : v);
}

#ifdef NMPC_RTI_LAG
/* subproblem.stop_lead: the weight of the Euler rate in the stop row of roll (i = 0) or pitch
   (1) at stage N, T + |v_bar| / A, along the linearization's x_bar_N (docs/method.md §12.6). */
static inline real stop_lead(const real x_bar_N[NXP], int i)
{
    return DATA.stop_lag[i] + ABS(x_bar_N[3 + i]) / DATA.stop_braking[i];
}
#endif


/* The torque the prediction model sees: u + d_hat (into v) with a [disturbance] table, u
   itself without. */
static inline const real *net_torque(const workspace *ws, const real *u, real v[NU])
{
#ifdef NMPC_RTI_DISTURBANCE
    int i;
    for (i = 0; i < NU; ++i) {
        v[i] = u[i] + ws->disturbance[i];
    }
    return v;
#else
    (void)ws;
    (void)v;
    return u;
#endif
}

/* x_next = RK4(x, u + d_hat): one sample of the prediction model. */
static inline void predict(const workspace *ws, const real x[NXP], const real *u,
                           real x_next[NXP])
{
    real v[NU];
    model_rk4(x, net_torque(ws, u, v), x_next);
}

/* u_CTC of (7)-(8) (less d_hat with a [disturbance] table), each torque clipped to its
   bound. */
static inline void saturated_ctc(const workspace *ws, const real x[NXP], const real eta_d[3],
                                 real u[NU])
{
    int i;
    model_ctc(x, eta_d, u);
    for (i = 0; i < NU; ++i) {
#ifdef NMPC_RTI_DISTURBANCE
        u[i] -= ws->disturbance[i];
#endif
        u[i] = clip(u[i], DATA.u_max[i]);
    }
    (void)ws;
}

/* ---- the parts, across files --------------------------------------------------------- */

/* condensing.c: roll ws->plan out from x_lin (its stages from ctc_from on replaced by the
   saturated CTC law for eta_d on the way), linearize along it and condense. */
void NMPC_RT(rti_linearize)(workspace *ws, const real x_lin[NXP], int ctc_from,
                            const real eta_d[3]);

/* feedback_qp.c. The relaxation levels of a subproblem (subproblem.py), in the order the
   feedback tries them: the state limits have priority over the terminal set. */
enum {
    HARD = 0,          /* every constraint exact */
    TERMINAL_SOFT = 1, /* the terminal set priced by the terminal penalty, state rows exact */
    STATE_SOFT = 2     /* the state rows too: one slack priced by the state penalty */
};
void NMPC_RT(rti_feedback_qp)(workspace *ws, const real x[NXP], const real x_e[NXP], real eps,
                              int resumed);
int NMPC_RT(rti_solve_subproblem)(workspace *ws, int level, int max_iterations,
                                  int max_multiplier_steps, int max_work, int resume);
void NMPC_RT(rti_accept_solution)(workspace *ws, int level);

/* certificate.c */
int NMPC_RT(rti_check_plan)(workspace *ws, const real plan[NZ], const real x[NXP],
                            const real x_e[NXP], real eps, real *terminal_ratio, real *cost,
                            int *within_state_limits);
real NMPC_RT(rti_candidate_cost)(workspace *ws, const real x[NXP], const real x_e[NXP],
                                 const real eta_d[3]);
int NMPC_RT(rti_certified_for)(const workspace *ws, const real eta_d[3]);
int NMPC_RT(rti_within_state_limits)(const real x[NXP]);

/* fallback_law.c: the torque of rung 3 at x for eta_d (less d_hat with a [disturbance]
   table; with the lag, the command whose mean applied torque over the sample is the law's):
   |u_i| <= u_max_i, finite (docs/method.md §9, §12.6). */
void NMPC_RT(rti_fallback_law)(const workspace *ws, const real x[NXP], const real eta_d[3],
                               real u[NU]);

#ifdef NMPC_RTI_DISTURBANCE
/* observer.c: d_hat from the measured x, the state measured at the last sample and the
   torque that acted over it (ws->observed_x, ws->acted_u); resets a non-finite estimate to
   zero (ws->disturbance_reset). The first call only records x. */
void NMPC_RT(rti_observe)(workspace *ws, const real x[NX]);
#endif

/* ladder.c: plan <- plan[1:], then u_CTC at the end of their rollout from x0 (the paper's
   candidate). */
void NMPC_RT(rti_shift_plan)(const workspace *ws, real plan[NZ], const real x0[NXP],
                             const real eta_d[3]);

/* ladder.c: the feedback for the checked (and, with an input delay, predicted) state x and
   set point eta_d, which ws->previous_x and ws->previous_eta_d may hold (the next sample's
   prepare reads them there): the torque u, *info if not NULL, the status. */
int NMPC_RT(rti_feedback)(workspace *ws, const real x[NXP], const real eta_d[3], real u[NU],
                          info_t *info);

#ifdef NMPC_RTI_LAG
/* The terminal set's coordinates D (x - x_e), D = blkdiag(I, M(eta_d)) (lag_terminal.py):
   the torque block of e mixed by M (row-major 3 x 3), in place. */
static inline void terminal_coordinates(const real M[NU * NU], real e[NXP])
{
    real t[NU];
    int i, j;
    for (i = 0; i < NU; ++i) {
        t[i] = LIT(0.0);
        for (j = 0; j < NU; ++j) {
            t[i] += M[i * NU + j] * e[NX + j];
        }
    }
    copy(NU, t, e + NX);
}
#endif

#endif /* NMPC_RTI_H */
