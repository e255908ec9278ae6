"""Host timing of the C QCQP solve on problems shaped like the paper's subproblem (n = 15,
m = 20), cold (lam = 0, no warm start) and warm (the active set and lam of a neighbouring
problem, as in a closed loop). Prints medians and percentiles in microseconds.

    python tests/c/runtime/bench_qcqp.py [--problems 200] [--repeats 200] [--precision double]
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # tests/: the helpers package

from helpers import qp_problems  # noqa: E402
from helpers.qp_runtime import build_runtime  # noqa: E402

TIMING_CDEF = """
int {prefix}time_qcqp(void *ws, const qp_problem *qp, const qcqp_ellipsoid *ellipsoid,
                      const qp_working_set *warm, {real} lam_start, int max_iterations,
                      int max_multiplier_steps, {real} tolerance, qcqp_result *result,
                      int repeats, double *durations);
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--precision", choices=("double", "float"), default="double")
    args = parser.parse_args()
    tolerance = 1e-6 if args.precision == "double" else 1e-3
    with tempfile.TemporaryDirectory() as tmp:
        rt = build_runtime(Path(tmp), args.precision, nmax=15, mmax=20,
                           extra_sources=(Path(__file__).with_name("qcqp_timing.c"),),
                           extra_cdef=TIMING_CDEF)
        timer = getattr(rt.lib, rt.prefix + "time_qcqp")
        rng = np.random.default_rng(2024)
        medians = {"cold": [], "warm": []}
        minima = {"cold": [], "warm": []}
        steps = {"cold": [], "warm": []}
        durations = rt.ffi.new("double[]", args.repeats)
        for _ in range(args.problems):
            state = rng.bit_generator.state
            problem, Lq, cq, r2 = qp_problems.attitude_qcqp(rng)
            # the previous step of a closed loop: the same draw with the initial state 1 % of
            # its bounds away
            rng_previous = np.random.default_rng()
            rng_previous.bit_generator.state = state
            near, Lq_n, cq_n, r2_n = qp_problems.attitude_qcqp(
                rng_previous, x0_shift=0.01 * rng.standard_normal(6))
            previous = rt.solve_qcqp(near, Lq_n, cq_n, r2_n, tolerance=tolerance)
            for mode in ("cold", "warm"):
                keep: list = []
                qp = rt._problem(problem, keep)
                ellipsoid = rt.ffi.new("qcqp_ellipsoid *")
                ellipsoid.p = 6
                ellipsoid.Lq = rt._array(Lq, keep)
                ellipsoid.cq = rt._array(cq, keep)
                ellipsoid.r2 = r2
                result = rt.ffi.new("qcqp_result *")
                warm = rt._working_set(previous.qp.active) if mode == "warm" else rt.ffi.NULL
                lam_start = previous.lam if mode == "warm" else 0.0
                timer(rt.workspace, qp, ellipsoid, warm, lam_start, 200, 20, tolerance, result,
                      args.repeats, durations)
                times = np.frombuffer(rt.ffi.buffer(durations), dtype=np.float64) * 1e6
                medians[mode].append(float(np.median(times)))
                minima[mode].append(float(np.min(times)))
                steps[mode].append(result.multiplier_steps)
        print(f"QCQP solve, n = 15, m = 20, p = 6, {args.precision}, tolerance {tolerance:g}, "
              f"{args.problems} problems x {args.repeats} repeats, in us over the problems of "
              "the per-problem median (and minimum, less disturbed by other load)")
        for mode in ("cold", "warm"):
            m, lo = np.array(medians[mode]), np.array(minima[mode])
            print(f"  {mode}: median {np.median(m):.2f} ({np.median(lo):.2f})  "
                  f"p90 {np.percentile(m, 90):.2f} ({np.percentile(lo, 90):.2f})  "
                  f"max {m.max():.2f} ({lo.max():.2f})  "
                  f"lam steps mean {np.mean(steps[mode]):.2f}, max {max(steps[mode])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
