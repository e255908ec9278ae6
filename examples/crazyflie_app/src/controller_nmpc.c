/*
 * controller_nmpc.c: a generated NMPC attitude controller as the Crazyflie's out-of-tree
 * controller (CONFIG_CONTROLLER_OOT).
 *
 * Pipeline. The stabilizer calls controllerOutOfTree at 1 kHz. Every controller sample
 * (NMPC_MACRO(SAMPLE_TIME), counted from arming) it hands the state x_k and set point to the
 * NMPC task and applies the torque the task computed from x_{k-1}; the step (~0.1 M
 * instructions mean, ~0.5 M worst) thus never runs inside the 1 kHz loop. Each torque takes
 * effect one sample after its measurement, which the controller models: it must be generated
 * with input_delay_steps = 1 (checked below). A step that is not done by the next sample
 * (an overrun, logged) leaves the previous torque applied.
 *
 * Safe arming. While the supervisor has not armed, or the collective thrust is 0, the output
 * is exactly zero (thrust and torques), and the controller, its set points and the position
 * controller are reset; the first sample after that starts the NMPC afresh (<name>_init) and
 * applies zero torque until its first step is done. nmpc.usePid = 1 hands the craft to the
 * firmware's PID controller (and resets the NMPC the same way).
 *
 * Set points (as the firmware's PID controller reads them):
 *   thrust     setpoint->thrust (0 .. 65535) when mode.z is modeDisable, else the thrust of
 *              positionController (which runs at POSITION_RATE); thrustSi = thrust / 65535 *
 *              powerDistributionGetMaxThrust(), the same motor command as the legacy mode.
 *   roll/pitch the attitude of positionController when mode.x and mode.y are both enabled
 *              (position, velocity, high-level commander); else setpoint->attitude, or, for an
 *              axis in modeVelocity (rate mode), its attitudeRate integrated over the samples
 *              from the attitude at arming. Held within NMPC_CF_SETPOINT_FRACTION of the
 *              controller's angle limit (the problem needs |phi_d|, |theta_d| < angle_max).
 *   yaw        modeAbs: setpoint->attitude.yaw; modeVelocity: its rate integrated; modeDisable:
 *              the yaw of attitudeQuaternion if mode.quat is modeAbs, else the heading held
 *              (the one at arming, or the last one commanded). Reached the short way.
 *
 * Conventions (the firmware -> the controller's ZYX Euler angles of right-handed body axes,
 * x forward, y left, z up):
 *   phi = roll, theta = -pitch (state_t's and setpoint_t's legacy CF2 pitch sign), psi = yaw
 *   made continuous across +-180 deg, all deg -> rad; omega = gyro, deg/s -> rad/s, no sign
 *   change (the PID negates gyro.y only because it works with the legacy pitch);
 *   x = [phi, theta, psi, W^-1(eta) omega]; torqueX/Y/Z = u (N m, controlModeForceTorque).
 *
 * Build: CRAZYFLIE_FW (defined by the firmware's build) selects the firmware's headers,
 * NMPC_CF_STUBS the stand-ins of ../stubs/crazyflie_stubs.h; NMPC_CONTROLLER,
 * NMPC_CONTROLLER_UPPER and NMPC_CONTROLLER_HEADER name the generated controller
 * (controller_binding.h). C11 (the firmware builds gnu11).
 */
#include <math.h>
#include <stdbool.h>
#include <stdint.h>

#if defined(CRAZYFLIE_FW)
#include "FreeRTOS.h"
#include "semphr.h"
#include "static_mem.h"
#include "task.h"

#include "controller.h"
#include "controller_pid.h"
#include "log.h"
#include "param.h"
#include "position_controller.h"
#include "power_distribution.h"
#include "stabilizer_types.h"
#include "supervisor.h"
#include "usec_time.h"
bool controllerNmpcWorkerRun(void);
#elif defined(NMPC_CF_STUBS)
#include "crazyflie_stubs.h"
#else
#error "controller_nmpc.c: define CRAZYFLIE_FW (the firmware's build) or NMPC_CF_STUBS"
#endif

#include "controller_binding.h"

/* Roll and pitch set points are held within this fraction of the angle limit, which leaves
 * the terminal set (33) a radius of at least (1 - fraction) * angle_max. */
#ifndef NMPC_CF_SETPOINT_FRACTION
#define NMPC_CF_SETPOINT_FRACTION 0.9f
#endif

