/*
 * controller_nmpc.c: a generated NMPC attitude controller as the Crazyflie's out-of-tree
 * controller (CONFIG_CONTROLLER_OOT).
 *
 * Pipeline. The stabilizer calls controllerOutOfTree at 1 kHz. Every controller sample
 * (NMPC_MACRO(SAMPLE_TIME): period_ticks ticks, counted from the start) it hands the state
 * x_k and set point to the NMPC task and applies the torque the task computed from x_{k-1};
 * the step thus never runs inside the 1 kHz loop. Each torque takes effect one sample after
 * its measurement, which the controller models: it must be generated with
 * input_delay_steps = 1 (checked below). A step that is not done by the next sample (an
 * overrun, logged) leaves the previous torque. The step's cycles: the DWT cycle counter over
 * the NMPC task's own runs, not the other tasks' that pre-empted it (FreeRTOS's task-switch
 * hook, task_switch_hooks.h; interrupt handlers stay in).
 *
 * State, decimated. x_k is made of the mean of the 1 kHz attitude and gyro over the sample's
 * ticks, not of one tick's: the mean (a 10-tap boxcar) has nulls at 100, 200, ... Hz, so
 * vibration near those frequencies, which one sample in ten would alias down to near 0 Hz
 * (the firmware's 80 Hz gyro low-pass is above the 50 Hz Nyquist limit), averages out. The
 * mean lags the last tick by (n - 1) / 2 ticks (4.5 ms); the angles are moved forward by that
 * lag with their mean rate (first order, the kinematics only), the rates by the torque
 * applied over the window (J^-1 tau per tick, weighted by how much of the window's mean each
 * tick's rate misses, the gyroscopic part neglected). The command is held over the window
 * (it changes at samples only). The torque applied is that command, or, for a controller
 * generated with an [actuator] table (NMPC_CF_LAG), the motors' lagged torque as the
 * controller itself estimates it (info.applied_torque): tau_hat <- a tau_hat + (1 - a) u,
 * a = exp(-delta / T), from zero at its init, with u the torque in flight over the sample,
 * kept here by the same recursion from the same start and commands, and within the window
 * its exact exponential.
 * The window is kept every tick, idle or not, so a start's first sample has a full one too;
 * only after controllerOutOfTreeInit does the first sample wait (at most period_ticks - 1
 * ticks) for it.
 *
 * Start and resets. While the supervisor has not armed, or the collective thrust is below
 * the firmware's idle threshold (NMPC_CF_IDLE_THRUST, controller_lee.c's 1000), the output is
 * exactly zero (thrust and torques) and the controller, its set points and the position
 * controller are reset. When the controller is selected (controllerOutOfTreeInit, also in
 * flight) or takes back from the PID, its first tick starts it from the current attitude and
 * heading: the NMPC afresh (<name>_init), rate set points from the current angles, the yaw set
 * point the current heading, zero torque until its first step is done. A change of the set
 * point's modes resets as controller_pid.c does: the position controller, the rate-integrated
 * angle set points (to the current angles) and the NMPC's plan; the held yaw set point stays.
 *
 * Hand-back (PARAM nmpc.usePid = 1). The firmware's PID controller flies exactly as it does
 * alone: from the next position tick (every 10 ms; it writes its whole output there) the
 * adapter calls controllerPid every tick and touches nothing else, so the PID's output on the
 * ticks its 500 Hz attitude loop skips is its own, and its integrators are its own. At that
 * first tick the PID is started as from the ground: one call at zero thrust (controller_pid.c
 * then resets its attitude and position integrators and sets its yaw target to the current
 * heading), then the real call. usePid = 0 starts the NMPC from the current state (above).
 *
 * Refusals. A step that refuses its input (a negative status: a NaN estimate or set point,
 * an absurd rate) applies its zero torque. NMPC_CF_REFUSALS_TO_HAND_BACK (default 3) refusals
 * in a row hand the craft to the PID (sets nmpc.usePid) while nmpc.pidFallback = 1 (default),
 * and cut the motors (zero output until the thrust is idle or the craft disarmed) otherwise.
 * LOG nmpc.refusals counts them, nmpc.handBack and nmpc.cut report the outcome.
 *
 * Set points (as the firmware's PID controller reads them):
 *   thrust     setpoint->thrust (0 .. 65535) when mode.z is modeDisable, else the thrust of
 *              positionController (which runs at POSITION_RATE); thrustSi = thrust / 65535 *
 *              powerDistributionGetMaxThrust(), the same motor command as the legacy mode.
 *   roll/pitch the attitude of positionController when mode.x and mode.y are both enabled
 *              (position, velocity, high-level commander); else setpoint->attitude, or, for an
 *              axis in modeVelocity (rate mode), its attitudeRate integrated over the samples.
 *              Held within NMPC_CF_SETPOINT_FRACTION of the controller's angle limit (the
 *              problem needs |phi_d|, |theta_d| < angle_max), which is above the firmware's
 *              own set-point tilt limit (PID_VEL_ROLL_MAX, PID_VEL_PITCH_MAX: 20 deg;
 *              checked below; examples/crazyflie.toml takes 22.5 deg). So in position mode
 *              the tilt limit is the position controller's (posCtlPid.rLimit, pLimit), as for
 *              the PID: its velocity PIDs' output limits and integrators (their anti-windup)
 *              see the tilt the craft is asked for. Only parameters raised above the NMPC's
 *              limit are lowered to it while the NMPC is the controller, and put back for the
 *              PID: one tilt limit, inside the position controller.
 *   yaw        modeAbs: setpoint->attitude.yaw; modeVelocity: its rate integrated; modeDisable:
 *              the yaw of attitudeQuaternion if mode.quat is modeAbs, else the heading held.
 *              Reached the short way.
 *   A non-finite set point is passed on (the step refuses it) but never integrated.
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
 * (controller_binding.h); NMPC_CF_DISTURBANCE = 1 for a controller with a [disturbance]
 * table, NMPC_CF_LAG = 1 for one with an [actuator] table (src/Kbuild sets both from the
 * generated header). C11 (the firmware builds gnu11).
 */
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <string.h>

