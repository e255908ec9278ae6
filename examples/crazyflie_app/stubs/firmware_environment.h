/*
 * firmware_environment.h: stand-ins for the firmware functions that controller_nmpc.c calls
 * (crazyflie_stubs.h), for a stub build (NMPC_CF_STUBS). The caller sets what the firmware
 * would report: the supervisor's arming, the maximum thrust, the clock, and what the
 * position controller and the PID controller return.
 */
#ifndef FIRMWARE_ENVIRONMENT_H
#define FIRMWARE_ENVIRONMENT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

void environmentSetArmed(bool armed);
void environmentSetMaxThrust(float newtons); /* powerDistributionGetMaxThrust(), N */
void environmentSetMicros(uint64_t micros);  /* usecTimestamp() */
/* positionController's output: the thrust (0 .. 65535) and attitude (deg, legacy pitch). */
void environmentSetPositionOutput(float thrust, float roll, float pitch);
/* Calls of positionControllerResetAllPID and of controllerPid since the start. */
uint32_t environmentPositionResets(void);
uint32_t environmentPidCalls(void);
/* sizeof setpoint_t, sensorData_t, state_t, control_t (which = 0 .. 3), for a caller that
 * declares them itself (the CI test's cffi). */
size_t environmentStructSize(int which);

#endif /* FIRMWARE_ENVIRONMENT_H */