#define DEG_TO_RAD 0.017453292519943295f
#define RAD_TO_DEG 57.29577951308232f
#define PI_F 3.14159265358979f
#define THRUST_FULL_SCALE 65535.0f /* setpoint_t's thrust at full power */

typedef NMPC(real) real;
/* The STM32F405 has a single-precision FPU: the controller must be generated as float. */
_Static_assert(sizeof(real) == sizeof(float), "generate the controller with --precision float");
/* The torque computed at sample k is applied from sample k + 1 (see the pipeline above). */
_Static_assert(NMPC_MACRO(INPUT_DELAY_STEPS) == 1,
               "the controller must be generated with input_delay_steps = 1");

/* ---- the NMPC task and what it shares with the stabilizer -------------------------------- */

typedef struct {
    real x[6];
    real eta_d[3];
    uint32_t sequence; /* numbers the requests: a result answers the request of its number */
    bool fresh_start; /* initialize the controller before this step */
} nmpc_request;

typedef struct {
    real u[3];
    int status;
    NMPC(info) info;
    uint32_t step_us; /* the step's duration */
    uint32_t sequence;
} nmpc_result;

static NMPC(workspace) workspace; /* used by the task only */
static nmpc_request request;
static bool request_pending;
static nmpc_result result;

#if defined(CRAZYFLIE_FW)
#ifndef NMPC_TASK_PRI
#define NMPC_TASK_PRI 3 /* below the sensors (4) and the stabilizer (5), above the Kalman task */
#endif
#ifndef NMPC_TASK_STACKSIZE
#define NMPC_TASK_STACKSIZE (4 * configMINIMAL_STACK_SIZE) /* words; the step needs ~1 kB */
#endif
#define SHARED_LOCK() taskENTER_CRITICAL()
#define SHARED_UNLOCK() taskEXIT_CRITICAL()

STATIC_MEM_TASK_ALLOC(nmpcTask, NMPC_TASK_STACKSIZE);
static SemaphoreHandle_t request_signal;
static StaticSemaphore_t request_signal_buffer;

static void nmpcTask(void *parameters)
{
    (void)parameters;
    for (;;) {
        xSemaphoreTake(request_signal, portMAX_DELAY);
        controllerNmpcWorkerRun();
    }
}

static void worker_start(void)
{
    if (request_signal == NULL) {
        request_signal = xSemaphoreCreateBinaryStatic(&request_signal_buffer);
        STATIC_MEM_TASK_CREATE(nmpcTask, nmpcTask, "NMPC", NULL, NMPC_TASK_PRI);
    }
}

static void worker_signal(void)
{
    xSemaphoreGive(request_signal);
}
#else
/* Without the firmware nothing is concurrent: the caller runs controllerNmpcWorkerRun. */
#define SHARED_LOCK()
#define SHARED_UNLOCK()
static void worker_start(void) {}
static void worker_signal(void) {}
#endif

/* The task's body: the pending request's step, its result published for the stabilizer. */
bool controllerNmpcWorkerRun(void)
{
    nmpc_request job;
    nmpc_result done;
    SHARED_LOCK();
    const bool pending = request_pending;
    job = request;
    request_pending = false;
    SHARED_UNLOCK();
    if (!pending) {
        return false;
    }
    if (job.fresh_start) {
        (void)NMPC(init)(&workspace);
    }
    const uint64_t start = usecTimestamp();
    done.status = NMPC(step)(&workspace, job.x, job.eta_d, done.u, &done.info);
    done.step_us = (uint32_t)(usecTimestamp() - start);
    done.sequence = job.sequence;
    SHARED_LOCK();
    result = done;
    SHARED_UNLOCK();
    return true;
}

/* ---- the stabilizer's side ---------------------------------------------------------------- */

static uint32_t period_ticks; /* stabilizer ticks per controller sample */
static uint32_t ticks_active; /* ticks since the output was last reset */
static uint32_t sequence_sent; /* number of the last request */
static bool awaiting_result; /* a request of this arming has been sent */
static bool fresh_start; /* the next request starts the controller afresh */
static real torque[3]; /* the torque applied, N m */
static float actuator_thrust; /* positionController's thrust, 0 .. 65535 */
static attitude_t attitude_position; /* positionController's attitude, deg (legacy pitch) */
static float angle_integrated[2]; /* roll, pitch set points in modeVelocity, rad */
static float yaw_setpoint; /* rad, in (-pi, pi] */
static float yaw_previous; /* last measured yaw, rad, in (-pi, pi] */
static float yaw_turns; /* 2 pi times the number of wraps of the measured yaw */

