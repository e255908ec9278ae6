/*
 * tc_config.h: the configuration of the test controller "tc" (hand-written, for the CTest
 * suite of c_runtime/rti/; the generator writes <name>_config.h, for users, and the macros of
 * <name>_internal.h from a design: tc keeps both sets here, and tc_data.c's arrays are made of
 * them). A 2-step
 * horizon on the test model of tc_model_calls.h (the Euler-angle double integrator), with
 * round numbers that the tests recompute by hand. The precision is TC_SINGLE_PRECISION (0 or
 * 1, set by the build); TC_QP_MAX_ITERATIONS may be set by the build too (0: no subproblem
 * can be solved, the ladder's last rung), and so may TC_MAX_WORK; TC_DISTURBANCE (defined by the build) adds the
 * disturbance observer of a [disturbance] table.
 */
#ifndef TC_CONFIG_H
#define TC_CONFIG_H

#if !defined(TC_SINGLE_PRECISION)
#error "build the test controller with -DTC_SINGLE_PRECISION=0 or 1"
#endif
#if TC_SINGLE_PRECISION
typedef float tc_real;
#define TC_LIT(x) x##f
#else
typedef double tc_real;
#define TC_LIT(x) x
#endif

#define TC_NX 6
#define TC_NU 3
#define TC_N 2
#define TC_NZ 6
#define TC_NROWS 8
#define TC_NELLIPSOID 6
#define TC_SOFT_NZ 7
#define TC_SOFT_ROWS 16
#define TC_INPUT_DELAY_STEPS 0
#define TC_MAX_LINEARIZATIONS 3
#if !defined(TC_QP_MAX_ITERATIONS)
#define TC_QP_MAX_ITERATIONS 60
#endif
#define TC_MULTIPLIER_STEPS 30
#if !defined(TC_MAX_WORK)
#define TC_MAX_WORK 100000
#endif
#define TC_WORK_LINEARIZATION 40 /* work_budget.linearization_work at N <= 5 */
/* codegen_rti._solver_storage(7, 16, 6) and the layout's size (codegen_rti.workspace_bytes);
   api.c checks at compile time that they suffice */
#define TC_SOLVER_STORAGE 603
#if TC_SINGLE_PRECISION
#define TC_NOMINAL_WORKSPACE_BYTES 5400
#define TC_OBSERVER_BYTES 68 /* 2 ints and 15 reals */
#else
#define TC_NOMINAL_WORKSPACE_BYTES 10672
#define TC_OBSERVER_BYTES 128
#endif
#ifdef TC_DISTURBANCE
#define TC_WORKSPACE_BYTES (TC_NOMINAL_WORKSPACE_BYTES + TC_OBSERVER_BYTES)
#else
#define TC_WORKSPACE_BYTES TC_NOMINAL_WORKSPACE_BYTES
#endif
#define TC_ROWS_PER_STAGE 4
#define TC_INITIALIZED_MARK 0x4e4d5043

#define TC_SAMPLE_TIME TC_LIT(0.01)
#define TC_INERTIA {TC_LIT(0.01), TC_LIT(0.01), TC_LIT(0.02)}
#define TC_U_MAX {TC_LIT(0.02), TC_LIT(0.02), TC_LIT(0.01)}
/* the test model's CTC law: u = J (K_ANGLE (eta - eta_d) + K_RATE eta_dot) */
#define TC_K_ANGLE TC_LIT(-20.0)
#define TC_K_RATE TC_LIT(-8.0)
/* K of (29), 3x6 row-major: [K_ANGLE I, K_RATE I] */
#define TC_K {TC_K_ANGLE, 0, 0, TC_K_RATE, 0, 0, 0, TC_K_ANGLE, 0, 0, TC_K_RATE, 0, \
              0, 0, TC_K_ANGLE, 0, 0, TC_K_RATE}
#define TC_DIAGONAL6(a, b, c, d, e, f)                                                    \
    {a, 0, 0, 0, 0, 0, 0, b, 0, 0, 0, 0, 0, 0, c, 0, 0, 0, 0, 0, 0, d, 0, 0, 0, 0, 0, 0, e, \
     0, 0, 0, 0, 0, 0, f}