#if defined(CRAZYFLIE_FW)
#include "FreeRTOS.h"
#include "semphr.h"
#include "static_mem.h"
#include "task.h"

#include "controller.h"
#include "controller_pid.h"
#include "log.h"
#include "param.h"
#include "param_logic.h"
#include "platform_defaults.h"
#include "position_controller.h"
#include "power_distribution.h"
#include "stabilizer_types.h"
#include "supervisor.h"
bool controllerNmpcWorkerRun(void);
#elif defined(NMPC_CF_STUBS)
#include "crazyflie_stubs.h"
#else
#error "controller_nmpc.c: define CRAZYFLIE_FW (the firmware's build) or NMPC_CF_STUBS"
#endif

#include "controller_binding.h"
#include "vehicle_checks.h"

/* Roll and pitch set points are held within this fraction of the angle limit, which leaves
 * the terminal set (33) a radius of at least (1 - fraction) * angle_max. */
#ifndef NMPC_CF_SETPOINT_FRACTION
#define NMPC_CF_SETPOINT_FRACTION 0.9f
#endif
/* Refused steps in a row that hand the craft to the PID (or cut the motors). */
#ifndef NMPC_CF_REFUSALS_TO_HAND_BACK
#define NMPC_CF_REFUSALS_TO_HAND_BACK 3
#endif
/* Below this collective thrust (0 .. 65535) the output is zero: controller_lee.c's idle. */
#ifndef NMPC_CF_IDLE_THRUST
#define NMPC_CF_IDLE_THRUST 1000.0f
#endif
static const float inertia[3] = NMPC_MACRO(INERTIA); /* kg m^2 */
#ifndef NMPC_CF_DISTURBANCE
#define NMPC_CF_DISTURBANCE 0
#endif
#ifndef NMPC_CF_LAG
#define NMPC_CF_LAG 0
#endif

#define DEG_TO_RAD 0.017453292519943295f
#define PI_F 3.14159265358979f
#define THRUST_FULL_SCALE 65535.0f /* setpoint_t's thrust at full power */

typedef NMPC(real) real;
/* The STM32F405 has a single-precision FPU: the controller must be generated as float. */
_Static_assert(sizeof(real) == sizeof(float), "generate the controller with --precision float");
/* The torque computed at sample k is applied from sample k + 1 (see the pipeline above). */
_Static_assert(NMPC_MACRO(INPUT_DELAY_STEPS) == 1,
               "the controller must be generated with input_delay_steps = 1");
_Static_assert(NMPC_CF_REFUSALS_TO_HAND_BACK >= 1, "NMPC_CF_REFUSALS_TO_HAND_BACK >= 1");
/* The firmware's set-point tilt limit (the position controller's rLimit, pLimit defaults) must
 * be admissible: within the set points' share of the generated angle limit (a floating constant
 * expression: a GNU extension, see vehicle_checks.h). */
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpedantic"
_Static_assert(PID_VEL_ROLL_MAX * DEG_TO_RAD <= NMPC_CF_SETPOINT_FRACTION * NMPC_MACRO(ANGLE_MAX) &&
                   PID_VEL_PITCH_MAX * DEG_TO_RAD <=
                       NMPC_CF_SETPOINT_FRACTION * NMPC_MACRO(ANGLE_MAX),
               "the firmware's tilt limit (PID_VEL_ROLL_MAX, PID_VEL_PITCH_MAX) is not below "
               "NMPC_CF_SETPOINT_FRACTION of the controller's angle limit: generate it with "
               "angle_max_deg >= the limit / NMPC_CF_SETPOINT_FRACTION (crazyflie.toml: 22.5)");
