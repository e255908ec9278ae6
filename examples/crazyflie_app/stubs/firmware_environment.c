/* firmware_environment.c: see firmware_environment.h. */
#include "firmware_environment.h"

#include <math.h>
#include <string.h>

#include "crazyflie_stubs.h"

static bool armed;
static float max_thrust;
static uint32_t cycles;
static float position_thrust, position_roll, position_pitch;
static uint32_t position_resets, pid_calls, pid_resets;

void environmentSetArmed(bool value) { armed = value; }
void environmentSetMaxThrust(float newtons) { max_thrust = newtons; }
void environmentSetCycles(uint32_t value) { cycles = value; }

/* ---- the cycle counter and a scheduler that pre-empts the NMPC task ------------------------
 * The adapter reads the counter at its step's start and end. environmentSetStepCycles(own,
 * other) makes the next steps take `own` cycles of their own, halfway through which another
 * task runs for `other`: at the end read the counter has moved by own + other, and the NMPC
 * task was switched out, then the other task (the adapter's hook, with the counter at each
 * switch, as tasks.c calls it). */
const char cfStubNmpcTask = 0;
static const char other_task = 0;
static uint32_t step_own, step_other;
static uint32_t reads; /* counter reads of the step, outside the hooks */
static bool in_scheduler;

void environmentSetStepCycles(uint32_t own, uint32_t other)
{
    step_own = own;
    step_other = other;
    reads = 0u;
}
void environmentSetPositionOutput(float thrust, float roll, float pitch)
{
    position_thrust = thrust;
    position_roll = roll;
    position_pitch = pitch;
}
uint32_t environmentPositionResets(void) { return position_resets; }
uint32_t environmentPidCalls(void) { return pid_calls; }
uint32_t environmentPidResets(void) { return pid_resets; }

bool supervisorIsArmed(void) { return armed; }
float powerDistributionGetMaxThrust(void) { return max_thrust; }
uint32_t cycleCounterRead(void)
{
    if (in_scheduler || step_own == 0u || reads++ % 2u == 0u) {
        return cycles; /* a hook's read, or the step's start */
    }
    cycles += step_own / 2u;
    in_scheduler = true;
    nmpcTaskSwitchedOut(&cfStubNmpcTask); /* the other task comes in */
    cycles += step_other;
    nmpcTaskSwitchedOut(&other_task); /* the NMPC task comes back */
    in_scheduler = false;
    cycles += step_own - step_own / 2u;
    return cycles;
}

/* ---- parameters: the position controller's tilt limits (ids 0, 1), the adapter's group nmpc
 * (ids from NMPC_PARAM_FIRST, in its table's order) ------------------------------------------ */

#define NMPC_PARAM_FIRST 16u
static float tilt_limits[2] = {PID_VEL_ROLL_MAX, PID_VEL_PITCH_MAX}; /* posCtlPid.rLimit, pLimit */

paramVarId_t paramGetVarId(const char *group, const char *name)
{
    paramVarId_t id = {0xffffu, 0u};
    if (strcmp(group, "posCtlPid") == 0 && strcmp(name, "rLimit") == 0) {
        id.id = 0u;
    } else if (strcmp(group, "posCtlPid") == 0 && strcmp(name, "pLimit") == 0) {
        id.id = 1u;
    } else if (strcmp(group, "nmpc") == 0) {
        for (uint16_t i = 0u; cf_stub_param_nmpc[i].name != NULL; ++i) {
            if (strcmp(cf_stub_param_nmpc[i].name, name) == 0) {
                id.id = (uint16_t)(NMPC_PARAM_FIRST + i);
            }
        }
    }
    return id;
}
float paramGetFloat(paramVarId_t varid) { return varid.id < 2u ? tilt_limits[varid.id] : 0.0f; }
void paramSetFloat(paramVarId_t varid, float valuef)
{
    if (varid.id < 2u) {
        tilt_limits[varid.id] = valuef;
    }
}
void paramSetInt(paramVarId_t varid, int valuei) /* the nmpc group's uint8 parameters */
{
    if (varid.id >= NMPC_PARAM_FIRST && varid.id != 0xffffu) {
        *(uint8_t *)cf_stub_param_nmpc[varid.id - NMPC_PARAM_FIRST].address = (uint8_t)valuei;
    }
}
void environmentSetTiltLimits(float roll, float pitch)
{
    tilt_limits[0] = roll;
    tilt_limits[1] = pitch;
}
float environmentTiltLimit(int axis) { return axis == 0 || axis == 1 ? tilt_limits[axis] : 0.0f; }

