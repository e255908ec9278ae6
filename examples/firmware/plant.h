/*
 * plant.h: the simulated vehicle of the firmware's closed loop, in single precision: the
 * rigid body (1)-(2) with state s = [phi, theta, psi, omega_x, omega_y, omega_z] (rad,
 * rad/s), the torque held over each sample, fixed-step RK4 substeps. It mirrors
 * generator/simulation/plant.py (the host's reference plant, in double) and, like it, is
 * written apart from the controller's eta_dot-form model, so that a mistake cannot hide in
 * both.
 */
#ifndef FIRMWARE_PLANT_H
#define FIRMWARE_PLANT_H

typedef struct {
    float inertia[3]; /* diagonal of J, kg m^2 */
    float sample_time; /* s */
    int substeps;      /* RK4 steps per sample */
    float lag;         /* s, the actuators' first-order lag (0: none, the torque held) */
} plant_params;

/* Advances s by one sample with the torque u (N m) held. */
void plant_advance(const plant_params *params, float s[6], const float u[3]);

/* Advances s by one sample with the command u through the actuators' lag (params->lag > 0):
   the applied torque moves from *applied towards u as u + (applied - u) exp(-t / lag), which
   the RK4 stages evaluate at their own times (generator/simulation/plant.py's
   integrate_sample); applied is updated to its value at the end of the sample. Without a lag
   it is plant_advance with u, and applied becomes u. */
void plant_advance_lagged(const plant_params *params, float s[6], float applied[3],
                          const float u[3]);

/* The controller's input x = [eta, W^-1(eta) omega] (docs/method.md §6 item 11), from the
   state s. */
void plant_measure(const float s[6], float x[6]);

#endif /* FIRMWARE_PLANT_H */
