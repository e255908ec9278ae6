/*
 * main.c: the closed loop on the target. A generated float controller drives the simulated
 * vehicle (plant.c) through the scenario (scenario.h); every step is <name>_prepare then
 * <name>_feedback (what <name>_step does), the time of each half and the stack of the pair
 * are measured, and the run is reported line by line on the console:
 *
 *   firmware <controller> <scenario> <steps> <instructions per tick>
 *   calibration <instructions> <ticks>        a loop of known length, timed like a step
 *   t <k> <status> <ticks> <qp_iterations> <u0 u1 u2> <x0 .. x5> <prepare ticks>
 *     <qp_solves> <multiplier_steps> <work>   (FIRMWARE_TRACE only; ticks of both halves;
 *                                             the counts are those of <name>_info)
 *   status <code> <count>                     one line per status code that occurred
 *   ticks <total> <max> <argmax>              SysTick ticks inside the step (both halves)
 *   phases <prepare max> <feedback max>       the slowest of each half, in ticks
 *   instructions <mean> <max>                 ticks times instructions per tick
 *   stack <max bytes>                         deepest stack used by <name>_step (painting)
 *   final <s0 .. s5>                          plant state [eta, omega] after the last step
 *   final_decimal <s0 .. s5>
 *   checksum <0x........>                     FNV-1a of the torques' bits (u above)
 *   end <exit status>
 *
 * Floats are IEEE-754 bits in 8 hex digits; u is the torque step k returned, x the
 * controller's input at step k. attitude_nmpc.target.build parses this text.
 */
#include <math.h>
#include <stdint.h>

#include "controller_binding.h"
#include "plant.h"
#include "platform.h"
#include "scenario.h"
#include "text_output.h"

#ifndef FIRMWARE_TRACE
#define FIRMWARE_TRACE 1
#endif
#ifndef FIRMWARE_REQUIRE_FLOAT
#define FIRMWARE_REQUIRE_FLOAT 1
#endif

/* On the target the controller must be single precision (generate --precision float): a
 * double one would run on the soft-float library. The host build also takes a double
 * controller, the yardstick of the float controller's precision (tests/system/test_target.py). */
#if FIRMWARE_REQUIRE_FLOAT
typedef char controller_real_is_float[(sizeof(NMPC(real)) == sizeof(float)) ? 1 : -1];
#endif

#define CALIBRATION_ITERATIONS 50000u /* 100 000 instructions: 2500 ticks on the target */
#define STATUS_MIN (-16)
#define STATUS_MAX 15

enum exit_status {
    EXIT_OK = 0,
    EXIT_INIT_FAILED = 2,
    EXIT_BAD_INPUT_STATUS = 3, /* a step returned a negative status */
    EXIT_STATE_NOT_FINITE = 4
};

static NMPC(workspace) workspace; /* the controller's memory (caller-owned) */

/* FNV-1a (32 bit) over the bytes of a word, least significant first. */
static uint32_t fnv1a_word(uint32_t hash, uint32_t word)
{
    for (int byte = 0; byte < 4; ++byte) {
        hash ^= (word >> (8 * byte)) & 0xFFu;
        hash *= 16777619u;
    }
    return hash;
}

static int all_finite(const float *values, int count)
{
    for (int i = 0; i < count; ++i) {
        if (!isfinite(values[i])) {
            return 0;
        }
    }
    return 1;
}

static void write_floats(const char *word, const float *values, int count, int bits)
{
    text_word(word);
    for (int i = 0; i < count; ++i) {
        if (bits) {
            text_float_bits(values[i]);
        } else {
            text_float_decimal(values[i]);
        }
    }
    text_line_end();
}

