/*
 * Cortex-M4F instruction counts of the QCQP solve (float), run by bench_qcqp_m4.py under
 * qemu-system-arm -M mps2-an386 -icount shift=0 with the board files of examples/firmware:
 * SysTick around each solve, 1 tick = platform_instructions_per_tick() instructions.
 * problems.c (written by the driver) holds the problems: each one cold, then warm from the
 * solution of its previous closed-loop step, then the plain QP cold.
 */
#include <stdint.h>

#include "platform.h"
#include "qcqp.h"

extern const int problem_count;
extern const float data_H[], data_g[], data_A[], data_lbA[], data_ubA[], data_Lq[], data_cq[];
extern const float data_g_prev[], data_lbA_prev[], data_ubA_prev[], data_cq_prev[];

#define MAX_PROBLEMS 100
static NMPC_RT(qcqp_workspace) ws;
static NMPC_RT(qcqp_result) result, previous;
static float lb[15], ub[15];
static uint32_t counts[3][MAX_PROBLEMS];

static void put_uint(const char *label, uint32_t value)
{
    char text[64], digits[12];
    int i = 0, k = 0;
    while (*label != 0 && i < 40) {
        text[i++] = *label++;
    }
    do {
        digits[k++] = (char)('0' + value % 10u);
        value /= 10u;
    } while (value != 0u);
    while (k > 0) {
        text[i++] = digits[--k];
    }
    text[i++] = '\n';
    text[i] = 0;
    platform_write(text);
}

static uint32_t instructions(uint32_t start, uint32_t end)
{
    return platform_ticks_elapsed(start, end) * platform_instructions_per_tick();
}

int main(void)
{
    static const char *const names[3] = {"qcqp cold", "qcqp warm", "qp cold"};
    const NMPC_RT(qcqp_limits) limits = {NMPC_RT_QP_INF, 200, 30, NMPC_RT_QCQP_UNLIMITED_WORK,
                                         1e-3f};
    int k, i, l;
    platform_init();
    for (i = 0; i < 15; ++i) {
        lb[i] = -1.0f;
        ub[i] = 1.0f;
    }
    for (k = 0; k < problem_count && k < MAX_PROBLEMS; ++k) {
        NMPC_RT(qp_problem) qp = {15, 20, 0, 0, 0, 0, 0, lb, ub};
        NMPC_RT(qp_problem) qp_prev;
        NMPC_RT(qcqp_ellipsoid) e = {6, 0, 0, 1.0f};
        NMPC_RT(qcqp_ellipsoid) e_prev;
        uint32_t t0;
        qp.H = data_H + 225 * k;
        qp.g = data_g + 15 * k;
        qp.A = data_A + 300 * k;
        qp.lbA = data_lbA + 20 * k;
        qp.ubA = data_ubA + 20 * k;
        e.Lq = data_Lq + 90 * k;
        e.cq = data_cq + 6 * k;
        qp_prev = qp;
        qp_prev.g = data_g_prev + 15 * k;
        qp_prev.lbA = data_lbA_prev + 20 * k;
        qp_prev.ubA = data_ubA_prev + 20 * k;
        e_prev = e;
        e_prev.cq = data_cq_prev + 6 * k;
        t0 = platform_ticks();
        NMPC_RT(qcqp_solve)(&ws, &qp, &e, 0, 0.0f, &limits, 0, &result);
        counts[0][k] = instructions(t0, platform_ticks());
        NMPC_RT(qcqp_solve)(&ws, &qp_prev, &e_prev, 0, 0.0f, &limits, 0, &previous);
        t0 = platform_ticks();
        NMPC_RT(qcqp_solve)(&ws, &qp, &e, &previous.qp.active, previous.lam, &limits, 0,
                            &result);
        counts[1][k] = instructions(t0, platform_ticks());
        t0 = platform_ticks();
        NMPC_RT(qp_solve)(&ws.qp, &qp, 0, 200, &result.qp);
        counts[2][k] = instructions(t0, platform_ticks());
    }
    for (l = 0; l < 3; ++l) { /* insertion sort, then median and max */
        uint32_t *x = counts[l];
        for (i = 1; i < k; ++i) {
            const uint32_t v = x[i];
            int j = i - 1;
            while (j >= 0 && x[j] > v) {
                x[j + 1] = x[j];
                --j;
            }
            x[j + 1] = v;
        }
        platform_write(names[l]);
        put_uint(": median ", x[k / 2]);
        platform_write(names[l]);
        put_uint(": max ", x[k - 1]);
    }
    put_uint("instructions per tick ", platform_instructions_per_tick());
    return 0;
}