#pragma GCC diagnostic pop

/* ---- the step's cycle counter ------------------------------------------------------------ */

#if defined(CRAZYFLIE_FW)
/* The Cortex-M4's DWT cycle counter (ARMv7-M: DEMCR.TRCENA enables the DWT, DWT_CTRL bit 0
 * CYCCNTENA starts CYCCNT). */
#define DEMCR_REGISTER (*(volatile uint32_t *)0xE000EDFCu)
#define DWT_CTRL_REGISTER (*(volatile uint32_t *)0xE0001000u)
#define DWT_CYCCNT_REGISTER (*(volatile uint32_t *)0xE0001004u)
static void cycle_counter_start(void)
{
    DEMCR_REGISTER |= 1u << 24;
    DWT_CTRL_REGISTER |= 1u;
}
static uint32_t cycle_counter(void) { return DWT_CYCCNT_REGISTER; }
#else
static void cycle_counter_start(void) {}
static uint32_t cycle_counter(void) { return cycleCounterRead(); }
#endif
/* Called by tasks.c at each task switch with the task leaving the CPU (task_switch_hooks.h). A
 * firmware built without the app Makefile's EXTRA_CFLAGS calls it never: stepCycles then
 * includes the time the step was pre-empted (stepTicks says when). */
void nmpcTaskSwitchedOut(const void *task);

/* The NMPC task's own cycles: summed up to its last switch-out, each run from the switch before
 * it (the previous task's switch-out, after which it came in) to its own. */
static const void *nmpc_task; /* its handle */
static volatile uint32_t task_cycles; /* its runs' cycles up to the last switch */
static volatile uint32_t last_switch_at; /* the counter at the last switch-out of any task */

void nmpcTaskSwitchedOut(const void *task)
{
    const uint32_t now = cycle_counter();
    if (task == nmpc_task) {
        task_cycles += now - last_switch_at;
    }
    last_switch_at = now;
}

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
    uint32_t cycles; /* the step's duration, CPU cycles */
    uint32_t ticks; /* stabilizer ticks that fell within it */
    uint32_t sequence;
} nmpc_result;

static NMPC(workspace) workspace; /* used by the task only */
static nmpc_request request;
static bool request_pending;
static nmpc_result result;
static volatile uint32_t stabilizer_ticks; /* calls of controllerOutOfTree */

#if defined(CRAZYFLIE_FW)
/* Priority 1: below everything that has a rate to keep (config.h: the Kalman estimator and
 * the CRTP tasks 2, syslink (the radio) 3, sensors 4, stabilizer 5), level with log, param
 * and mem, which it shares the CPU with round-robin. Its step (README.md, "Timing") takes a
 * small part of the 10 ms left to it. */
#ifndef NMPC_TASK_PRI
#define NMPC_TASK_PRI 1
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
        nmpc_task = STATIC_MEM_TASK_CREATE(nmpcTask, nmpcTask, "NMPC", NULL, NMPC_TASK_PRI);
    }
}

static void worker_signal(void)
{
    xSemaphoreGive(request_signal);
}
#else
/* Without the firmware nothing is concurrent: the caller runs controllerNmpcWorkerRun, as the
 * task cfStubNmpcTask (a stub scheduler may switch it out and in, crazyflie_stubs.h). */
#define SHARED_LOCK()
#define SHARED_UNLOCK()
static void worker_start(void) { nmpc_task = &cfStubNmpcTask; }
static void worker_signal(void) {}
#endif

/* The NMPC task's own cycles so far, read by the task itself (running since the last switch). */
static uint32_t task_own_cycles(void)
{
    SHARED_LOCK();
    const uint32_t now = cycle_counter();
    const uint32_t cycles = task_cycles + (now - last_switch_at);
    SHARED_UNLOCK();
    return cycles;
}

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
    const uint32_t ticks = stabilizer_ticks;
    const uint32_t start = task_own_cycles();
    done.status = NMPC(step)(&workspace, job.x, job.eta_d, done.u, &done.info);
    done.cycles = task_own_cycles() - start;
    done.ticks = stabilizer_ticks - ticks;
    done.sequence = job.sequence;
    SHARED_LOCK();
    result = done;
    SHARED_UNLOCK();
    return true;
}

/* ---- the stabilizer's side ---------------------------------------------------------------- */