int main(void)
{
    const firmware_scenario *scenario = &firmware_scenario_data;
    uint32_t status_counts[STATUS_MAX - STATUS_MIN + 1] = {0};
    uint32_t total_ticks = 0u, max_ticks = 0u, max_ticks_step = 0u, max_stack = 0u;
    uint32_t max_prepare_ticks = 0u, max_feedback_ticks = 0u;
    uint32_t checksum = 2166136261u; /* FNV-1a offset basis */
    int exit_status = EXIT_OK;
    float s[6];
    float u_in_flight[3] = {0.0f, 0.0f, 0.0f}; /* the torque acting, with a delay */
    float u_applied[3] = {0.0f, 0.0f, 0.0f}; /* the actuators' torque, with a lag */

    platform_init();
    for (int i = 0; i < 6; ++i) {
        s[i] = scenario->initial_state[i];
    }
    text_word("firmware");
    text_word(NMPC_NAME);
    text_word(scenario->name);
    text_int(scenario->steps);
    text_uint(platform_instructions_per_tick());
    text_line_end();
    text_word("calibration");
    text_uint(2u * CALIBRATION_ITERATIONS);
    text_uint(platform_calibration_ticks(CALIBRATION_ITERATIONS));
    text_line_end();

    if (NMPC(init)(&workspace) != 0) {
        text_word("error init");
        text_line_end();
        return EXIT_INIT_FAILED;
    }

    int step = 0;
    for (; step < scenario->steps; ++step) {
        float x[6], u[3];
        NMPC(real) x_c[6], eta_d_c[3], u_c[3]; /* the controller's real type */
        NMPC(info) info;
        plant_measure(s, x);
        for (int i = 0; i < 6; ++i) {
            x_c[i] = (NMPC(real))x[i];
        }
        for (int i = 0; i < 3; ++i) {
            eta_d_c[i] = (NMPC(real))scenario->eta_d[step][i];
        }

        platform_stack_paint();
        /* <name>_step is prepare + feedback: a firmware may run them in different ticks. */
        const uint32_t start = platform_ticks();
        (void)NMPC(prepare)(&workspace);
        const uint32_t middle = platform_ticks();
        const int status = NMPC(feedback)(&workspace, x_c, eta_d_c, u_c, &info);
        const uint32_t prepare_ticks = platform_ticks_elapsed(start, middle);
        const uint32_t feedback_ticks = platform_ticks_elapsed(middle, platform_ticks());
        const uint32_t ticks = prepare_ticks + feedback_ticks;
        const uint32_t stack = platform_stack_depth();
        for (int i = 0; i < 3; ++i) {
            u[i] = (float)u_c[i];
        }

        total_ticks += ticks;
        if (ticks > max_ticks) {
            max_ticks = ticks;
            max_ticks_step = (uint32_t)step;
        }
        if (prepare_ticks > max_prepare_ticks) {
            max_prepare_ticks = prepare_ticks;
        }
        if (feedback_ticks > max_feedback_ticks) {
            max_feedback_ticks = feedback_ticks;
        }
        if (stack > max_stack) {
            max_stack = stack;
        }
        if (status >= STATUS_MIN && status <= STATUS_MAX) {
            ++status_counts[status - STATUS_MIN];
        }
        if (status < 0) {
            exit_status = EXIT_BAD_INPUT_STATUS;
        }
        for (int i = 0; i < 3; ++i) {
            checksum = fnv1a_word(checksum, float_bits(u[i]));
        }
#if FIRMWARE_TRACE
        text_word("t");
        text_int(step);
        text_int(status);
        text_uint(ticks);
        text_int(info.qp_iterations);
        for (int i = 0; i < 3; ++i) {
            text_float_bits(u[i]);
        }
        for (int i = 0; i < 6; ++i) {
            text_float_bits(x[i]);
        }
        text_uint(prepare_ticks);
        text_int(info.qp_solves);
        text_int(info.multiplier_steps);
        text_int(info.work);
        text_line_end();
#endif
        /* A controller generated with input_delay_steps = 1 plans for a torque that acts one
         * sample after its measurement (zero during the first): so does its plant. Without
         * the delay, u acts from step k on. */
        if (NMPC_MACRO(INPUT_DELAY_STEPS) == 1) {
            plant_advance_lagged(&scenario->plant, s, u_applied, u_in_flight);
            for (int i = 0; i < 3; ++i) {
                u_in_flight[i] = u[i];
            }
        } else {
            plant_advance_lagged(&scenario->plant, s, u_applied, u);
        }
        if (!all_finite(s, 6)) {
            text_word("error state_not_finite");
            text_int(step);
            text_line_end();
            exit_status = EXIT_STATE_NOT_FINITE;
            ++step;
            break;
        }
    }

    for (int code = STATUS_MIN; code <= STATUS_MAX; ++code) {
        if (status_counts[code - STATUS_MIN] != 0u) {
            text_word("status");
            text_int(code);
            text_uint(status_counts[code - STATUS_MIN]);
            text_line_end();
        }
    }
    text_word("ticks");
    text_uint(total_ticks);
    text_uint(max_ticks);
    text_uint(max_ticks_step);
    text_line_end();
    text_word("phases");
    text_uint(max_prepare_ticks);
    text_uint(max_feedback_ticks);
    text_line_end();

    /* mean = total * per_tick / steps, in 32 bits: quotient and remainder apart. */
    const uint32_t per_tick = platform_instructions_per_tick();
    const uint32_t steps_run = (uint32_t)(step > 0 ? step : 1);
    const uint32_t mean = (total_ticks / steps_run) * per_tick +
                          ((total_ticks % steps_run) * per_tick + steps_run / 2u) / steps_run;
    text_word("instructions");
    text_uint(mean);
    text_uint(max_ticks * per_tick);
    text_line_end();

    text_word("stack");
    text_uint(max_stack);
    text_line_end();
    write_floats("final", s, 6, 1);
    write_floats("final_decimal", s, 6, 0);
    text_word("checksum");
    text_hex(checksum);
    text_line_end();
    text_word("end");
    text_int(exit_status);
    text_line_end();
    return exit_status;
}
