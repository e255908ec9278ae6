/*
 * observer.c: the disturbance observer's step (reference/observer.py), copied into a
 * controller with a [disturbance] table only; see rti.h. With x_prev = ws->observed_x (the
 * state measured at the last sample) and u = ws->acted_u (the torque that acted over it):
 *     x_pred = RK4(x_prev, u + d_hat),  d_hat <- clamp(d_hat + K_o (eta_dot - x_pred[3:6]), +-d_max)
 * A non-finite estimate is reset to zero (ws->disturbance_reset, reported by <name>_info).
 * With the lag (NMPC_RTI_LAG) x_prev is [x, tau_hat + d_hat]: ws->observed_x keeps the
 * applied torque's estimate of that sample after the state, and d acts with it.
 */
#include "rti.h"

NOINLINE void NMPC_RT(rti_observe)(workspace *ws, const real x[NX])
{
    real v[NU], x_pred[NXP], error[NU], updated[NU];
    int i, j, finite = 1;
    ws->disturbance_reset = 0;
    if (ws->has_observation) {
        for (i = 0; i < NU; ++i) {
            v[i] = ws->acted_u[i] + ws->disturbance[i];
        }
#ifdef NMPC_RTI_LAG
        {
            real x_prev[NXP]; /* [x, tau_hat + d_hat] of the last sample */
            copy(NXP, ws->observed_x, x_prev);
            for (i = 0; i < NU; ++i) {
                x_prev[NX + i] += ws->disturbance[i];
            }
            model_rk4(x_prev, v, x_pred);
        }
#else
        model_rk4(ws->observed_x, v, x_pred);
#endif
        for (i = 0; i < NU; ++i) {
            error[i] = x[3 + i] - x_pred[3 + i];
        }
        for (i = 0; i < NU; ++i) {
            real s = LIT(0.0);
            for (j = 0; j < NU; ++j) {
                s += DATA.observer_gain[i * NU + j] * error[j];
            }
            updated[i] = ws->disturbance[i] + s;
            finite = finite && isfinite(updated[i]);
        }
        for (i = 0; i < NU; ++i) {
            ws->disturbance[i] = finite ? clip(updated[i], DATA.disturbance_max[i]) : LIT(0.0);
        }
        ws->disturbance_reset = !finite;
    }
    copy(NX, x, ws->observed_x);
#ifdef NMPC_RTI_LAG
    copy(NU, ws->applied_torque, ws->observed_x + NX);
#endif
    ws->has_observation = 1;
}
