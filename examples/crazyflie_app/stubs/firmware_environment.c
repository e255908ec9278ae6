/* firmware_environment.c: see firmware_environment.h. */
#include "firmware_environment.h"

#include "crazyflie_stubs.h"

static bool armed;
static float max_thrust;
static uint64_t micros;
static float position_thrust, position_roll, position_pitch;
static uint32_t position_resets, pid_calls;

void environmentSetArmed(bool value) { armed = value; }
void environmentSetMaxThrust(float newtons) { max_thrust = newtons; }
void environmentSetMicros(uint64_t value) { micros = value; }
void environmentSetPositionOutput(float thrust, float roll, float pitch)
{
    position_thrust = thrust;
    position_roll = roll;
    position_pitch = pitch;
}
uint32_t environmentPositionResets(void) { return position_resets; }
uint32_t environmentPidCalls(void) { return pid_calls; }

bool supervisorIsArmed(void) { return armed; }
float powerDistributionGetMaxThrust(void) { return max_thrust; }
uint64_t usecTimestamp(void) { return micros; }

void positionControllerResetAllPID(float xActual, float yActual, float zActual)
{
    (void)xActual;
    (void)yActual;
    (void)zActual;
    ++position_resets;
}

void positionControllerResetAllfilters(void) {}

void positionController(float *thrust, attitude_t *attitude, const setpoint_t *setpoint,
                        const state_t *state)
{
    (void)setpoint;
    (void)state;
    *thrust = position_thrust;
    attitude->roll = position_roll;
    attitude->pitch = position_pitch;
}

void controllerPidInit(void) {}

/* The PID's output at zero error: the legacy mode with the set point's thrust. */
void controllerPid(control_t *control, const setpoint_t *setpoint, const sensorData_t *sensors,
                   const state_t *state, const stabilizerStep_t stabilizerStep)
{
    (void)sensors;
    (void)state;
    (void)stabilizerStep;
    ++pid_calls;
    control->controlMode = controlModeLegacy;
    control->roll = control->pitch = control->yaw = 0;
    control->thrust = setpoint->thrust;
}

size_t environmentStructSize(int which)
{
    const size_t sizes[] = {sizeof(setpoint_t), sizeof(sensorData_t), sizeof(state_t),
                            sizeof(control_t)};
    return which >= 0 && which < 4 ? sizes[which] : 0u;
}
