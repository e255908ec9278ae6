/*
 * main.c: the Crazyflie app's adapter timed on the Cortex-M4F (QEMU mps2-an386). The
 * scenario (examples/firmware/scenario.h) is flown at 1 kHz through controllerOutOfTree
 * against the stubs, armed, at hover thrust; after each tick the NMPC task's body
 * (controllerNmpcWorkerRun) runs where the firmware's task would. Both are timed apart:
 *
 *   crazyflie_app <controller> <scenario> <samples> <instructions per timer tick>
 *   tick <mean> <max>   instructions of controllerOutOfTree per stabilizer tick (1 kHz)
 *   task <mean> <max>   instructions of controllerNmpcWorkerRun per controller sample
 *   final_decimal <s0 .. s5>   plant state [eta, omega] at the end
 *   end <exit status>
 *
 * The torque changes only at a sample and is held for its ticks, so the plant (plant.c)
 * advances one sample at a time with it, through the scenario's actuator lag (the
 * configuration's [actuator] table; none without it).
 */
#include <stdint.h>

#include "controller_binding.h"
#include "crazyflie_stubs.h"
#include "firmware_environment.h"
#include "plant.h"
#include "platform.h"
#include "scenario.h"
#include "text_output.h"

#define RAD_TO_DEG 57.29577951308232f
#define MAX_THRUST 0.48f  /* powerDistributionGetMaxThrust(): 4 x THRUST_MAX of the CF2.1+ */
#define HOVER_THRUST 38843.0f /* 0.029 kg * 9.81 m/s^2 of the 0.48 N full scale (65535) */

typedef struct {
    uint64_t total;
    uint32_t max;
    uint32_t count;
} cost;

static void record(cost *c, uint32_t ticks)
{
    c->total += ticks;
    c->max = ticks > c->max ? ticks : c->max;
    ++c->count;
}

static void write_cost(const char *word, const cost *c)
{
    const uint32_t per_tick = platform_instructions_per_tick();
    text_word(word);
    text_uint((uint32_t)(c->total * per_tick / (c->count ? c->count : 1u)));
    text_uint(c->max * per_tick);
    text_line_end();
}

int main(void)
{
    const firmware_scenario *scenario = &firmware_scenario_data;
    const uint32_t period = (uint32_t)((float)RATE_MAIN_LOOP * scenario->plant.sample_time + 0.5f);
    cost tick_cost = {0u, 0u, 0u}, task_cost = {0u, 0u, 0u};
    control_t control = {0};
    setpoint_t setpoint = {0};
    sensorData_t sensors = {0};
    state_t state = {0};
    float s[6];
    float applied[3] = {0.0f, 0.0f, 0.0f}; /* the motors' lagged torque, N m */
    uint32_t tick = 1u; /* the stabilizer starts counting at 1 */

    platform_init();
    for (int i = 0; i < 6; ++i) {
        s[i] = scenario->initial_state[i];
    }
    text_word("crazyflie_app");
    text_word(NMPC_NAME);
    text_word(scenario->name);
    text_int(scenario->steps);
    text_uint(platform_instructions_per_tick());
    text_line_end();

    environmentSetArmed(true);
    environmentSetMaxThrust(MAX_THRUST);
    controllerOutOfTreeInit();
    setpoint.mode.roll = setpoint.mode.pitch = setpoint.mode.yaw = modeAbs;
    setpoint.thrust = HOVER_THRUST;
    for (int k = 0; k < scenario->steps; ++k) {
        setpoint.attitude.roll = scenario->eta_d[k][0] * RAD_TO_DEG;
        setpoint.attitude.pitch = -scenario->eta_d[k][1] * RAD_TO_DEG; /* legacy pitch */
        setpoint.attitude.yaw = scenario->eta_d[k][2] * RAD_TO_DEG;
        state.attitude.roll = s[0] * RAD_TO_DEG;
        state.attitude.pitch = -s[1] * RAD_TO_DEG;
        state.attitude.yaw = s[2] * RAD_TO_DEG;
        sensors.gyro.x = s[3] * RAD_TO_DEG;
        sensors.gyro.y = s[4] * RAD_TO_DEG;
        sensors.gyro.z = s[5] * RAD_TO_DEG;
        for (uint32_t i = 0u; i < period; ++i, ++tick) {
            uint32_t start = platform_ticks();
            controllerOutOfTree(&control, &setpoint, &sensors, &state, tick);
            record(&tick_cost, platform_ticks_elapsed(start, platform_ticks()));
            start = platform_ticks();
            if (controllerNmpcWorkerRun()) {
                record(&task_cost, platform_ticks_elapsed(start, platform_ticks()));
            }
        }
        const float u[3] = {control.torqueX, control.torqueY, control.torqueZ};
        plant_advance_lagged(&scenario->plant, s, applied, u);
    }
    write_cost("tick", &tick_cost);
    write_cost("task", &task_cost);
    text_word("final_decimal");
    for (int i = 0; i < 6; ++i) {
        text_float_decimal(s[i]);
    }
    text_line_end();
    text_word("end");
    text_int(0);
    text_line_end();
    return 0;
}
