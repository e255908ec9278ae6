/*
 * firmware_environment.h: stand-ins for the firmware functions that controller_nmpc.c calls
 * (crazyflie_stubs.h), for a stub build (NMPC_CF_STUBS). The caller sets what the firmware
 * would report: the supervisor's arming, the maximum thrust, the cycle counter, what the
 * position controller returns; the PID controller is a model of the firmware's
 * (firmware_environment.c). The adapter's LOG and PARAM variables are found by name.
 */
#ifndef FIRMWARE_ENVIRONMENT_H
#define FIRMWARE_ENVIRONMENT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

void environmentSetArmed(bool armed);
void environmentSetMaxThrust(float newtons); /* powerDistributionGetMaxThrust(), N */
void environmentSetCycles(uint32_t cycles);  /* the cycle counter */
/* From the next step on, each step takes `own` cycles of its own and is pre-empted for
 * `other` cycles by another task halfway (firmware_environment.c); own 0: the counter holds. */
void environmentSetStepCycles(uint32_t own, uint32_t other);
/* positionController's output: the thrust (0 .. 65535) and attitude (deg, legacy pitch),
 * the attitude clamped to the tilt limits (the parameters posCtlPid.rLimit, pLimit, deg). */
void environmentSetPositionOutput(float thrust, float roll, float pitch);
void environmentSetTiltLimits(float roll, float pitch);
float environmentTiltLimit(int axis); /* 0: rLimit, 1: pLimit */
/* Calls of positionControllerResetAllPID, of controllerPid, and the PID's resets of its
 * integrators, since the start. */
uint32_t environmentPositionResets(void);
uint32_t environmentPidCalls(void);
uint32_t environmentPidResets(void);
float environmentPidYawTarget(void); /* the PID's yaw set point, deg */
/* The address of the adapter's LOG or PARAM variable nmpc.<name>, NULL if there is none. */
void *environmentLogVariable(const char *name);
void *environmentParamVariable(const char *name);
/* sizeof setpoint_t, sensorData_t, state_t, control_t (which = 0 .. 3), for a caller that
 * declares them itself (the CI test's cffi). */
size_t environmentStructSize(int which);

#endif /* FIRMWARE_ENVIRONMENT_H */
