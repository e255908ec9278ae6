"""Cortex-M4F instruction counts of the float QCQP solve (n = 15, m = 20, p = 6) under
QEMU (mps2-an386, -icount shift=0: QEMU counts instructions, not cycles), on the problems
of bench_qcqp.py: cold, warm from the previous closed-loop step, and the plain QP.

    python tests/c/runtime/bench_qcqp_m4.py [--problems 60] [--optimization -O2]

Needs arm-none-eabi-gcc with newlib and qemu-system-arm; uses the board files of
examples/firmware/mps2_an386 (startup, semihosting, SysTick).
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[2]
sys.path.insert(0, str(HERE.parents[1]))  # tests/: the helpers package

from helpers import qp_problems  # noqa: E402

CONFIG = """#define NMPC_RT_PREFIX m4_bench_
#define NMPC_RT_SINGLE_PRECISION 1
#define NMPC_RT_QP_NMAX 15
#define NMPC_RT_QP_MMAX 20
"""
CPU = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"]


def c_array(name: str, values: np.ndarray) -> str:
    body = ",".join(f"{v:.9e}f" for v in np.ravel(values))
    return f"const float {name}[] = {{{body}}};\n"


def write_problems(path: Path, count: int) -> None:
    rng = np.random.default_rng(2024)
    fields = {name: [] for name in ("H", "g", "A", "lbA", "ubA", "Lq", "cq", "g_prev",
                                    "lbA_prev", "ubA_prev", "cq_prev")}
    for _ in range(count):
        state = rng.bit_generator.state
        problem, Lq, cq, _ = qp_problems.attitude_qcqp(rng)
        previous_rng = np.random.default_rng()
        previous_rng.bit_generator.state = state
        near, _, cq_near, _ = qp_problems.attitude_qcqp(
            previous_rng, x0_shift=0.01 * rng.standard_normal(6))
        for name, value in (("H", problem.H), ("g", problem.g), ("A", problem.A),
                            ("lbA", problem.lbA), ("ubA", problem.ubA), ("Lq", Lq),
                            ("cq", cq), ("g_prev", near.g), ("lbA_prev", near.lbA),
                            ("ubA_prev", near.ubA), ("cq_prev", cq_near)):
            fields[name].append(value)
    text = f"const int problem_count = {count};\n"
    text += "".join(c_array("data_" + name, np.array(v)) for name, v in fields.items())
    path.write_text(text)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=int, default=60)
    parser.add_argument("--optimization", choices=("-O2", "-O3", "-Os"), default="-O2")
    args = parser.parse_args()
    board = REPO / "examples" / "firmware" / "mps2_an386"
    runtime = REPO / "c_runtime" / "qp"
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        (out / "nmpc_rt_config.h").write_text(CONFIG)
        write_problems(out / "problems.c", min(args.problems, 100))
        elf = out / "bench.elf"
        sources = [HERE / "qcqp_m4_bench.c", out / "problems.c", *sorted(runtime.glob("*.c")),
                   board / "startup.c", board / "semihosting.c", board / "platform_mps2.c"]
        subprocess.run(["arm-none-eabi-gcc", *CPU, args.optimization, "-std=c99",
                        "-ffunction-sections", "-fdata-sections", "-I", str(out), "-I",
                        str(runtime), "-I", str(board.parent), "-I", str(board),
                        *map(str, sources), "--specs=nano.specs", "-Wl,--gc-sections",
                        "-nostartfiles", f"-T{board / 'mps2_an386.ld'}", "-lm", "-o",
                        str(elf)], check=True)
        run = subprocess.run(["qemu-system-arm", "-M", "mps2-an386", "-icount", "shift=0",
                              "-nographic", "-monitor", "none", "-semihosting-config",
                              "enable=on,target=native", "-kernel", str(elf)],
                             capture_output=True, text=True, timeout=600, check=True)
    print(f"Cortex-M4F (QEMU instructions, not cycles), float, {args.optimization}, "
          f"{min(args.problems, 100)} problems, tolerance 1e-3:")
    print((run.stdout + run.stderr).strip())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