static uint32_t period_ticks; /* stabilizer ticks per controller sample */
static uint32_t ticks_active; /* ticks since the NMPC last started */
static uint32_t sequence_sent; /* number of the last request */
static bool awaiting_result; /* a request of this start has been sent */
static bool fresh_start; /* the next request starts the controller afresh */
static bool start_pending; /* the next tick starts the NMPC from its state */
static bool pid_flying; /* the PID has the craft (nmpc.usePid) */
static bool motors_cut; /* refusals without the PID: zero output until idle or disarmed */
static uint32_t refusals_in_a_row;
static setpoint_mode_t mode_previous; /* the set point's modes at the last tick */
static real torque[3]; /* the torque commanded, N m */
/* The applied torque's estimate at the last sample, N m (see "State, decimated"; the command
 * without the lag). */
static float applied[3];
/* With the lag, the weight of the applied torque's gap to the command in the window's
 * impulse (decimated_state): sum_m (m + 1) r^(m + 1) c, r = a^(1 / n) the lag over one tick,
 * c = (1 - r) / -ln r the tick's mean of it; 0 without the lag. */
static float lag_window_weight[3];
#if NMPC_CF_LAG
static const real lag_factor[3] = NMPC_MACRO(LAG_FACTOR); /* a = exp(-delta / T) */
#endif
static float actuator_thrust; /* positionController's thrust, 0 .. 65535 */
static attitude_t attitude_position; /* positionController's attitude, deg (legacy pitch) */
static float angle_integrated[2]; /* roll, pitch set points in modeVelocity, rad */
static float yaw_setpoint; /* rad, in (-pi, pi] */
static float yaw_previous; /* last measured yaw, rad, in (-pi, pi] */
static float yaw_turns; /* 2 pi times the number of wraps of the measured yaw */
/* The last period_ticks ticks' measurements, every tick (also idle or while the PID flies):
 * phi, theta, psi in (-pi, pi] (rad), omega (rad/s). */
#ifndef NMPC_CF_WINDOW_MAX
#define NMPC_CF_WINDOW_MAX 20 /* ticks: sample times up to 20 ms */
#endif
static float window[NMPC_CF_WINDOW_MAX][6];
static uint32_t window_next; /* where the next tick goes */
static uint32_t window_filled; /* ticks in it: period_ticks once that many have passed */

/* The position controller's tilt limits (posCtlPid.rLimit, pLimit, deg). */
static paramVarId_t tilt_limit_id[2];
static float tilt_limit_firmware[2]; /* their values before the NMPC lowered them */
static bool tilt_limit_lowered[2];

/* Telemetry (LOG_GROUP nmpc) and the hand-back (PARAM_GROUP nmpc). */
static int8_t log_status;
static uint16_t log_qp_iterations;
static uint16_t log_work;
static uint32_t log_step_cycles;
static uint16_t log_step_ticks;
static float log_eps;
static uint32_t log_overruns;
static uint32_t log_refused;
static uint8_t log_refusals;
static uint8_t log_hand_back;
static uint8_t log_cut;
static uint8_t log_active;
static float log_torque[3];
static float log_setpoint[3];
static float log_thrust;
#if NMPC_CF_DISTURBANCE
static float log_disturbance[3];
#endif
#if NMPC_CF_LAG
static float log_applied[3];
#endif
static uint8_t use_pid;
static uint8_t pid_fallback = 1u;

/* angle wrapped into (-pi, pi]; NaN if it is not finite. */
static float wrap_pi(float angle)
{
    if (angle > -PI_F && angle <= PI_F) {
        return angle; /* the usual case, without the division */
    }
    const float wrapped = remainderf(angle, 2.0f * PI_F);
    return wrapped <= -PI_F ? wrapped + 2.0f * PI_F : wrapped;
}

static float clamp(float value, float limit)
{
    return value > limit ? limit : (value < -limit ? -limit : value);
}

