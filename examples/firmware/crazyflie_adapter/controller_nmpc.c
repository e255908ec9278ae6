/*
 * controller_nmpc.c: a generated NMPC attitude controller as a Crazyflie out-of-tree
 * controller (CONFIG_CONTROLLER_OOT). It converts the firmware's estimate and set point into
 * the controller's x and eta_d, runs <name>_step at the controller's sample rate, and writes
 * torques (controlModeForceTorque).
 *
 * Conventions (Crazyflie firmware -> the controller, whose model (1)-(3) uses ZYX Euler
 * angles of right-handed body axes, x forward, y left, z up):
 *   phi   =  state->attitude.roll  [deg -> rad]
 *   theta = -state->attitude.pitch [deg -> rad]: state_t's pitch has the legacy CF2 sign
 *   psi   =  state->attitude.yaw   [deg -> rad], unwrapped: the firmware's yaw jumps at
 *            +-180 deg, the controller's psi must not (its cost is on psi - psi_d)
 *   omega =  sensors->gyro         [deg/s -> rad/s], body rates, no sign change (the gyro
 *            axes are right-handed; the firmware's PID negates gyro.y only because it
 *            works with the legacy pitch)
 *   x     = [phi, theta, psi, W^-1(eta) omega] through <name>_eta_dot_from_body_rates
 *   eta_d = the set point's angles, the same conversions (theta_d = -pitch); an axis in
 *           modeVelocity integrates setpoint->attitudeRate instead; roll and pitch are held
 *           within NMPC_CF_SETPOINT_FRACTION of the controller's angle limit (the problem
 *           needs |phi_d|, |theta_d| < angle_max); psi_d is taken within 180 deg of psi
 *   control->torqueX/Y/Z = u (N m, the same body axes); thrustSi = NMPC_CF_THRUST_SI per
 *           unit of setpoint->thrust (the attitude controller does not control thrust).
 * A step that refuses its input (status < 0, e.g. a NaN estimate) keeps the previous torque.
 *
 * Build: with the generated controller's library, and NMPC_CONTROLLER, NMPC_CONTROLLER_UPPER
 * and NMPC_CONTROLLER_HEADER defined (../controller_binding.h); CRAZYFLIE_FIRMWARE selects
 * the firmware's headers instead of crazyflie_stubs.h.
 */
#include <math.h>
#include <stdbool.h>
#include <stdint.h>

#ifdef CRAZYFLIE_FIRMWARE
#include "controller.h"
#include "stabilizer_types.h"
#else
#include "crazyflie_stubs.h"
#endif

#include "controller_binding.h"

/* Newtons of collective thrust per unit of setpoint->thrust (0 .. 65535). The default is a
 * Crazyflie 2.x at full scale: 4 motors x 0.15 N (examples/crazyflie.toml). */
#ifndef NMPC_CF_THRUST_SI
#define NMPC_CF_THRUST_SI (0.6f / 65535.0f)
#endif

/* Roll and pitch set points are held within this fraction of the angle limit, which leaves
 * the terminal set (33) a radius of at least (1 - fraction) * angle_max. */
#ifndef NMPC_CF_SETPOINT_FRACTION
#define NMPC_CF_SETPOINT_FRACTION 0.9f
#endif

#define DEG_TO_RAD 0.017453292519943295f
#define PI_F 3.14159265358979f

typedef NMPC(real) real;
/* The Crazyflie's STM32F405 has a single-precision FPU: use a float controller. */
typedef char controller_real_is_float[(sizeof(real) == sizeof(float)) ? 1 : -1];

static NMPC(workspace) workspace;
static uint32_t period_ticks;    /* stabilizer ticks per controller sample */
static real torque[3];           /* the last torque applied */
static real eta_d_integrated[3]; /* set point of the axes in modeVelocity, rad */
static bool yaw_known;
static float yaw_previous;       /* last measured yaw, rad, in (-pi, pi] */
static float yaw_turns;          /* 2 pi times the number of wraps since init */

static float wrap_pi(float angle)
{
    while (angle > PI_F) {
        angle -= 2.0f * PI_F;
    }
    while (angle <= -PI_F) {
        angle += 2.0f * PI_F;
    }
    return angle;
}

static float clamp(float value, float limit)
{
    return value > limit ? limit : (value < -limit ? -limit : value);
}

