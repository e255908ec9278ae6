/*
 * tc_data.c: the constant data of the test controller "tc" (hand-written, for the CTest suite
 * of c_runtime/rti/; the generator writes <name>_data.c from a design), from the round
 * numbers of tc_config.h.
 */
#include "tc_internal.h"

const tc_constant_data tc_data = {
    .gain_K = TC_K,
    .fallback_acceleration = TC_FALLBACK_ACCELERATION,
    .fallback_emergency_acceleration = TC_FALLBACK_EMERGENCY_ACCELERATION,
    .u_max = TC_U_MAX,
    .inertia = TC_INERTIA,
    .terminal_weight = TC_P_OVER_DELTA,
    .terminal_factor_T = TC_S_FACTOR_T,
    .input_hessian = TC_QP_INPUT_HESSIAN,
    .state_slack_weights = TC_STATE_SLACK_WEIGHTS,
    .qp_row_end = TC_QP_ROW_END,
#ifdef TC_DISTURBANCE
    .weight_R = TC_R,
    .observer_gain = TC_OBSERVER_GAIN,
    .disturbance_max = TC_DISTURBANCE_MAX,
#endif
};
