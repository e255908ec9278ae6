/*
 * crazyflie_stubs.h: the Crazyflie firmware types, macros and functions that controller_nmpc.c
 * uses, for building the adapter without the firmware (NMPC_CF_STUBS: the CI test and the
 * QEMU measurement). Written from the firmware's headers (bitcraze/crazyflie-firmware at
 * 2a18fc2: stabilizer_types.h, imu_types.h, controller.h, controller_pid.h,
 * position_controller.h, power_distribution.h, supervisor.h, log.h, param.h, param_logic.h,
 * platform_defaults_cf2.h).
 *
 * The structs keep every field up to the last one the adapter touches, in the firmware's
 * order, so that a test fills them as the firmware does; the static asserts below pin the
 * offsets the adapter uses to the firmware's layout (4-byte floats and uint32_t, 8-byte-aligned
 * uint64_t on the Cortex-M4 and on a 64-bit host; the enums' size differs, see below).
 * The functions are implemented by firmware_environment.c in a stub build.
 */
#ifndef CRAZYFLIE_STUBS_H
#define CRAZYFLIE_STUBS_H

#include <stddef.h>
#include <stdbool.h>
#include <stdint.h>

/* ---- stabilizer_types.h ------------------------------------------------------------------ */

#define RATE_1000_HZ 1000
#define RATE_500_HZ 500
#define RATE_100_HZ 100
#define RATE_MAIN_LOOP RATE_1000_HZ
#define ATTITUDE_RATE RATE_500_HZ
#define POSITION_RATE RATE_100_HZ
#define RATE_DO_EXECUTE(RATE_HZ, TICK) ((TICK % (RATE_MAIN_LOOP / RATE_HZ)) == 0)

typedef uint32_t stabilizerStep_t;

typedef union {
    struct {
        float x;
        float y;
        float z;
    };
    float axis[3];
} Axis3f; /* imu_types.h */

typedef struct attitude_s {
    uint32_t timestamp;
    float roll; /* deg */
    float pitch; /* deg; in state_t and setpoint_t with the legacy CF2 sign (inverted) */
    float yaw; /* deg */
} attitude_t;

struct vec3_s {
    uint32_t timestamp;
    float x;
    float y;
    float z;
};
typedef struct vec3_s point_t;
typedef struct vec3_s velocity_t;
typedef struct vec3_s acc_t;
typedef struct vec3_s jerk_t;

typedef struct quaternion_s {
    union {
        struct {
            float q0;
            float q1;
            float q2;
            float q3;
        };
        struct {
            float x;
            float y;
            float z;
            float w;
        };
    };
} quaternion_t;

typedef struct baro_s {
    float pressure;
    float temperature;
    float asl;
} baro_t;

typedef struct sensorData_s {
    Axis3f acc; /* Gs */
    Axis3f gyro; /* deg/s, right-handed body axes (x forward, y left, z up) */
    Axis3f mag;
    baro_t baro;
    uint64_t interruptTimestamp;
} sensorData_t;

typedef struct state_s {
    attitude_t attitude; /* deg (legacy CF2 body coordinate system, where pitch is inverted) */
    quaternion_t attitudeQuaternion;
    point_t position; /* m */
    velocity_t velocity; /* m/s */
    acc_t acc;
} state_t;

#define STABILIZER_NR_OF_MOTORS 4

typedef enum control_mode_e {
    controlModeLegacy = 0,
    controlModeForceTorque = 1,
    controlModeForce = 2,
} control_mode_t;

typedef struct control_s {
    union {
        struct { /* controlModeLegacy */
            int16_t roll;
            int16_t pitch;
            int16_t yaw;
            float thrust;
        };
        struct { /* controlModeForceTorque */
            float thrustSi; /* N */
            union { /* N m */
                float torque[3];
                struct {
                    float torqueX;
                    float torqueY;
                    float torqueZ;
                };
            };
        };
        float normalizedForces[STABILIZER_NR_OF_MOTORS]; /* controlModeForce */
    };
    control_mode_t controlMode;
} control_t;

typedef enum mode_e {
    modeDisable = 0,
    modeAbs,
    modeVelocity
} stab_mode_t;

typedef struct {
    stab_mode_t x;
    stab_mode_t y;
    stab_mode_t z;
    stab_mode_t roll;
    stab_mode_t pitch;
    stab_mode_t yaw;
    stab_mode_t quat;
} setpoint_mode_t;

