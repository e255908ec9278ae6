/*
 * small_angle_trig.h: sinf and cosf for the float model code (<name>_model.c includes it and
 * calls small_angle_sinf/cosf where CasADi writes sinf/cosf, casadi_c.small_angle_calls).
 *
 * The model's angles are attitude angles, almost always within pi/4, where fdlibm's sinf and
 * cosf (newlib's, on a Cortex-M4F) only call their kernel polynomials __kernel_sinf(x, 0, 0)
 * and __kernel_cosf(x, 0). These are those polynomials, with fdlibm's coefficients and
 * branches, inline: no call, no argument check, and a sine and a cosine of the same angle
 * share x * x. Outside [-pi/4, pi/4] (and for NaN) they call sinf and cosf. The polynomials
 * are evaluated by fused multiply-adds (fmaf), as newlib's build for the Cortex-M4F does
 * (vfma.f32): there the values are those of its sinf and cosf, bit for bit (but for the
 * sign of sin(-0), +0 here); elsewhere they are as accurate (tests/c/test_small_angle_trig.py).
 */
#ifndef NMPC_SMALL_ANGLE_TRIG_H
#define NMPC_SMALL_ANGLE_TRIG_H

#include <math.h>

/* Inline even in the model's -Os build, where gcc would otherwise call them. */
#if defined(__GNUC__)
#define SMALL_ANGLE_INLINE static inline __attribute__((always_inline))
#else
#define SMALL_ANGLE_INLINE static inline
#endif

/* fdlibm's bound for the kernels alone: the float of bits 0x3f490fd8 (pi/4, rounded down). */
#define SMALL_ANGLE_MAX 0x1.921fb0p-1f

SMALL_ANGLE_INLINE float small_angle_sinf(float x)
{
    if (fabsf(x) <= SMALL_ANGLE_MAX) { /* __kernel_sinf(x, 0, 0) */
        const float z = x * x;
        const float v = z * x;
        const float r = fmaf(fmaf(fmaf(fmaf(z, 1.5896910177e-10f, -2.5050759689e-08f), z,
                                       2.7557314297e-06f), z, -1.9841270114e-04f), z,
                             8.3333337680e-03f);
        return fmaf(fmaf(z, r, -1.6666667163e-01f), v, x);
    }
    return sinf(x);
}

SMALL_ANGLE_INLINE float small_angle_cosf(float x)
{
    const float ax = fabsf(x);
    if (ax <= SMALL_ANGLE_MAX) { /* __kernel_cosf(x, 0) */
        const float z = x * x;
        const float r =
            z * fmaf(fmaf(fmaf(fmaf(fmaf(z, -1.1359647598e-11f, 2.0875723372e-09f), z,
                                    -2.7557314297e-07f), z, 2.4801587642e-05f), z,
                          -1.3888889225e-03f), z, 4.1666667908e-02f);
        float qx;
        if (ax < 0x1.333334p-2f) { /* |x| < 0.3: the float of bits 0x3e99999a */
            return 1.0f - (0.5f * z - z * r);
        }
        qx = ax > 0.78125f ? 0.28125f : 0.25f * ax; /* fdlibm's x/4 by its exponent */
        return (1.0f - qx) - ((0.5f * z - qx) - z * r);
    }
    return cosf(x);
}

#undef SMALL_ANGLE_MAX
#undef SMALL_ANGLE_INLINE

#endif /* NMPC_SMALL_ANGLE_TRIG_H */