static void *variable(cf_stub_variable *table, const char *name)
{
    for (; table->name != NULL; ++table) {
        if (strcmp(table->name, name) == 0) {
            return table->address;
        }
    }
    return NULL;
}
void *environmentLogVariable(const char *name) { return variable(cf_stub_log_nmpc, name); }
void *environmentParamVariable(const char *name) { return variable(cf_stub_param_nmpc, name); }

/* ---- the position controller: a set output, clamped to its tilt limits -------------------- */

void positionControllerResetAllPID(float xActual, float yActual, float zActual)
{
    (void)xActual;
    (void)yActual;
    (void)zActual;
    ++position_resets;
}

void positionControllerResetAllfilters(void) {}

static float limited(float value, float limit)
{
    return value > limit ? limit : (value < -limit ? -limit : value);
}

void positionController(float *thrust, attitude_t *attitude, const setpoint_t *setpoint,
                        const state_t *state)
{
    (void)setpoint;
    (void)state;
    *thrust = position_thrust;
    attitude->roll = limited(position_roll, tilt_limits[0]);
    attitude->pitch = limited(position_pitch, tilt_limits[1]);
}

/* ---- the PID controller --------------------------------------------------------------------
 * A model of controller_pid.c with attitude_pid_controller.c and pid.c at their defaults
 * (platform_defaults_cf2.h), in what the hand-back depends on: the attitude loop on the 500 Hz
 * ticks only (roll, pitch and yaw are written there and nowhere else), the thrust and
 * controlModeLegacy every tick, a reset of its integrators (and the position controller's) on
 * a change of the set point's modes and at zero thrust, the yaw target then the current
 * heading, integrated in modeVelocity. Position mode flies positionController's attitude.
 * Angle PIDs (deg -> deg/s) then rate PIDs (deg/s -> the int16 command), each with its
 * integral limit, the derivative on the measurement; no derivative filter. */

typedef struct {
    float kp, ki, kd, integral_limit;
    float integral, previous_measured;
} pid_gain;

static pid_gain angle_pid[3] = {{6.0f, 3.0f, 0.0f, 20.0f, 0.0f, 0.0f},
                                {6.0f, 3.0f, 0.0f, 20.0f, 0.0f, 0.0f},
                                {6.0f, 1.0f, 0.35f, 360.0f, 0.0f, 0.0f}};
static pid_gain rate_pid[3] = {{250.0f, 500.0f, 2.5f, 33.3f, 0.0f, 0.0f},
                               {250.0f, 500.0f, 2.5f, 33.3f, 0.0f, 0.0f},
                               {120.0f, 16.7f, 0.0f, 166.7f, 0.0f, 0.0f}};
static attitude_t pid_desired; /* deg, legacy pitch */
static float pid_thrust;
static setpoint_mode_t pid_mode_previous; /* zero: the first call resets */

#define PID_DT (1.0f / (float)ATTITUDE_RATE)

static float heading_difference(float degrees)
{
    return degrees - 360.0f * roundf(degrees / 360.0f);
}

static float pid_run(pid_gain *p, float desired, float measured, bool heading)
{
    float error = desired - measured;
    float delta = -(measured - p->previous_measured);
    if (heading) {
        error = heading_difference(error);
        delta = heading_difference(delta);
    }
    p->previous_measured = measured;
    p->integral = limited(p->integral + error * PID_DT, p->integral_limit);
    return p->kp * error + p->ki * p->integral + p->kd * delta / PID_DT;
}