#define TC_Q TC_DIAGONAL6(TC_LIT(1.0), TC_LIT(1.0), TC_LIT(1.0), TC_LIT(0.1), TC_LIT(0.1), \
                          TC_LIT(0.1))
#define TC_R {TC_LIT(0.01), 0, 0, 0, TC_LIT(0.01), 0, 0, 0, TC_LIT(0.01)}
#define TC_P TC_DIAGONAL6(TC_LIT(2.0), TC_LIT(2.0), TC_LIT(2.0), TC_LIT(0.25), TC_LIT(0.25), \
                          TC_LIT(0.25))
#define TC_P_OVER_DELTA TC_DIAGONAL6(TC_LIT(200.0), TC_LIT(200.0), TC_LIT(200.0), \
                                     TC_LIT(25.0), TC_LIT(25.0), TC_LIT(25.0))
#define TC_S TC_DIAGONAL6(TC_LIT(1.0), TC_LIT(1.0), TC_LIT(1.0), TC_LIT(1.0), TC_LIT(1.0), \
                          TC_LIT(1.0))
#define TC_S_FACTOR_T TC_S
#define TC_ANGLE_MAX TC_LIT(0.1)
#define TC_RATE_MAX TC_LIT(1.0)
#define TC_RATE_INPUT_MAX TC_LIT(50.0)
#define TC_EPS_MAX TC_LIT(0.05)
#define TC_EPS_RATE_BOUND TC_LIT(0.9)
#define TC_STATE_TIGHTENING TC_LIT(0.999)
#define TC_TERMINAL_RADIUS_FACTOR TC_LIT(0.999499874937461)
#if TC_SINGLE_PRECISION
#define TC_QCQP_TOLERANCE TC_LIT(1e-3)
#else
#define TC_QCQP_TOLERANCE TC_LIT(1e-6)
#endif
/* 2 U R U, U = diag(u_max) */
#define TC_QP_INPUT_HESSIAN {TC_LIT(8e-6), 0, 0, 0, TC_LIT(8e-6), 0, 0, 0, TC_LIT(2e-6)}
#define TC_STATE_PENALTY TC_LIT(10000.0)
#define TC_TERMINAL_PENALTY TC_LIT(0.1)
#define TC_SLACK_HESSIAN TC_LIT(0.01)
/* the slack's weight in the state rows of stage k = 1..N: state_slack_decay^(k-1), 0.3 */
#define TC_STATE_SLACK_WEIGHTS {TC_LIT(1.0), TC_LIT(0.3)}
/* the hard QP's row extents: the rows of stage k are zero from column NU k on */
#define TC_QP_ROW_END {3, 3, 3, 3, 6, 6, 6, 6}
/* a budget-stopped QP's working set is kept only with multipliers below this */
#define TC_KEPT_MULTIPLIER_MAX TC_LIT(1e12)
/* the fallback law (fallback_law.FallbackLaw.from_design's formulas): a_i = 0.4 u_max_i / J_i,
   the emergency braking 0.9 u_max_i / J_i, the limits tightened by 2 %, the yaw rate
   0.25 (0.98 RATE_MAX) / sin(ANGLE_MAX) */
#define TC_FALLBACK_ACCELERATION {TC_LIT(0.8), TC_LIT(0.8), TC_LIT(0.2)}
#define TC_FALLBACK_EMERGENCY_ACCELERATION {TC_LIT(1.8), TC_LIT(1.8)}
#define TC_FALLBACK_ANGLE_MAX TC_LIT(0.098)
#define TC_FALLBACK_RATE_MAX TC_LIT(0.98)
#define TC_FALLBACK_YAW_RATE_MAX TC_LIT(2.45408810225052)
/* the observer: K_o = (1 - p) G_0^-1 with G_0 = delta J^-1 (the test model's rate response to a
   torque) and p = exp(-10 delta); the bound d_max = u_max / 4 */
#define TC_OBSERVER_GAIN {TC_LIT(0.0951625819640404), 0, 0, 0, TC_LIT(0.0951625819640404), 0, \
                          0, 0, TC_LIT(0.190325163928081)}
#define TC_DISTURBANCE_MAX {TC_LIT(0.005), TC_LIT(0.005), TC_LIT(0.0025)}

#endif /* TC_CONFIG_H */
