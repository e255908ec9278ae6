/*
 * scenario.h: the closed-loop run the firmware performs. The definition is a C file that
 * attitude_nmpc.target.build.write_scenario_source() generates on the host from the
 * configuration and generator/simulation/scenarios.py, so that the target, the host build of this
 * program and the Python closed loop get the same set points (the double values of the
 * scenario rounded to float) and the same vehicle.
 */
#ifndef FIRMWARE_SCENARIO_H
#define FIRMWARE_SCENARIO_H

#include "plant.h"

typedef struct {
    const char *name;         /* e.g. "paper" */
    int steps;                /* samples to run */
    plant_params plant;       /* the simulated vehicle */
    float initial_state[6];   /* [eta, omega] at t = 0 */
    const float (*eta_d)[3];  /* set point of each step, rad: eta_d[k], k < steps */
} firmware_scenario;

extern const firmware_scenario firmware_scenario_data;

#endif /* FIRMWARE_SCENARIO_H */