typedef struct setpoint_s {
    uint32_t timestamp;
    attitude_t attitude; /* deg */
    attitude_t attitudeRate; /* deg/s */
    quaternion_t attitudeQuaternion;
    float thrust; /* 0 .. 65535 */
    point_t position;
    velocity_t velocity;
    acc_t acceleration;
    jerk_t jerk;
    bool velocity_body;
    setpoint_mode_t mode;
} setpoint_t;

/* The firmware's layout, from its headers (byte offsets). Enums take 1 byte on the firmware's
 * target (arm-none-eabi's AAPCS: the smallest integer type that holds them) and 4 on a usual
 * host, which moves setpoint_t's modes: mode.x is at 121 on the target, 124 on such a host. */
#define CF_STUB_ENUM_BYTES sizeof(stab_mode_t)
_Static_assert(CF_STUB_ENUM_BYTES == 1 || CF_STUB_ENUM_BYTES == 4, "enum size");
_Static_assert(offsetof(setpoint_t, attitude.roll) == 8, "setpoint_t layout");
_Static_assert(offsetof(setpoint_t, attitude.pitch) == 12, "setpoint_t layout");
_Static_assert(offsetof(setpoint_t, attitude.yaw) == 16, "setpoint_t layout");
_Static_assert(offsetof(setpoint_t, attitudeRate.roll) == 24, "setpoint_t layout");
_Static_assert(offsetof(setpoint_t, attitudeRate.yaw) == 32, "setpoint_t layout");
_Static_assert(offsetof(setpoint_t, attitudeQuaternion.x) == 36, "setpoint_t layout");
_Static_assert(offsetof(setpoint_t, attitudeQuaternion.w) == 48, "setpoint_t layout");
_Static_assert(offsetof(setpoint_t, thrust) == 52, "setpoint_t layout");
_Static_assert(offsetof(setpoint_t, velocity_body) == 120, "setpoint_t layout");
_Static_assert(offsetof(setpoint_t, mode.x) == (CF_STUB_ENUM_BYTES == 1 ? 121 : 124),
               "setpoint_t layout");
_Static_assert(offsetof(setpoint_t, mode.z) == offsetof(setpoint_t, mode.x) + 2 * CF_STUB_ENUM_BYTES,
               "setpoint_t layout");
_Static_assert(offsetof(setpoint_t, mode.roll) ==
               offsetof(setpoint_t, mode.x) + 3 * CF_STUB_ENUM_BYTES, "setpoint_t layout");
_Static_assert(offsetof(setpoint_t, mode.yaw) ==
               offsetof(setpoint_t, mode.x) + 5 * CF_STUB_ENUM_BYTES, "setpoint_t layout");
_Static_assert(offsetof(setpoint_t, mode.quat) ==
               offsetof(setpoint_t, mode.x) + 6 * CF_STUB_ENUM_BYTES, "setpoint_t layout");
_Static_assert(sizeof(setpoint_t) == (CF_STUB_ENUM_BYTES == 1 ? 128 : 152), "setpoint_t layout");
_Static_assert(offsetof(sensorData_t, gyro.x) == 12, "sensorData_t layout");
_Static_assert(offsetof(sensorData_t, gyro.z) == 20, "sensorData_t layout");
_Static_assert(offsetof(state_t, attitude.roll) == 4, "state_t layout");
_Static_assert(offsetof(state_t, attitude.yaw) == 12, "state_t layout");
_Static_assert(offsetof(state_t, position.x) == 36, "state_t layout");
_Static_assert(sizeof(state_t) == 80, "state_t layout");
_Static_assert(offsetof(control_t, thrustSi) == 0, "control_t layout");
_Static_assert(offsetof(control_t, torqueX) == 4, "control_t layout");
_Static_assert(offsetof(control_t, torqueZ) == 12, "control_t layout");
_Static_assert(offsetof(control_t, controlMode) == 16, "control_t layout");
_Static_assert(sizeof(control_t) == 20, "control_t layout");

/* ---- platform_defaults_cf2.h: the vehicle (CONFIG_CRAZYFLIE_21_PLUS, the default; a build
 * may define others, as the thrust upgrade kit's: 0.0325 kg, 0.18 N, 0.0051648627905205285 m) */
