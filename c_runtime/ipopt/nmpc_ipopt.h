/*
 * nmpc_ipopt.h: common internal header of the Ipopt backend's C (c_runtime/ipopt/), copied
 * verbatim into every controller generated with `--backend ipopt`.
 *
 * Contract of "nmpc_ipopt_config.h" (generated for each controller): it defines the
 * prefixes of c_runtime/common/nmpc_controller.h (NMPC_API_PREFIX: every external symbol is
 * NMPC_API(x) = <name>_x; NMPC_CONFIG_PREFIX: the macros of <name>_config.h and
 * <name>_internal.h are NMPC_CONFIG(X) = <NAME>_X) and includes <name>.h (the public API),
 * <name>_internal.h (the internal dimensions, the workspace's layout and the declaration of
 * the arrays of <name>_data.c, DATA), <name>_nlp.h (CasADi's functions) and
 * <name>_nlp_calls.h (their typed call wrappers). nmpc_controller.h, shared with the RTI backend, holds the
 * names, the real type, the dimensions, the checks of the input and the status messages.
 *
 * The algorithm is python-ipopt's (controllers/python_ipopt.py, ocp.py), step for step.
 */
#ifndef NMPC_IPOPT_H
#define NMPC_IPOPT_H

#include "nmpc_ipopt_config.h"
#include "nmpc_controller.h"

#include <math.h>

#include "IpoptConfig.h"
#include "IpStdCInterface.h"

/* The typed wrapper of the CasADi function f (<name>_nlp_calls.h). */
#define NMPC_CALL(f) NMPC_API(call_##f)

/* Ipopt 3.14 renamed the C types (Number -> ipnumber, Index -> ipindex) and made Bool a C99
   bool; 3.11 has Number, Index and an int Bool. */
#if IPOPT_VERSION_MAJOR > 3 || (IPOPT_VERSION_MAJOR == 3 && IPOPT_VERSION_MINOR >= 14)
typedef ipnumber ip_number;
typedef ipindex ip_index;
typedef bool ip_bool;
#else
typedef Number ip_number;
typedef Index ip_index;
typedef Bool ip_bool;
#endif

typedef NMPC_API(info) step_info;

/* Enumerators, not macros: NMPC_CONFIG(NW) must not see an NW macro. */
enum {
    NW = NMPC_CONFIG(NW),
    NG = NMPC_CONFIG(NG),
    NMARGINS = NMPC_CONFIG(NMARGINS),
    STAGE_W = NMPC_CONFIG(STAGE_W), /* NLP variables per stage: u_k, x_k+1 */
    STAGE_G = NMPC_CONFIG(STAGE_G)  /* NLP constraints per stage: dynamics, omega_x, omega_y */
};

static inline void copy(real *to, const real *from, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        to[i] = from[i];
    }
}

static inline void clear(real *to, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        to[i] = 0.0;
    }
}

/* |u_i| <= u_max_i for every stage; fmin and fmax return the other argument for a NaN, so
   the result is always a number. */
static inline void clip(real *u, int stages)
{
    int k, i;
    for (k = 0; k < stages; ++k) {
        for (i = 0; i < NU; ++i) {
            u[k * NU + i] = fmin(fmax(u[k * NU + i], -DATA.u_max[i]), DATA.u_max[i]);
        }
    }
}

/* nlp_callbacks.c: Ipopt's problem object with the NLP's bounds, sparsity and callbacks and
   python-ipopt's options; NULL if Ipopt refused it. Ipopt's user_data is the workspace. */
IpoptProblem NMPC_API(nlp_create)(void);

/* warm_start.c: the initial guess (ws->guess_u/x) and, in ws->lam_g/z_l/z_u, the
   multipliers Ipopt starts from. */
void NMPC_API(warm_start_guess)(workspace *ws, const real x[NX], const real eta_d[3]);
void NMPC_API(warm_start_multipliers)(workspace *ws);

/* nlp_solve.c: solves the NLP from the warm start for ws->p = [x, eta_d, eps]; 1 if Ipopt
   converged and the rollout of its clipped torques (ws->solution_u) is certified. */
int NMPC_API(nlp_solve)(workspace *ws, const real x[NX], real *max_margin, int *ipopt_status);

/* *info (if not NULL) after a step: the status, the NLP solve's Ipopt iterations, 1 if the
   NLP was solved, Ipopt's status, eps of (33), the applied plan's cost and the solution's
   largest margin. */
static inline void report(step_info *info, int status, int iterations, int solves,
                          int ipopt_status, real eps, real cost, real max_margin)
{
    if (info != 0) {
        info->status = status;
        info->nlp_iterations = iterations;
        info->nlp_solves = solves;
        info->ipopt_status = ipopt_status;
        info->eps = eps;
        info->cost = cost;
        info->max_margin = max_margin;
    }
}

/* input_checks.c: 0, or the negative status that refuses these arguments of <name>_step. */
int NMPC_API(check_inputs)(const workspace *ws, const real x[NX], const real eta_d[3],
                           const real u[NU]);
/* A refusal: u = 0 (when it can be written), *info says why. Returns status. */
int NMPC_API(refuse)(int status, real u[NU], step_info *info);

/* fallback_ladder.c: one sample on checked inputs (the body of <name>_step). */
int NMPC_API(sample)(workspace *ws, const real x[NX], const real eta_d[3], real u[NU],
                     step_info *info);

#endif /* NMPC_IPOPT_H */
