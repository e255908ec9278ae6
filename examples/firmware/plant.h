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
} plant_params;

/* Advances s by one sample with the torque u (N m) held. */
void plant_advance(const plant_params *params, float s[6], const float u[3]);

/* The controller's input x = [eta, W^-1(eta) omega] (docs/method.md §6 item 11), from the
   state s. */
void plant_measure(const float s[6], float x[6]);

#endif /* FIRMWARE_PLANT_H */