#ifndef ARM_LENGTH
#define ARM_LENGTH 0.046f /* m */
#endif
#ifndef CF_MASS
#define CF_MASS 0.029f /* kg */
#endif
#ifndef THRUST_MAX
#define THRUST_MAX 0.12f /* N per motor */
#endif
#ifndef THRUST2TORQUE
#define THRUST2TORQUE 0.0069928948992470565f /* m */
#endif
/* The position controller's tilt limits' defaults (posCtlPid.rLimit, pLimit), deg. */
#ifndef PID_VEL_ROLL_MAX
#define PID_VEL_ROLL_MAX 20.0f
#endif
#ifndef PID_VEL_PITCH_MAX
#define PID_VEL_PITCH_MAX 20.0f
#endif

/* ---- controller.h: the out-of-tree controller (CONFIG_CONTROLLER_OOT) --------------------- */
void controllerOutOfTreeInit(void);
bool controllerOutOfTreeTest(void);
void controllerOutOfTree(control_t *control, const setpoint_t *setpoint,
                         const sensorData_t *sensors, const state_t *state,
                         const stabilizerStep_t stabilizerStep);

/* ---- the firmware functions the adapter calls -------------------------------------------- */
void controllerPidInit(void); /* controller_pid.h */
void controllerPid(control_t *control, const setpoint_t *setpoint, const sensorData_t *sensors,
                   const state_t *state, const stabilizerStep_t stabilizerStep);
void positionControllerResetAllPID(float xActual, float yActual, float zActual);
void positionControllerResetAllfilters(void); /* position_controller.h */
void positionController(float *thrust, attitude_t *attitude, const setpoint_t *setpoint,
                        const state_t *state);
float powerDistributionGetMaxThrust(void); /* power_distribution.h: N, all motors */
bool supervisorIsArmed(void); /* supervisor.h */

/* param_logic.h: a parameter by its group and name (here posCtlPid.rLimit, pLimit and the
 * adapter's own group nmpc). */
typedef struct paramVarId_s {
    uint16_t id;
    uint16_t index;
} paramVarId_t;
#define PARAM_VARID_IS_VALID(varId) (varId.id != 0xffffu)
paramVarId_t paramGetVarId(const char *group, const char *name);
float paramGetFloat(paramVarId_t varid);
void paramSetFloat(paramVarId_t varid, float valuef);
void paramSetInt(paramVarId_t varid, int valuei);

/* The cycle counter of a stub build (the firmware's is the DWT's, read in the adapter). */
uint32_t cycleCounterRead(void);
/* The NMPC task of a stub build (its handle: this address) and the adapter's task-switch hook
 * (the firmware's tasks.c calls it, task_switch_hooks.h; a stub scheduler here). */
extern const char cfStubNmpcTask;
void nmpcTaskSwitchedOut(const void *task);

/* ---- log.h, param.h: each group a table that a test reads ---------------------------------- */
#define LOG_UINT8 1
#define LOG_UINT16 2
#define LOG_UINT32 3
#define LOG_INT8 4
#define LOG_FLOAT 7
#define PARAM_UINT8 0x08
typedef struct {
    const char *name; /* NULL ends a table */
    int type; /* LOG_* or PARAM_* */
    void *address;
} cf_stub_variable;
#define LOG_GROUP_START(NAME) cf_stub_variable cf_stub_log_##NAME[] = {
#define LOG_ADD(TYPE, NAME, ADDRESS) {#NAME, TYPE, (void *)(ADDRESS)},
#define LOG_GROUP_STOP(NAME) {NULL, 0, NULL}};
#define PARAM_GROUP_START(NAME) cf_stub_variable cf_stub_param_##NAME[] = {
#define PARAM_ADD(TYPE, NAME, ADDRESS) {#NAME, TYPE, (void *)(ADDRESS)},
#define PARAM_GROUP_STOP(NAME) {NULL, 0, NULL}};
extern cf_stub_variable cf_stub_log_nmpc[], cf_stub_param_nmpc[]; /* the adapter's groups */

/* The NMPC task's body: in a stub build nothing runs it but the caller, who calls it where the
 * firmware's task would run (after a stabilizer tick). Returns true if it ran a step. */
bool controllerNmpcWorkerRun(void);

#endif /* CRAZYFLIE_STUBS_H */