/* Telemetry (LOG_GROUP nmpc) and the hand-back to the PID (PARAM_GROUP nmpc). */
static int8_t log_status;
static uint16_t log_qp_iterations;
static uint32_t log_step_us;
static float log_eps;
static uint32_t log_overruns;
static uint8_t log_active;
static uint8_t use_pid;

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
    const float jump = yaw - yaw_previous;
    if (jump > PI_F) {
        yaw_turns -= 2.0f * PI_F;
    } else if (jump < -PI_F) {
        yaw_turns += 2.0f * PI_F;
    }
    yaw_previous = yaw;
    return yaw + yaw_turns;
}

/* Heading of a quaternion (x, y, z, w), rad: the yaw of its ZYX Euler angles. */
static float quaternion_yaw(const quaternion_t *q)
{
    return atan2f(2.0f * (q->w * q->z + q->x * q->y), 1.0f - 2.0f * (q->y * q->y + q->z * q->z));
}

/* Zero output; the controller, its set points and the position controller start afresh. */
static void reset_output(control_t *control, const state_t *state)
{
    ticks_active = 0u;
    awaiting_result = false;
    fresh_start = true;
    for (int i = 0; i < 3; ++i) {
        torque[i] = 0.0f;
    }
    angle_integrated[0] = state->attitude.roll * DEG_TO_RAD;
    angle_integrated[1] = -state->attitude.pitch * DEG_TO_RAD;
    yaw_previous = wrap_pi(state->attitude.yaw * DEG_TO_RAD);
    yaw_setpoint = yaw_previous;
    yaw_turns = 0.0f;
    positionControllerResetAllPID(state->position.x, state->position.y, state->position.z);
    positionControllerResetAllfilters();
    log_active = 0u;
    control->controlMode = controlModeForceTorque;
    control->thrustSi = 0.0f;
    control->torqueX = 0.0f;
    control->torqueY = 0.0f;
    control->torqueZ = 0.0f;
}

/* A roll (axis 0) or pitch (axis 1) set point, rad, right-handed (sign: -1 for the pitch). */
static float angle_setpoint(int axis, const setpoint_t *setpoint, bool position_mode,
                            float angle_deg, float position_deg, float rate_deg, float sign)
{
    const stab_mode_t mode = axis == 0 ? setpoint->mode.roll : setpoint->mode.pitch;
    const real limit = NMPC_CF_SETPOINT_FRACTION * NMPC_MACRO(ANGLE_MAX);
    if (position_mode) {
        angle_integrated[axis] = sign * position_deg * DEG_TO_RAD;
    } else if (mode == modeVelocity) {
        angle_integrated[axis] += sign * rate_deg * DEG_TO_RAD * (float)NMPC_MACRO(SAMPLE_TIME);
    } else {
        angle_integrated[axis] = sign * angle_deg * DEG_TO_RAD;
    }
    angle_integrated[axis] = clamp(angle_integrated[axis], limit); /* a rate stops there */
    return angle_integrated[axis];
}

static void update_yaw_setpoint(const setpoint_t *setpoint)
{
    if (setpoint->mode.yaw == modeAbs) {
        yaw_setpoint = setpoint->attitude.yaw * DEG_TO_RAD;
    } else if (setpoint->mode.yaw == modeVelocity) {
        yaw_setpoint += setpoint->attitudeRate.yaw * DEG_TO_RAD * (float)NMPC_MACRO(SAMPLE_TIME);
    } else if (setpoint->mode.quat == modeAbs) {
        yaw_setpoint = quaternion_yaw(&setpoint->attitudeQuaternion);
    } /* else modeDisable: the heading is held */
    yaw_setpoint = wrap_pi(yaw_setpoint);
}