/* psi: the measured yaw made continuous across the +-180 deg wrap. */
static float unwrapped_yaw(float yaw)
{
    if (!isfinite(yaw)) {
        return yaw;
    }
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

static void tilt_limit_find(void)
{
    tilt_limit_id[0] = paramGetVarId("posCtlPid", "rLimit");
    tilt_limit_id[1] = paramGetVarId("posCtlPid", "pLimit");
}

/* The position controller's tilt limit lowered to the NMPC's set-point limit where it is above
 * (a parameter raised by the user; the firmware's 20 deg is below, see the static assert). A
 * value other than the one written here is the user's again: kept to put back. */
static void tilt_limit_lower(void)
{
    const float limit = NMPC_CF_SETPOINT_FRACTION * NMPC_MACRO(ANGLE_MAX) / DEG_TO_RAD;
    for (int i = 0; i < 2; ++i) {
        if (!PARAM_VARID_IS_VALID(tilt_limit_id[i])) {
            continue;
        }
        const float value = paramGetFloat(tilt_limit_id[i]);
        if (tilt_limit_lowered[i] && value == limit) {
            continue; /* still the one written here */
        }
        tilt_limit_lowered[i] = value > limit;
        if (tilt_limit_lowered[i]) {
            tilt_limit_firmware[i] = value;
            paramSetFloat(tilt_limit_id[i], limit);
        }
    }
}

static void tilt_limit_restore(void)
{
    for (int i = 0; i < 2; ++i) {
        if (tilt_limit_lowered[i] && PARAM_VARID_IS_VALID(tilt_limit_id[i])) {
            paramSetFloat(tilt_limit_id[i], tilt_limit_firmware[i]);
        }
        tilt_limit_lowered[i] = false;
    }
}

/* The set points that integrate from the current attitude, the position controller afresh. */
static void reset_integrated_setpoints(const state_t *state)
{
    angle_integrated[0] = state->attitude.roll * DEG_TO_RAD;
    angle_integrated[1] = -state->attitude.pitch * DEG_TO_RAD;
    positionControllerResetAllPID(state->position.x, state->position.y, state->position.z);
    positionControllerResetAllfilters();
}

/* The NMPC starts afresh from the current state: zero torque until its first step is done. */
static void restart(const state_t *state)
{
    ticks_active = 0u;
    awaiting_result = false;
    fresh_start = true;
    refusals_in_a_row = 0u;
    for (int i = 0; i < 3; ++i) {
        torque[i] = 0.0f;
        applied[i] = 0.0f; /* the controller's init: the motors at rest */
    }
    reset_integrated_setpoints(state);
    const float yaw = wrap_pi(state->attitude.yaw * DEG_TO_RAD);
    yaw_previous = isfinite(yaw) ? yaw : 0.0f;
    yaw_setpoint = yaw_previous;
    yaw_turns = 0.0f;
}

static void write_output(control_t *control, float thrust_si)
{
    control->controlMode = controlModeForceTorque;
    control->thrustSi = thrust_si;
    control->torqueX = torque[0];
    control->torqueY = torque[1];
    control->torqueZ = torque[2];
    log_thrust = thrust_si;
    for (int i = 0; i < 3; ++i) {
        log_torque[i] = torque[i];
    }
}

/* Zero output; the controller, its set points and the position controller start afresh. */
static void reset_output(control_t *control, const state_t *state)
{
    restart(state);
    log_active = 0u;
    write_output(control, 0.0f);
}

/* A roll (axis 0) or pitch (axis 1) set point, rad, right-handed (sign: -1 for the pitch). */
static float angle_setpoint(int axis, const setpoint_t *setpoint, bool position_mode,
                            float angle_deg, float position_deg, float rate_deg, float sign)
{
    const stab_mode_t mode = axis == 0 ? setpoint->mode.roll : setpoint->mode.pitch;
    const real limit = NMPC_CF_SETPOINT_FRACTION * NMPC_MACRO(ANGLE_MAX);
    float value;
    if (position_mode) {
        value = sign * position_deg * DEG_TO_RAD;
    } else if (mode == modeVelocity) {
        value = angle_integrated[axis] + sign * rate_deg * DEG_TO_RAD *
                                             (float)NMPC_MACRO(SAMPLE_TIME);
    } else {
        value = sign * angle_deg * DEG_TO_RAD;
    }
    if (isfinite(value)) { /* else refused by the step, and not integrated */
        value = clamp(value, limit); /* a rate stops there */
        angle_integrated[axis] = value;
    }
    return value;
}

/* The yaw set point, rad; a non-finite command is passed on once, never integrated. */
static float yaw_setpoint_update(const setpoint_t *setpoint)
{
    float value = yaw_setpoint;
    if (setpoint->mode.yaw == modeAbs) {
        value = setpoint->attitude.yaw * DEG_TO_RAD;
    } else if (setpoint->mode.yaw == modeVelocity) {
        value += setpoint->attitudeRate.yaw * DEG_TO_RAD * (float)NMPC_MACRO(SAMPLE_TIME);
    } else if (setpoint->mode.quat == modeAbs) {
        value = quaternion_yaw(&setpoint->attitudeQuaternion);
    } /* else modeDisable: the heading is held */
    value = wrap_pi(value);
    if (isfinite(value)) {
        yaw_setpoint = value;
    }
    return value;
}

/* One tick's attitude and gyro into the window. */
static void measure(const state_t *state, const sensorData_t *sensors)
{
    float *m = window[window_next];
    m[0] = state->attitude.roll * DEG_TO_RAD;
    m[1] = -state->attitude.pitch * DEG_TO_RAD;
    m[2] = wrap_pi(state->attitude.yaw * DEG_TO_RAD);
    m[3] = sensors->gyro.x * DEG_TO_RAD;
    m[4] = sensors->gyro.y * DEG_TO_RAD;
    m[5] = sensors->gyro.z * DEG_TO_RAD;
    window_next = (window_next + 1u) % period_ticks;
    window_filled += window_filled < period_ticks ? 1u : 0u;
}

/* x_k from the window's mean (see "State, decimated"); psi as the latest tick's, unwrapped,
 * plus the mean of the window's yaws relative to it. The rates: the latest tick's rate is the
 * mean plus (1/n) sum_j (omega_latest - omega_j), and omega_latest - omega_j is J^-1 times the
 * torque applied over the ticks from j on, so the torque over the window's m-th tick
 * (chronologically, m = 0 .. n - 2) counts (m + 1) / n: for the held command u,
 * n (n - 1) / 2 / n ticks, (n - 1) / 2, and for the lag's gap g to it at the last sample,
 * g r^(m + 1) c per tick (lag_window_weight). The applied estimate moves on by the sample. */
static void decimated_state(real x[6])
{
    const uint32_t latest = (window_next + period_ticks - 1u) % period_ticks;
    const float n = (float)window_filled;
    const float lag = 0.5f * (n - 1.0f) / (float)RATE_MAIN_LOOP; /* s */
    real eta[3] = {0.0f, 0.0f, 0.0f}, omega[3] = {0.0f, 0.0f, 0.0f};
    for (uint32_t j = 0u; j < window_filled; ++j) {
        eta[0] += window[j][0];
        eta[1] += window[j][1];
        eta[2] += wrap_pi(window[j][2] - window[latest][2]);
        for (int i = 0; i < 3; ++i) {
            omega[i] += window[j][3 + i];
        }
    }
    const float psi_latest = unwrapped_yaw(window[latest][2]);
    for (int i = 0; i < 3; ++i) {
        eta[i] /= n;
        omega[i] /= n;
    }
    eta[2] += psi_latest;
    NMPC(eta_dot_from_body_rates)(eta, omega, x + 3); /* the mean rate: mid-window */
    for (int i = 0; i < 3; ++i) {
        const float gap = applied[i] - torque[i];
        const float impulse = 0.5f * (n - 1.0f) * torque[i] + gap * lag_window_weight[i] / n;
        x[i] = eta[i] + lag * x[3 + i];
        omega[i] += impulse / ((float)RATE_MAIN_LOOP * inertia[i]);
#if NMPC_CF_LAG
        applied[i] = torque[i] + gap * lag_factor[i]; /* at this sample */
#else
        applied[i] = torque[i];
#endif
    }
    NMPC(eta_dot_from_body_rates)(x, omega, x + 3);
}

static void refusal_limit_reached(void)
{
    if (pid_fallback) {
        /* nmpc.usePid = 1 through the parameter system, which tells the client; the PID
         * takes over at the next position tick. */
        const paramVarId_t id = paramGetVarId("nmpc", "usePid");
        if (PARAM_VARID_IS_VALID(id)) {
            paramSetInt(id, 1);
        } else {
            use_pid = 1u;
        }
        log_hand_back = 1u;
    } else {
        motors_cut = true;
        log_cut = 1u;
    }
}

/* At a sample: take the task's result for the previous request, send this sample's. */
static void run_sample(const setpoint_t *setpoint, bool position_mode)
{
    nmpc_request next;
    decimated_state(next.x);
    next.eta_d[0] = angle_setpoint(0, setpoint, position_mode, setpoint->attitude.roll,
                                   attitude_position.roll, setpoint->attitudeRate.roll, 1.0f);
    next.eta_d[1] = angle_setpoint(1, setpoint, position_mode, setpoint->attitude.pitch,
                                   attitude_position.pitch, setpoint->attitudeRate.pitch, -1.0f);
    const float yaw_d = yaw_setpoint_update(setpoint);
    next.eta_d[2] = next.x[2] + wrap_pi(yaw_d - next.x[2]);
    next.fresh_start = fresh_start;
    for (int i = 0; i < 3; ++i) {
        log_setpoint[i] = next.eta_d[i];
    }

    SHARED_LOCK();
    const nmpc_result done = result;
    next.sequence = ++sequence_sent;
    request = next;
    request_pending = true;
    SHARED_UNLOCK();
    worker_signal();
    fresh_start = false;

    if (awaiting_result && done.sequence == next.sequence - 1u) {
        for (int i = 0; i < 3; ++i) {
            torque[i] = done.u[i]; /* zero for a refused step */
        }
        if (done.status < 0) {
            ++log_refused;
            if (++refusals_in_a_row >= NMPC_CF_REFUSALS_TO_HAND_BACK) {
                refusal_limit_reached();
            }
        } else {
            refusals_in_a_row = 0u;
        }
        log_refusals = (uint8_t)(refusals_in_a_row < 255u ? refusals_in_a_row : 255u);
        log_status = (int8_t)done.status;
        log_qp_iterations = (uint16_t)done.info.qp_iterations;
        log_work = (uint16_t)done.info.work;
        log_eps = (float)done.info.eps;
        log_step_cycles = done.cycles;
        log_step_ticks = (uint16_t)(done.ticks < 65535u ? done.ticks : 65535u);
#if NMPC_CF_DISTURBANCE
        for (int i = 0; i < 3; ++i) {
            log_disturbance[i] = (float)done.info.disturbance[i];
        }
#endif
#if NMPC_CF_LAG
        for (int i = 0; i < 3; ++i) {
            log_applied[i] = (float)done.info.applied_torque[i];
        }
#endif
    } else if (awaiting_result) {
        ++log_overruns;
    }
    awaiting_result = true;
}

/* The PID takes the craft at a position tick, started as from the ground (see "Hand-back"). */
static void pid_take_over(control_t *control, const setpoint_t *setpoint,
                          const sensorData_t *sensors, const state_t *state,
                          const stabilizerStep_t stabilizerStep)
{
    setpoint_t idle = *setpoint;
    idle.mode.z = modeDisable;
    idle.thrust = 0.0f;
    tilt_limit_restore();
    controllerPid(control, &idle, sensors, state, stabilizerStep);
    pid_flying = true;
    start_pending = true; /* for the NMPC's return */
    log_active = 0u;
}

static void nmpc_fly(control_t *control, const setpoint_t *setpoint, const state_t *state,
                     const stabilizerStep_t stabilizerStep)
{
    const bool position_mode = setpoint->mode.x != modeDisable && setpoint->mode.y != modeDisable;
    const bool mode_changed = memcmp(&setpoint->mode, &mode_previous, sizeof mode_previous) != 0;
    const bool starting = start_pending;
    mode_previous = setpoint->mode;
    if (starting) {
        start_pending = false;
        restart(state);
    } else if (mode_changed) {
        reset_integrated_setpoints(state); /* as controller_pid.c: no bump */
        fresh_start = true;
    }
    /* Also at a start or a mode change, so that a position-mode thrust is never stale. */
    if (RATE_DO_EXECUTE(POSITION_RATE, stabilizerStep) || starting || mode_changed) {
        tilt_limit_lower();
        positionController(&actuator_thrust, &attitude_position, setpoint, state);
    }
    const float thrust = setpoint->mode.z == modeDisable ? setpoint->thrust : actuator_thrust;
    const bool idle = !supervisorIsArmed() || !(thrust >= NMPC_CF_IDLE_THRUST);
    if (idle) {
        motors_cut = false;
        log_cut = 0u;
    }
    /* period_ticks is 0 only for a sample time the window cannot hold (the self-test fails). */
    if (idle || motors_cut || period_ticks == 0u) {
        reset_output(control, state);
        return;
    }
    if (window_filled == period_ticks) { /* (after init, the first window fills first) */
        if (ticks_active % period_ticks == 0u) {
            run_sample(setpoint, position_mode);
        }
        ++ticks_active;
    }
    if (motors_cut) {
        reset_output(control, state);
        return;
    }
    log_active = 1u;
    write_output(control, thrust / THRUST_FULL_SCALE * powerDistributionGetMaxThrust());
}

void controllerOutOfTreeInit(void)
{
    controllerPidInit();
    period_ticks = (uint32_t)((float)RATE_MAIN_LOOP * (float)NMPC_MACRO(SAMPLE_TIME) + 0.5f);
    if (period_ticks > NMPC_CF_WINDOW_MAX) {
        period_ticks = 0u; /* the self-test fails; the output stays zero */
    }
    window_next = window_filled = 0u;
    for (int i = 0; i < 3; ++i) {
        applied[i] = 0.0f;
        lag_window_weight[i] = 0.0f;
#if NMPC_CF_LAG
        const float tick = period_ticks ? powf(lag_factor[i], 1.0f / (float)period_ticks) : 0.0f;
        const float mean = tick > 0.0f ? (1.0f - tick) / -logf(tick) : 0.0f;
        float power = tick;
        for (uint32_t m = 0u; m + 1u < period_ticks; ++m, power *= tick) {
            lag_window_weight[i] += (float)(m + 1u) * power * mean;
        }
#endif
    }
    cycle_counter_start();
    tilt_limit_find();
    worker_start();
    start_pending = true;
    pid_flying = false;
    motors_cut = false;
    awaiting_result = false;
    for (int i = 0; i < 3; ++i) {
        torque[i] = 0.0f;
    }
    log_active = log_hand_back = log_cut = log_refusals = 0u;
}

/* The controller's sample time must be a whole number of stabilizer ticks, at most
 * NMPC_CF_WINDOW_MAX. */
bool controllerOutOfTreeTest(void)
{
    const float period = (float)RATE_MAIN_LOOP * (float)NMPC_MACRO(SAMPLE_TIME);
    return period_ticks >= 1u && period_ticks <= NMPC_CF_WINDOW_MAX &&
           fabsf(period - (float)period_ticks) < 1e-3f;
}

void controllerOutOfTree(control_t *control, const setpoint_t *setpoint,
                         const sensorData_t *sensors, const state_t *state,
                         const stabilizerStep_t stabilizerStep)
{
    ++stabilizer_ticks;
    if (period_ticks != 0u) {
        measure(state, sensors);
    }
    if (use_pid && (pid_flying || RATE_DO_EXECUTE(POSITION_RATE, stabilizerStep))) {
        if (!pid_flying) {
            pid_take_over(control, setpoint, sensors, state, stabilizerStep);
        }
        controllerPid(control, setpoint, sensors, state, stabilizerStep);
        return;
    }
    if (!use_pid && pid_flying) {
        pid_flying = false; /* start_pending: the NMPC starts from the current state */
        log_hand_back = 0u;
    }
    nmpc_fly(control, setpoint, state, stabilizerStep);
}

LOG_GROUP_START(nmpc)
LOG_ADD(LOG_INT8, status, &log_status)          /* <NAME>_STATUS_* of the last step */
LOG_ADD(LOG_UINT16, qpIter, &log_qp_iterations) /* its active-set iterations */
LOG_ADD(LOG_UINT16, work, &log_work)            /* its work units ([rti] max_work) */
LOG_ADD(LOG_UINT32, stepCycles, &log_step_cycles) /* its own CPU cycles (DWT, see above) */
LOG_ADD(LOG_UINT16, stepTicks, &log_step_ticks) /* stabilizer ticks within it (pre-emptions) */
LOG_ADD(LOG_FLOAT, eps, &log_eps)               /* its terminal set radius (33) */
LOG_ADD(LOG_UINT32, overruns, &log_overruns)    /* steps not done by the next sample */
LOG_ADD(LOG_UINT8, refusals, &log_refusals)     /* refused steps in a row */
LOG_ADD(LOG_UINT32, refused, &log_refused)      /* refused steps in all */
LOG_ADD(LOG_UINT8, handBack, &log_hand_back)    /* 1: refusals handed the craft to the PID */
LOG_ADD(LOG_UINT8, cut, &log_cut)               /* 1: refusals cut the motors */
LOG_ADD(LOG_UINT8, active, &log_active)         /* 1 while the NMPC drives the motors */
LOG_ADD(LOG_FLOAT, tauX, &log_torque[0])        /* the torque applied, N m */
LOG_ADD(LOG_FLOAT, tauY, &log_torque[1])
LOG_ADD(LOG_FLOAT, tauZ, &log_torque[2])
LOG_ADD(LOG_FLOAT, phiD, &log_setpoint[0])      /* the set point sent, rad (right-handed) */
LOG_ADD(LOG_FLOAT, thetaD, &log_setpoint[1])
LOG_ADD(LOG_FLOAT, psiD, &log_setpoint[2])
LOG_ADD(LOG_FLOAT, thrust, &log_thrust)         /* thrustSi, N */
#if NMPC_CF_DISTURBANCE
LOG_ADD(LOG_FLOAT, dHatX, &log_disturbance[0])  /* the disturbance estimate d_hat, N m */
LOG_ADD(LOG_FLOAT, dHatY, &log_disturbance[1])
LOG_ADD(LOG_FLOAT, dHatZ, &log_disturbance[2])
#endif
#if NMPC_CF_LAG
LOG_ADD(LOG_FLOAT, tauAppX, &log_applied[0])    /* the applied torque's estimate, N m */
LOG_ADD(LOG_FLOAT, tauAppY, &log_applied[1])    /* (info.applied_torque of the last step) */
LOG_ADD(LOG_FLOAT, tauAppZ, &log_applied[2])
#endif
LOG_GROUP_STOP(nmpc)

PARAM_GROUP_START(nmpc)
PARAM_ADD(PARAM_UINT8, usePid, &use_pid)           /* 1: the firmware's PID flies instead */
PARAM_ADD(PARAM_UINT8, pidFallback, &pid_fallback) /* refusals: 1 hand to the PID, 0 cut */
PARAM_GROUP_STOP(nmpc)
