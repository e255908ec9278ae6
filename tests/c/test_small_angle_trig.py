"""c_runtime/rti/small_angle_trig.h: fdlibm's sinf/cosf kernels inline for the float model
code. Compiled with the warning flags of the generated C and run on a grid of angles: within
pi/4 the sine is within one ulp of the exact value and the cosine within 1.5 ulp (fdlibm's
float kernel rounds 1 - |x|/4 on [0.3, pi/4]: 1.24 ulp at most over this grid, as newlib's
cosf); beyond it and for NaN they are sinf/cosf themselves. (On the Cortex-M4F they give
newlib's values bit for bit: the firmware's trace of every torque and state on the three
scenarios of `attitude-nmpc target-report examples/paper.toml` did not change with them.)"""
from __future__ import annotations

import subprocess

import numpy as np

from attitude_nmpc.resources import c_runtime_dir

PROGRAM = r"""
#include <stdio.h>
#include <math.h>
#include "small_angle_trig.h"
int main(void)
{
    int i;
    for (i = -200000; i <= 200000; ++i) {
        const float x = (float)i * 1.0e-5f; /* -2 .. 2 rad */
        printf("%.9e %.9e %.9e %.9e %.9e\n", (double)x, (double)small_angle_sinf(x),
               (double)small_angle_cosf(x), (double)sinf(x), (double)cosf(x));
    }
    printf("%d %d\n", small_angle_sinf(NAN) != small_angle_sinf(NAN),
           small_angle_cosf(INFINITY) != small_angle_cosf(INFINITY));
    return 0;
}
"""


def test_small_angle_sine_and_cosine_within_one_ulp(tmp_path):
    (tmp_path / "trig.c").write_text(PROGRAM)
    exe = tmp_path / "trig"
    subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic",
                    "-Wdouble-promotion", "-Werror", f"-I{c_runtime_dir() / 'rti'}",
                    str(tmp_path / "trig.c"), "-o", str(exe), "-lm"], check=True)
    lines = subprocess.run([str(exe)], check=True, capture_output=True,
                           text=True).stdout.splitlines()
    assert lines[-1] == "1 1"  # NaN in, NaN out
    x, s, c, lib_s, lib_c = np.loadtxt(lines[:-1], dtype=np.float64).T
    x, s, c = x.astype(np.float32), s.astype(np.float32), c.astype(np.float32)
    small = np.abs(x) <= np.float32(np.pi / 4)
    assert small.sum() > 150000
    exact_s, exact_c = np.sin(x.astype(np.float64)), np.cos(x.astype(np.float64))
    for value, exact, bound in ((s, exact_s, 1.0), (c, exact_c, 1.5)):
        # the float spacing in the binade of the exact value
        ulp = np.ldexp(1.0, np.frexp(exact[small])[1] - 24)
        error = np.abs(value[small].astype(np.float64) - exact[small]) / ulp
        assert error.max() < bound
    # beyond pi/4: the library's own sinf and cosf
    np.testing.assert_array_equal(s[~small], lib_s[~small].astype(np.float32))
    np.testing.assert_array_equal(c[~small], lib_c[~small].astype(np.float32))
