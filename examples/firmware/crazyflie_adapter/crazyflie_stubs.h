/*
 * crazyflie_stubs.h: the few Crazyflie firmware types and macros that controller_nmpc.c
 * uses, written from the firmware's documented interface (stabilizer_types.h, controller.h,
 * the out-of-tree controller API) so that the adapter compiles on its own. Only the fields
 * the adapter reads or writes are declared; in the firmware they live among others (and,
 * for control_t and Axis3f, inside unions), which does not change the code that names them.
 * In a firmware build, define CRAZYFLIE_FIRMWARE and the real headers are used instead.
 */
#ifndef CRAZYFLIE_STUBS_H
#define CRAZYFLIE_STUBS_H

#include <stdbool.h>
#include <stdint.h>

/* The stabilizer loop runs at RATE_MAIN_LOOP Hz; a function that should run at rate_hz runs
 * when RATE_DO_EXECUTE(rate_hz, tick) is true. */
#define RATE_MAIN_LOOP 1000
#define RATE_DO_EXECUTE(rate_hz, tick) (((tick) % (RATE_MAIN_LOOP / (rate_hz))) == 0)

typedef struct {
    float x, y, z;
} Axis3f;

/* Euler angles in degrees. In state_t the pitch has the "legacy CF2" sign: it is the
 * negative of the right-handed pitch about the body y axis (x forward, y left, z up). */
typedef struct {
    uint32_t timestamp;
    float roll, pitch, yaw;
} attitude_t;

typedef enum {
    modeDisable = 0,
    modeAbs,
    modeVelocity
} stab_mode_t;

typedef struct {
    attitude_t attitude;     /* deg; pitch with the same legacy sign as state_t */
    attitude_t attitudeRate; /* deg/s, used by the axes in modeVelocity */
    float thrust;            /* the commander's thrust, 0 .. 65535 */
    struct {
        stab_mode_t roll, pitch, yaw;
    } mode;
} setpoint_t;

typedef struct {
    Axis3f gyro; /* body rates, deg/s, right-handed body axes (x forward, y left, z up) */
} sensorData_t;

typedef struct {
    attitude_t attitude; /* deg, legacy pitch sign */
} state_t;

typedef enum {
    controlModeLegacy = 0,
    controlModeForceTorque = 1,
    controlModeForce = 2
} control_mode_t;

typedef struct {
    float thrustSi;                /* N, controlModeForceTorque */
    float torqueX, torqueY, torqueZ; /* N m about the body axes, controlModeForceTorque */
    control_mode_t controlMode;
} control_t;

/* The out-of-tree controller (CONFIG_CONTROLLER_OOT): called by the stabilizer loop at
 * RATE_MAIN_LOOP Hz with the loop's tick count. */
void controllerOutOfTreeInit(void);
bool controllerOutOfTreeTest(void);
void controllerOutOfTree(control_t *control, const setpoint_t *setpoint,
                         const sensorData_t *sensors, const state_t *state,
                         const uint32_t tick);

#endif /* CRAZYFLIE_STUBS_H */