/* At a sample: take the task's result for the previous request, send this sample's. */
static void run_sample(const setpoint_t *setpoint, const sensorData_t *sensors,
                       const state_t *state, bool position_mode)
{
    nmpc_request next;
    const real eta[3] = {state->attitude.roll * DEG_TO_RAD, -state->attitude.pitch * DEG_TO_RAD,
                         unwrapped_yaw(wrap_pi(state->attitude.yaw * DEG_TO_RAD))};
    const real omega[3] = {sensors->gyro.x * DEG_TO_RAD, sensors->gyro.y * DEG_TO_RAD,
                           sensors->gyro.z * DEG_TO_RAD};
    for (int i = 0; i < 3; ++i) {
        next.x[i] = eta[i];
    }
    NMPC(eta_dot_from_body_rates)(eta, omega, next.x + 3);
    next.eta_d[0] = angle_setpoint(0, setpoint, position_mode, setpoint->attitude.roll,
                                   attitude_position.roll, setpoint->attitudeRate.roll, 1.0f);
    next.eta_d[1] = angle_setpoint(1, setpoint, position_mode, setpoint->attitude.pitch,
                                   attitude_position.pitch, setpoint->attitudeRate.pitch, -1.0f);
    update_yaw_setpoint(setpoint);
    next.eta_d[2] = eta[2] + wrap_pi(yaw_setpoint - eta[2]);
    next.fresh_start = fresh_start;

    SHARED_LOCK();
    const nmpc_result done = result;
    next.sequence = ++sequence_sent;
    request = next;
    request_pending = true;
    SHARED_UNLOCK();
    worker_signal();
    fresh_start = false;

    if (awaiting_result && done.sequence == next.sequence - 1u) {
        if (done.status >= 0) { /* negative: the step refused its input (e.g. a NaN) */
            for (int i = 0; i < 3; ++i) {
                torque[i] = done.u[i];
            }
        }
        log_status = (int8_t)done.status;
        log_qp_iterations = (uint16_t)done.info.qp_iterations;
        log_eps = (float)done.info.eps;
        log_step_us = done.step_us;
    } else if (awaiting_result) {
        ++log_overruns;
    }
    awaiting_result = true;
}

void controllerOutOfTreeInit(void)
{
    const state_t level = {0};
    control_t output;
    controllerPidInit();
    period_ticks = (uint32_t)((float)RATE_MAIN_LOOP * (float)NMPC_MACRO(SAMPLE_TIME) + 0.5f);
    worker_start();
    reset_output(&output, &level);
}

/* The controller's sample time must be a whole number of stabilizer ticks. */
bool controllerOutOfTreeTest(void)
{
    const float period = (float)RATE_MAIN_LOOP * (float)NMPC_MACRO(SAMPLE_TIME);
    return period_ticks >= 1u && fabsf(period - (float)period_ticks) < 1e-3f;
}

void controllerOutOfTree(control_t *control, const setpoint_t *setpoint,
                         const sensorData_t *sensors, const state_t *state,
                         const stabilizerStep_t stabilizerStep)
{
    if (use_pid) {
        reset_output(control, state);
        controllerPid(control, setpoint, sensors, state, stabilizerStep);
        return;
    }
    const bool position_mode = setpoint->mode.x != modeDisable && setpoint->mode.y != modeDisable;
    if (RATE_DO_EXECUTE(POSITION_RATE, stabilizerStep)) {
        positionController(&actuator_thrust, &attitude_position, setpoint, state);
    }
    const float thrust = setpoint->mode.z == modeDisable ? setpoint->thrust : actuator_thrust;
    /* period_ticks is 0 only for a sample time below half a tick (the self-test fails). */
    if (!supervisorIsArmed() || !(thrust > 0.0f) || period_ticks == 0u) {
        reset_output(control, state);
        return;
    }
    if (ticks_active % period_ticks == 0u) {
        run_sample(setpoint, sensors, state, position_mode);
    }
    ++ticks_active;
    log_active = 1u;
    control->controlMode = controlModeForceTorque;
    control->thrustSi = thrust / THRUST_FULL_SCALE * powerDistributionGetMaxThrust();
    control->torqueX = torque[0];
    control->torqueY = torque[1];
    control->torqueZ = torque[2];
}

LOG_GROUP_START(nmpc)
LOG_ADD(LOG_INT8, status, &log_status)          /* <NAME>_STATUS_* of the last step */
LOG_ADD(LOG_UINT16, qpIter, &log_qp_iterations) /* its active-set iterations */
LOG_ADD(LOG_UINT32, stepUs, &log_step_us)       /* its duration, us */
LOG_ADD(LOG_FLOAT, eps, &log_eps)               /* its terminal set radius (33) */
LOG_ADD(LOG_UINT32, overruns, &log_overruns)    /* steps not done by the next sample */
LOG_ADD(LOG_UINT8, active, &log_active)         /* 1 while the NMPC drives the motors */
LOG_GROUP_STOP(nmpc)

PARAM_GROUP_START(nmpc)
PARAM_ADD(PARAM_UINT8, usePid, &use_pid) /* 1: the firmware's PID controller flies instead */
PARAM_GROUP_STOP(nmpc)