static void pid_reset(const state_t *state)
{
    const float measured[3] = {state->attitude.roll, state->attitude.pitch, state->attitude.yaw};
    for (int i = 0; i < 3; ++i) {
        angle_pid[i].integral = rate_pid[i].integral = 0.0f;
        angle_pid[i].previous_measured = measured[i];
        rate_pid[i].previous_measured = 0.0f;
    }
    positionControllerResetAllPID(state->position.x, state->position.y, state->position.z);
    pid_desired.roll = state->attitude.roll;
    pid_desired.pitch = state->attitude.pitch;
    ++pid_resets;
}

static int16_t int16_saturated(float value)
{
    return (int16_t)limited(value, 32767.0f);
}

void controllerPidInit(void)
{
    memset(&pid_mode_previous, 0, sizeof pid_mode_previous);
}

void controllerPid(control_t *control, const setpoint_t *setpoint, const sensorData_t *sensors,
                   const state_t *state, const stabilizerStep_t stabilizerStep)
{
    ++pid_calls;
    control->controlMode = controlModeLegacy;
    if (memcmp(&setpoint->mode, &pid_mode_previous, sizeof pid_mode_previous) != 0) {
        pid_reset(state);
    }
    pid_mode_previous = setpoint->mode;
    const bool attitude_tick = RATE_DO_EXECUTE(ATTITUDE_RATE, stabilizerStep);
    if (attitude_tick) {
        if (setpoint->mode.yaw == modeVelocity) {
            pid_desired.yaw = heading_difference(pid_desired.yaw +
                                                 setpoint->attitudeRate.yaw * PID_DT);
        } else if (setpoint->mode.yaw == modeAbs) {
            pid_desired.yaw = setpoint->attitude.yaw;
        }
    }
    if (RATE_DO_EXECUTE(POSITION_RATE, stabilizerStep)) {
        positionController(&pid_thrust, &pid_desired, setpoint, state);
    }
    if (attitude_tick) {
        if (setpoint->mode.z == modeDisable) {
            pid_thrust = setpoint->thrust;
        }
        if (setpoint->mode.x == modeDisable || setpoint->mode.y == modeDisable) {
            pid_desired.roll = setpoint->attitude.roll;
            pid_desired.pitch = setpoint->attitude.pitch;
        }
        float rate_desired[3] = {
            pid_run(&angle_pid[0], pid_desired.roll, state->attitude.roll, false),
            pid_run(&angle_pid[1], pid_desired.pitch, state->attitude.pitch, false),
            pid_run(&angle_pid[2], pid_desired.yaw, state->attitude.yaw, true)};
        if (setpoint->mode.roll == modeVelocity) {
            rate_desired[0] = setpoint->attitudeRate.roll;
        }
        if (setpoint->mode.pitch == modeVelocity) {
            rate_desired[1] = setpoint->attitudeRate.pitch;
        }
        const float rate[3] = {sensors->gyro.x, -sensors->gyro.y, sensors->gyro.z};
        control->roll = int16_saturated(pid_run(&rate_pid[0], rate_desired[0], rate[0], false));
        control->pitch = int16_saturated(pid_run(&rate_pid[1], rate_desired[1], rate[1], false));
        control->yaw = (int16_t)-int16_saturated(
            pid_run(&rate_pid[2], rate_desired[2], rate[2], false));
    }
    control->thrust = pid_thrust;
    if (control->thrust == 0.0f) {
        control->roll = control->pitch = control->yaw = 0;
        pid_reset(state);
        pid_desired.yaw = state->attitude.yaw;
    }
}

float environmentPidYawTarget(void) { return pid_desired.yaw; }

size_t environmentStructSize(int which)
{
    const size_t sizes[] = {sizeof(setpoint_t), sizeof(sensorData_t), sizeof(state_t),
                            sizeof(control_t)};
    return which >= 0 && which < 4 ? sizes[which] : 0u;
}
