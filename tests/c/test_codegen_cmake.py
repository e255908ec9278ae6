"""The generated CMakeLists.txt in a user's project: add_subdirectory + target_link_libraries,
two controllers with different names (and precisions) in one program, with the same results
as each linked alone."""
import shutil
import subprocess

import pytest

from attitude_nmpc.codegen import rti as codegen_rti
from attitude_nmpc.config import load_config

from helpers.crazyflie import without_lag
from helpers.paths import PAPER_TOML

pytestmark = [pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake is not installed"),
              pytest.mark.slow]  # builds and runs generated C

# Each controller closes a crude loop on its own: the Euler-angle double integrator with
# eta_ddot = u / J, integrated by explicit Euler. The numbers only need to be deterministic
# and to exercise the controller (QPs, fallbacks), not to be a good plant.
MAIN_C = r"""
#include <stdio.h>
#ifdef RUN_PAPER
#include "paper_quad.h"
static paper_quad_workspace paper_ws;
#endif
#ifdef RUN_CRAZYFLIE
#include "crazyflie.h"
static crazyflie_workspace crazyflie_ws;
#endif

#define STEPS 120

#define LOOP(NAME, PREFIX, WS, REAL)                                                        \
    static REAL NAME##_x[6];                                                                \
    static void NAME##_loop(int k)                                                          \
    {                                                                                       \
        static const REAL inertia[3] = PREFIX##_INERTIA;                                    \
        REAL eta_d[3], u[3];                                                                \
        NAME##_info info;                                                                   \
        int i, status;                                                                      \
        eta_d[0] = (REAL)(k < 60 ? 0.02 : -0.01);                                           \
        eta_d[1] = (REAL)(k < 30 ? 0.0 : 0.01);                                             \
        eta_d[2] = (REAL)0.02;                                                              \
        status = NAME##_step(&WS, NAME##_x, eta_d, u, &info);                               \
        printf(#NAME " %d %d %d %.17g %.17g %.17g\n", k, status, info.qp_solves,            \
               (double)u[0], (double)u[1], (double)u[2]);                                   \
        for (i = 0; i < 3; ++i) {                                                           \
            NAME##_x[i] += PREFIX##_SAMPLE_TIME * NAME##_x[3 + i];                          \
            NAME##_x[3 + i] += PREFIX##_SAMPLE_TIME * u[i] / inertia[i];                    \
        }                                                                                   \
    }

#ifdef RUN_PAPER
LOOP(paper_quad, PAPER_QUAD, paper_ws, paper_quad_real)
#endif
#ifdef RUN_CRAZYFLIE
LOOP(crazyflie, CRAZYFLIE, crazyflie_ws, crazyflie_real)
#endif

int main(void)
{
    int k;
#ifdef RUN_PAPER
    paper_quad_init(&paper_ws);
#endif
#ifdef RUN_CRAZYFLIE
    crazyflie_init(&crazyflie_ws);
#endif
    for (k = 0; k < STEPS; ++k) { /* interleaved: the workspaces must not interfere */
#ifdef RUN_PAPER
        paper_quad_loop(k);
#endif
#ifdef RUN_CRAZYFLIE
        crazyflie_loop(k);
#endif
    }
    return 0;
}
"""

CMAKE = """
cmake_minimum_required(VERSION 3.13)
project(firmware_like C)
add_subdirectory({paper} paper_quad)
add_subdirectory({crazyflie} crazyflie)
add_executable(both main.c)
target_compile_definitions(both PRIVATE RUN_PAPER RUN_CRAZYFLIE)
target_link_libraries(both PRIVATE paper_quad crazyflie)
add_executable(paper_alone main.c)
target_compile_definitions(paper_alone PRIVATE RUN_PAPER)
target_link_libraries(paper_alone PRIVATE paper_quad)
add_executable(crazyflie_alone main.c)
target_compile_definitions(crazyflie_alone PRIVATE RUN_CRAZYFLIE)
target_link_libraries(crazyflie_alone PRIVATE crazyflie)
set_target_properties(both paper_alone crazyflie_alone PROPERTIES C_STANDARD 99)
"""

STRICT = "-Wall -Wextra -Wpedantic -Wdouble-promotion -Werror"


def run(command, cwd=None):
    done = subprocess.run(command, cwd=cwd, capture_output=True, text=True)
    assert done.returncode == 0, f"{' '.join(map(str, command))}\n{done.stdout}\n{done.stderr}"
    return done.stdout


@pytest.fixture(scope="module")
def programs(tmp_path_factory):
    root = tmp_path_factory.mktemp("firmware")
    codegen_rti.generate(load_config(PAPER_TOML), root / "paper_quad", "paper_quad", "double")
    # crazyflie.toml without its lag: the crude loop below has no motors that lag
    codegen_rti.generate(without_lag(), root / "crazyflie", "crazyflie", "float")
    project = root / "project"
    project.mkdir()
    (project / "main.c").write_text(MAIN_C)
    (project / "CMakeLists.txt").write_text(CMAKE.format(paper=root / "paper_quad",
                                                         crazyflie=root / "crazyflie"))
    build = root / "build"
    run(["cmake", "-S", str(project), "-B", str(build), f"-DCMAKE_C_FLAGS={STRICT}",
         "-DCMAKE_BUILD_TYPE=Release"])
    out = run(["cmake", "--build", str(build), "-j", "2"])
    assert "warning" not in out.lower()
    return {name: run([str(build / name)]).splitlines()
            for name in ("both", "paper_alone", "crazyflie_alone")}


def test_two_controllers_link_into_one_program(programs):
    both = programs["both"]
    assert len(both) == 240
    assert sum(line.startswith("paper_quad ") for line in both) == 120
    assert sum(line.startswith("crazyflie ") for line in both) == 120


def test_each_gives_the_same_results_as_when_linked_alone(programs):
    both = programs["both"]
    assert [l for l in both if l.startswith("paper_quad ")] == programs["paper_alone"]
    assert [l for l in both if l.startswith("crazyflie ")] == programs["crazyflie_alone"]


def test_the_controllers_did_work(programs):
    """The loops ran QPs and, after the set-point changes, mostly certified plans."""
    for name in ("paper_alone", "crazyflie_alone"):
        rows = [line.split() for line in programs[name]]
        statuses = [int(r[2]) for r in rows]
        qp_solves = [int(r[3]) for r in rows]
        assert all(s in (0, 1, 2, 3) for s in statuses)
        # The fallback law at most once: this plant (explicit Euler) is not the controller's
        # RK4 model, and since rung 1 needs the shifted plan's rollout from x to pass the
        # check (docs/method.md §12.6), crazyflie's loop takes the law once (k = 64, after
        # the set point changed at k = 60, no subproblem solved within the budget).
        assert sum(s == 3 for s in statuses) <= 1, name
        assert sum(s == 0 for s in statuses) >= 60, name
        assert max(qp_solves) >= 1
