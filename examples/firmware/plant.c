/* plant.c: see plant.h. */
#include "plant.h"

#include <math.h>

/* eta_dot = W^-1(eta) omega: (1) with W^-1 of (3); the yaw angle does not enter W. */
static void euler_rates(float phi, float theta, const float omega[3], float eta_dot[3])
{
    const float s_phi = sinf(phi), c_phi = cosf(phi);
    const float c_theta = cosf(theta), t_theta = tanf(theta);
    eta_dot[0] = omega[0] + s_phi * t_theta * omega[1] + c_phi * t_theta * omega[2];
    eta_dot[1] = c_phi * omega[1] - s_phi * omega[2];
    eta_dot[2] = (s_phi * omega[1] + c_phi * omega[2]) / c_theta;
}

/* d/dt [eta, omega] of (1)-(2) for J = diag(j). */
static void derivative(const float j[3], const float s[6], const float u[3], float ds[6])
{
    const float wx = s[3], wy = s[4], wz = s[5];
    euler_rates(s[0], s[1], s + 3, ds);
    /* (2) per axis: -(omega x J omega)_x = (J_y - J_z) omega_y omega_z, and cyclically. */
    ds[3] = ((j[1] - j[2]) * wy * wz + u[0]) / j[0];
    ds[4] = ((j[2] - j[0]) * wz * wx + u[1]) / j[1];
    ds[5] = ((j[0] - j[1]) * wx * wy + u[2]) / j[2];
}

/* One RK4 substep of h from s, with the torque t0 at its start, tm at its middle and te at
   its end (all three u for a held torque). */
static void rk4_substep(const float j[3], float s[6], float h, const float t0[3],
                        const float tm[3], const float te[3])
{
    float k1[6], k2[6], k3[6], k4[6], stage[6];
    derivative(j, s, t0, k1);
    for (int i = 0; i < 6; ++i) {
        stage[i] = s[i] + 0.5f * h * k1[i];
    }
    derivative(j, stage, tm, k2);
    for (int i = 0; i < 6; ++i) {
        stage[i] = s[i] + 0.5f * h * k2[i];
    }
    derivative(j, stage, tm, k3);
    for (int i = 0; i < 6; ++i) {
        stage[i] = s[i] + h * k3[i];
    }
    derivative(j, stage, te, k4);
    for (int i = 0; i < 6; ++i) {
        s[i] += (h / 6.0f) * (k1[i] + 2.0f * k2[i] + 2.0f * k3[i] + k4[i]);
    }
}

void plant_advance(const plant_params *params, float s[6], const float u[3])
{
    const float h = params->sample_time / (float)params->substeps;
    for (int step = 0; step < params->substeps; ++step) {
        rk4_substep(params->inertia, s, h, u, u, u);
    }
}

void plant_advance_lagged(const plant_params *params, float s[6], float applied[3],
                          const float u[3])
{
    const float h = params->sample_time / (float)params->substeps;
    float gap[3], t0[3], tm[3], te[3];
    if (!(params->lag > 0.0f)) {
        plant_advance(params, s, u);
        for (int i = 0; i < 3; ++i) {
            applied[i] = u[i];
        }
        return;
    }
    for (int i = 0; i < 3; ++i) {
        gap[i] = applied[i] - u[i];
    }
    for (int step = 0; step < params->substeps; ++step) {
        const float t = (float)step * h;
        for (int i = 0; i < 3; ++i) {
            t0[i] = u[i] + gap[i] * expf(-t / params->lag);
            tm[i] = u[i] + gap[i] * expf(-(t + 0.5f * h) / params->lag);
            te[i] = u[i] + gap[i] * expf(-(t + h) / params->lag);
        }
        rk4_substep(params->inertia, s, h, t0, tm, te);
    }
    for (int i = 0; i < 3; ++i) {
        applied[i] = u[i] + gap[i] * expf(-params->sample_time / params->lag);
    }
}

void plant_measure(const float s[6], float x[6])
{
    x[0] = s[0];
    x[1] = s[1];
    x[2] = s[2];
    euler_rates(s[0], s[1], s + 3, x + 3);
}