/* psi: the measured yaw made continuous across the +-180 deg wrap. */
static float unwrapped_yaw(float yaw)
{
    if (yaw_known) {
        const float jump = yaw - yaw_previous;
        if (jump > PI_F) {
            yaw_turns -= 2.0f * PI_F;
        } else if (jump < -PI_F) {
            yaw_turns += 2.0f * PI_F;
        }
    }
    yaw_known = true;
    yaw_previous = yaw;
    return yaw + yaw_turns;
}

/* An axis of the set point, rad: its angle (sign +1 or -1 for the legacy pitch), or in
 * modeVelocity its rate integrated over one sample. */
static float setpoint_axis(int axis, stab_mode_t mode, float angle_deg, float rate_deg,
                           float sign)
{
    if (mode == modeVelocity) {
        eta_d_integrated[axis] += sign * rate_deg * DEG_TO_RAD * (float)NMPC_MACRO(SAMPLE_TIME);
    } else if (mode == modeAbs) {
        eta_d_integrated[axis] = sign * angle_deg * DEG_TO_RAD;
    } else {
        eta_d_integrated[axis] = 0.0f;
    }
    return eta_d_integrated[axis];
}

void controllerOutOfTreeInit(void)
{
    (void)NMPC(init)(&workspace);
    period_ticks = (uint32_t)((float)RATE_MAIN_LOOP * (float)NMPC_MACRO(SAMPLE_TIME) + 0.5f);
    for (int i = 0; i < 3; ++i) {
        torque[i] = 0.0f;
        eta_d_integrated[i] = 0.0f;
    }
    yaw_known = false;
    yaw_turns = 0.0f;
}

/* The controller's sample time must be a whole number of stabilizer ticks. */
bool controllerOutOfTreeTest(void)
{
    const float period = (float)RATE_MAIN_LOOP * (float)NMPC_MACRO(SAMPLE_TIME);
    return period_ticks >= 1u && fabsf(period - (float)period_ticks) < 1e-3f;
}

void controllerOutOfTree(control_t *control, const setpoint_t *setpoint,
                         const sensorData_t *sensors, const state_t *state,
                         const uint32_t tick)
{
    control->controlMode = controlModeForceTorque;
    control->thrustSi = setpoint->thrust * NMPC_CF_THRUST_SI;
    if (period_ticks != 0u && tick % period_ticks == 0u) {
        const real angle_limit = NMPC_CF_SETPOINT_FRACTION * NMPC_MACRO(ANGLE_MAX);
        const real eta[3] = {state->attitude.roll * DEG_TO_RAD,
                             -state->attitude.pitch * DEG_TO_RAD,
                             unwrapped_yaw(wrap_pi(state->attitude.yaw * DEG_TO_RAD))};
        const real omega[3] = {sensors->gyro.x * DEG_TO_RAD, sensors->gyro.y * DEG_TO_RAD,
                               sensors->gyro.z * DEG_TO_RAD};
        real x[6] = {eta[0], eta[1], eta[2], 0.0f, 0.0f, 0.0f};
        real eta_d[3], u[3];
        NMPC(eta_dot_from_body_rates)(eta, omega, x + 3);

        eta_d[0] = clamp(setpoint_axis(0, setpoint->mode.roll, setpoint->attitude.roll,
                                       setpoint->attitudeRate.roll, 1.0f), angle_limit);
        eta_d[1] = clamp(setpoint_axis(1, setpoint->mode.pitch, setpoint->attitude.pitch,
                                       setpoint->attitudeRate.pitch, -1.0f), angle_limit);
        eta_d_integrated[0] = eta_d[0]; /* an integrated rate stops at the limit */
        eta_d_integrated[1] = eta_d[1];
        eta_d_integrated[2] = wrap_pi(setpoint_axis(2, setpoint->mode.yaw,
                                                    setpoint->attitude.yaw,
                                                    setpoint->attitudeRate.yaw, 1.0f));
        eta_d[2] = eta[2] + wrap_pi(eta_d_integrated[2] - eta[2]);

        if (NMPC(step)(&workspace, x, eta_d, u, 0) >= 0) {
            for (int i = 0; i < 3; ++i) {
                torque[i] = u[i];
            }
        }
    }
    control->torqueX = torque[0];
    control->torqueY = torque[1];
    control->torqueZ = torque[2];
}
