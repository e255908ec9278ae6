/*
 * vehicle_checks.h: compile-time checks that the generated controller was made for the
 * vehicle the firmware is built for (included by controller_nmpc.c after the firmware's or the
 * stubs' headers and the controller's).
 *
 * The firmware's vehicle constants (platform_defaults_cf2.h: ARM_LENGTH, THRUST_MAX, CF_MASS,
 * THRUST2TORQUE, chosen by its Kconfig: CONFIG_CRAZYFLIE_21_PLUS, ..._THRUST_UPGRADE_KIT)
 * against the controller's torque box U_MAX and inertia. The controller does not carry the
 * motor figures it was derived from; the checks use the derivation that examples/crazyflie.toml
 * and crazyflie_thrust_upgrade.toml document:
 *
 *   a = ARM_LENGTH / sqrt 2 (each motor's lever about roll and pitch), k = THRUST2TORQUE,
 *   T_h = CF_MASS g / 4 (hover thrust per motor), h = min(T_h, THRUST_MAX - T_h) (headroom),
 *   per-motor shares U_X / (4 a) + U_Y / (4 a) + U_Z / (4 k) = (1 - reserve) h,
 *   reserve = 20 % kept for the collective thrust; J = the Lee controller's inertia.
 *
 * So the box must fit the firmware's motors (its shares within (1 - reserve) h, the reserve
 * being what a rounding may take: 2 %), and use them (at least 90 % of that): a thrust-upgrade
 * firmware (THRUST_MAX 0.18 N, CF_MASS 32.5 g) built with crazyflie.toml fails the second, a
 * Crazyflie 2.1+ firmware with crazyflie_thrust_upgrade.toml the first.
 *
 * When the generator emits the configuration's [motors] table, its figures replace the
 * documented ones here: VEHICLE_RESERVE from it, and each firmware constant checked equal to
 * the table's (ARM_LENGTH, THRUST_MAX, CF_MASS, THRUST2TORQUE), the box checks unchanged.
 */
#ifndef CRAZYFLIE_APP_VEHICLE_CHECKS_H
#define CRAZYFLIE_APP_VEHICLE_CHECKS_H

/* The figures of the configurations' derivation (see above). */
#define VEHICLE_RESERVE 0.2f /* of the headroom, for the collective thrust */
#define VEHICLE_GRAVITY 9.81f /* m/s^2 */
/* The Lee controller's J (controller_lee.c; the firmware states no other), kg m^2. */
#define VEHICLE_INERTIA_X 16.571710e-6f
#define VEHICLE_INERTIA_Y 16.655602e-6f
#define VEHICLE_INERTIA_Z 29.261652e-6f

#define VEHICLE_HOVER_THRUST (CF_MASS * VEHICLE_GRAVITY / 4.0f) /* N per motor */
#define VEHICLE_HEADROOM                                                                       \
    (VEHICLE_HOVER_THRUST < THRUST_MAX - VEHICLE_HOVER_THRUST ? VEHICLE_HOVER_THRUST          \
                                                              : THRUST_MAX - VEHICLE_HOVER_THRUST)
#define VEHICLE_LEVER (0.707106781f * ARM_LENGTH) /* as power_distribution_quadrotor.c */
/* The box's per-motor thrust share when all three torques saturate at once, N. */
#define VEHICLE_BOX_SHARE                                                                      \
    ((NMPC_MACRO(U_MAX_X) + NMPC_MACRO(U_MAX_Y)) / (4.0f * VEHICLE_LEVER) +                   \
     NMPC_MACRO(U_MAX_Z) / (4.0f * THRUST2TORQUE))
#define VEHICLE_BOX_BUDGET ((1.0f - VEHICLE_RESERVE) * VEHICLE_HEADROOM)
#define VEHICLE_RELATIVE_ERROR(value, reference) (((value) - (reference)) / (reference))
#define VEHICLE_WITHIN(value, reference, tolerance)                                            \
    (VEHICLE_RELATIVE_ERROR(value, reference) < (tolerance) &&                                 \
     VEHICLE_RELATIVE_ERROR(value, reference) > -(tolerance))

/* Floating constant expressions are a GNU extension in a static assertion (C11 wants integer
 * ones); GCC evaluates them exactly as the compiler would at run time. */
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpedantic"
_Static_assert(VEHICLE_BOX_SHARE <= 1.02f * VEHICLE_BOX_BUDGET,
               "the controller's torque box (U_MAX) does not fit this firmware's motors "
               "(THRUST_MAX, CF_MASS, ARM_LENGTH, THRUST2TORQUE): generate it from the "
               "configuration of this vehicle (examples/crazyflie_thrust_upgrade.toml?)");
_Static_assert(VEHICLE_BOX_SHARE >= 0.9f * VEHICLE_BOX_BUDGET,
               "the controller's torque box (U_MAX) uses under 90 % of this firmware's motors "
               "(THRUST_MAX, CF_MASS, ARM_LENGTH, THRUST2TORQUE): generate it from the "
               "configuration of this vehicle");
_Static_assert(VEHICLE_WITHIN(NMPC_MACRO(INERTIA_X), VEHICLE_INERTIA_X, 0.01f) &&
                   VEHICLE_WITHIN(NMPC_MACRO(INERTIA_Y), VEHICLE_INERTIA_Y, 0.01f) &&
                   VEHICLE_WITHIN(NMPC_MACRO(INERTIA_Z), VEHICLE_INERTIA_Z, 0.01f),
               "the controller's inertia is not the firmware's (controller_lee.c's J)");
#pragma GCC diagnostic pop

#endif /* CRAZYFLIE_APP_VEHICLE_CHECKS_H */
