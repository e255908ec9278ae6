/*
 * fallback_law.c: the fallback law of rung 3 (docs/method.md §9.1; reference/fallback_law.py,
 * operation for operation), a computed-torque law that keeps the angle and rate limits; see
 * rti.h. Per axis the Euler rate w of the next sample is the CTC law's (8), clipped: yaw into
 * +-FALLBACK_YAW_RATE_MAX; roll and pitch into the rates from which the next sample is viable
 * under the braking acceleration a (next angle and its stopping point within the tightened
 * limit), with the emergency braking when a does not suffice (outside the viable set), then
 * into the body-rate limit through W at the predicted angles; every axis into v +- a delta
 * (the priorities where not all can be met: torque, rate, angle). mu = (w - v) / delta is
 * imposed by the CTC inversion (6), u = J W mu + b. With the lag (NMPC_RTI_LAG) that torque is
 * the mean applied torque wanted over the coming sample, and the command the one that gives
 * it from the applied torque's estimate x[NX..]: u = (mean - c tau) / (1 - c).
 */
#include "rti.h"

#define DELTA NMPC_CONFIG(SAMPLE_TIME)
#define ANGLE_LIMIT NMPC_CONFIG(FALLBACK_ANGLE_MAX)
#define RATE_LIMIT NMPC_CONFIG(FALLBACK_RATE_MAX)

/* The largest next rate w that keeps the next angle p + delta (v + w) / 2 and its stopping
   point under braking a, that angle + w |w| / (2 a), at or below ANGLE_LIMIT. */
static real upper_next_rate(real p, real v, real a)
{
    const real c = ANGLE_LIMIT - p - LIT(0.5) * DELTA * v;
    const real by_position = LIT(2.0) * (ANGLE_LIMIT - p) / DELTA - v;
    real w;
    if (c >= LIT(0.0)) {
        w = -LIT(0.5) * a * DELTA +
            NMPC_RT_SQRT(LIT(0.25) * a * a * DELTA * DELTA + LIT(2.0) * a * c);
    } else {
        w = LIT(0.5) * (a * DELTA - NMPC_RT_SQRT(a * a * DELTA * DELTA - LIT(8.0) * a * c));
    }
    return w < by_position ? w : by_position;
}

static real clip_to(real value, real low, real high)
{
    return value > high ? high : (value < low ? low : value);
}

static real max3(real a, real b, real c)
{
    const real m = a > b ? a : b;
    return m > c ? m : c;
}

static real min3(real a, real b, real c)
{
    const real m = a < b ? a : b;
    return m < c ? m : c;
}

/* mu_i of (8): row i of K (x - x_e). */
static real ctc_acceleration(int i, const real x[NX], const real eta_d[3])
{
    real s = LIT(0.0);
    int j;
    for (j = 0; j < NX; ++j) {
        s += DATA.gain_K[i * NX + j] * (j < 3 ? x[j] - eta_d[j] : x[j]);
    }
    return s;
}

void NMPC_RT(rti_fallback_law)(const workspace *ws, const real x[NXP], const real eta_d[3],
                               real u[NU])
{
    const real *v = x + 3;
    real w[NU], mu[NU], predicted[NX], W[NU * NU], b[NU];
    int i, j;
    /* Yaw first: its next rate sets the coupling into the body rates. */
    w[2] = clip_to(v[2] + DELTA * ctc_acceleration(2, x, eta_d),
                   -NMPC_CONFIG(FALLBACK_YAW_RATE_MAX), NMPC_CONFIG(FALLBACK_YAW_RATE_MAX));
    w[2] = clip_to(w[2], v[2] - DATA.fallback_acceleration[2] * DELTA,
                   v[2] + DATA.fallback_acceleration[2] * DELTA);
    /* W at the angles predicted for the next sample: omega_i = W_ii w_i + the other terms. */
    for (i = 0; i < 3; ++i) {
        predicted[i] = x[i] + DELTA * v[i];
        predicted[3 + i] = v[i];
    }
    model_ctc_terms(predicted, W, b);
    for (i = 0; i < 2; ++i) {
        const int other = 1 - i;
        const real coupling = W[i * NU + 2] * w[2] + W[i * NU + other] * v[other];
        const real rate_low = (-RATE_LIMIT - coupling) / W[i * NU + i];
        const real rate_high = (RATE_LIMIT - coupling) / W[i * NU + i];
        real a = DATA.fallback_acceleration[i];
        real low = -upper_next_rate(-x[i], -v[i], a);
        real high = upper_next_rate(x[i], v[i], a);
        if (max3(low, rate_low, v[i] - a * DELTA) > min3(high, rate_high, v[i] + a * DELTA)) {
            /* Outside the viable set of a: the same with the emergency braking. */
            a = DATA.fallback_emergency_acceleration[i];
            low = -upper_next_rate(-x[i], -v[i], a);
            high = upper_next_rate(x[i], v[i], a);
        }
        if (low > high) { /* the angle cannot be kept (beyond its limit): the middle */
            w[i] = LIT(0.5) * (low + high);
        } else {
            w[i] = clip_to(v[i] + DELTA * ctc_acceleration(i, x, eta_d), low, high);
        }
        /* Priorities where not all can be met: the torque, then the rate, then the angle. */
        w[i] = clip_to(w[i], rate_low, rate_high);
        w[i] = clip_to(w[i], v[i] - a * DELTA, v[i] + a * DELTA);
    }
    for (i = 0; i < NU; ++i) {
        mu[i] = (w[i] - v[i]) / DELTA;
    }
    model_ctc_terms(x, W, b);
    for (i = 0; i < NU; ++i) {
        real s = LIT(0.0);
        for (j = 0; j < NU; ++j) {
            s += W[i * NU + j] * mu[j];
        }
        s = DATA.inertia[i] * s + b[i];
#ifdef NMPC_RTI_DISTURBANCE
        s -= ws->disturbance[i];
#endif
        /* NaN only from a state far outside the model's domain (W singular): 0 then. */
        u[i] = s == s ? clip(s, DATA.u_max[i]) : LIT(0.0);
#ifdef NMPC_RTI_LAG
        {
            /* The motors' torque at the start of the sample (the state's is the net one). */
            const real c = DATA.fallback_lag_mean_share[i];
            real tau = x[NX + i];
#ifdef NMPC_RTI_DISTURBANCE
            tau -= ws->disturbance[i];
#endif
            s = (u[i] - c * tau) / (LIT(1.0) - c);
            u[i] = s == s ? clip(s, DATA.u_max[i]) : LIT(0.0);
        }
#endif
    }
    (void)ws;
}
