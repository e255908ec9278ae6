"""The Cortex-M4F target (issue 5): the cross build of a generated float controller, the
example firmware in QEMU, its trajectory against the host build of the same program, the
Crazyflie adapter and `attitude-nmpc target-report`.

Skipped only where the Arm cross toolchain or qemu-system-arm is missing (CI installs both).
"""
from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest

from attitude_nmpc import cli
from attitude_nmpc.codegen import rti as codegen_rti
from attitude_nmpc.simulation import plant
from attitude_nmpc.simulation import scenarios
from attitude_nmpc.target import build as target_build
from attitude_nmpc.target import report as target_report
from attitude_nmpc.target import stack as target_stack
from attitude_nmpc.config import load_config
from attitude_nmpc.problem import work_budget
from attitude_nmpc.target.build import TargetError

from helpers.crazyflie import without_lag
from helpers.paths import CRAZYFLIE_TOML, EXAMPLES, PAPER_TOML

pytestmark = pytest.mark.slow  # C builds, whole closed loops or envelope grids: seconds each

HAVE_TOOLCHAIN = all(shutil.which(f"arm-none-eabi-{tool}")
                     for tool in ("gcc", "size", "nm", "objdump", "readelf"))
HAVE_QEMU = shutil.which("qemu-system-arm") is not None
needs_toolchain = pytest.mark.skipif(
    not HAVE_TOOLCHAIN, reason="the Arm cross toolchain is not installed (apt-get install "
                               "gcc-arm-none-eabi libnewlib-arm-none-eabi)")
needs_qemu = pytest.mark.skipif(
    not (HAVE_TOOLCHAIN and HAVE_QEMU), reason="the Arm cross toolchain or qemu-system-arm "
                                               "is not installed (apt-get install "
                                               "gcc-arm-none-eabi libnewlib-arm-none-eabi "
                                               "qemu-system-arm)")
QEMU_TIMEOUT = 120.0  # s; the 1500-step run takes about 2 s under -icount shift=0

# ---- shared builds (module scope: each is built once) ------------------------------------


@pytest.fixture(scope="module")
def paper():
    return load_config(PAPER_TOML)


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("target")


@pytest.fixture(scope="module")
def float_controller(paper, work):
    codegen_rti.generate(paper, work / "controller_float", paper.name, "float")
    return work / "controller_float"


@pytest.fixture(scope="module")
def scenario_source(paper, work):
    return target_build.write_scenario_source(paper, work / "scenario.c")


@pytest.fixture(scope="module")
def target_firmware(paper, work, float_controller, scenario_source):
    return target_build.build_firmware(float_controller, paper.name, scenario_source,
                                       work / "build_target", cross=True, stack_usage=True)


@pytest.fixture(scope="module")
def target_run(target_firmware):
    return target_build.run_qemu(target_build.find_tools(), target_firmware.executable,
                                 timeout=QEMU_TIMEOUT)


@pytest.fixture(scope="module")
def host_float_run(paper, work, float_controller, scenario_source):
    build = target_build.build_firmware(float_controller, paper.name, scenario_source,
                                        work / "build_host_float", cross=False)
    return target_build.run_host(build.executable)


@pytest.fixture(scope="module")
def host_double_run(paper, work, scenario_source):
    codegen_rti.generate(paper, work / "controller_double", paper.name, "double")
    build = target_build.build_firmware(work / "controller_double", paper.name,
                                        scenario_source, work / "build_host_double",
                                        cross=False)
    return target_build.run_host(build.executable)


def _readelf_attributes(path) -> str:
    return subprocess.run(["arm-none-eabi-readelf", "-A", str(path)], capture_output=True,
                          text=True, check=True).stdout


# ---- the cross build ---------------------------------------------------------------------


@needs_toolchain
def test_generated_controller_cross_builds_unchanged_with_the_toolchain_file(
        paper, work, float_controller):
    build = target_build.cmake_build(float_controller, work / "build_library", cross=True)
    library = build / f"lib{paper.name}.a"
    objects = sorted((build / "CMakeFiles" / f"{paper.name}.dir").glob("*.obj"))
    assert library.is_file() and len(objects) == len(list(float_controller.glob("*.c")))
    for obj in objects:
        attributes = _readelf_attributes(obj)
        # Cortex-M4 (ARMv7E-M), Thumb-2, FPv4-SP: floats passed in FPU registers (hard-float
        # ABI) and only single-precision FPU instructions used.
        assert 'Tag_CPU_name: "7E-M"' in attributes, obj.name
        assert "Tag_THUMB_ISA_use: Thumb-2" in attributes, obj.name
        assert "Tag_FP_arch: VFPv4-D16" in attributes, obj.name
        assert "Tag_ABI_VFP_args: VFP registers" in attributes, obj.name
        if "Tag_ABI_HardFP_use" in attributes:
            assert "Tag_ABI_HardFP_use: SP only" in attributes, obj.name
    undefined = subprocess.run(["arm-none-eabi-nm", "-u", str(library)], capture_output=True,
                               text=True, check=True).stdout.split()
    assert not [s for s in undefined if s.startswith("__aeabi_d")]
    assert not {"malloc", "calloc", "realloc", "free"} & set(undefined)
    assert {"sinf", "cosf"} <= set(undefined)  # the float libm, not sin/cos


# ---- the firmware in QEMU ----------------------------------------------------------------


@needs_qemu
def test_firmware_runs_the_paper_scenario_in_qemu(paper, target_run):
    run = target_run
    assert run.controller == paper.name and run.scenario == "paper"
    assert run.steps == 1500 and len(run.u) == 1500 and len(run.x) == 1500
    assert sum(run.status_counts.values()) == 1500
    assert min(run.status_counts) >= 0  # no step refused its input
    assert np.array_equal(np.sort(np.unique(run.status)), np.array(sorted(run.status_counts)))
    # The instruction count: 40 per SysTick tick, checked on a loop of exactly 100 000
    # instructions; the two timer reads around it cost a few instructions, below one tick.
    assert run.instructions_per_tick == 40
    assert run.calibration_instructions == 100_000
    assert abs(run.calibration_ticks * 40 - 100_000) <= 40
    assert run.ticks.sum() == run.total_ticks and run.ticks.max() == run.max_ticks
    assert run.instructions_max == 40 * run.max_ticks >= run.mean_instructions > 0
    assert run.max_ticks_step == int(np.argmax(run.ticks))
    # The printed checksum is the one of the printed torques: nothing lost on the way.
    assert run.checksum == target_build.fnv1a_checksum(run.u)
    assert np.all(np.isfinite(run.u)) and np.all(np.isfinite(run.final_state))
    assert np.all(np.abs(run.u) <= np.float32(paper.constraints.torque_max))
    assert 0 < run.stack_bytes < 8192  # painted window: 8 KiB
    # Each step's work (<name>_info) within the step's budget of the [rti] table.
    budget = paper.rti
    assert len(run.qp_solves) == len(run.multiplier_steps) == len(run.qp_iterations) == 1500
    assert np.all((run.qp_solves >= 0) & (run.qp_solves <= budget.max_linearizations))
    assert np.all((run.multiplier_steps >= 0) &
                  (run.multiplier_steps <= budget.multiplier_steps))
    assert np.all((run.qp_iterations >= 0) & (run.qp_iterations <= budget.qp_max_iterations))


def _body_rates(eta, eta_dot) -> np.ndarray:
    """omega = W(eta) eta_dot, (3): the inverse of plant.euler_rates."""
    phi, theta = eta[0], eta[1]
    dphi, dtheta, dpsi = eta_dot
    return np.array([dphi - np.sin(theta) * dpsi,
                     np.cos(phi) * dtheta + np.sin(phi) * np.cos(theta) * dpsi,
                     -np.sin(phi) * dtheta + np.cos(phi) * np.cos(theta) * dpsi])


def _plant_deviation(run, config, u_acting, u_start=None, lag=0.0) -> np.ndarray:
    """Per step and component, |x_{k+1} - the Python plant's sample from x_k under
    u_acting[k]| over the bound of a float sample: 64 float ulps (eps = 2^-23) of each
    component's largest magnitude. One sample is 10 RK4 substeps of a handful of float
    operations each, plus the measurement x = [eta, W^-1 omega]: its rounding error is a few
    tens of float ulps of the state at most (measured: 3)."""
    x = run.x.astype(float)
    predicted = np.empty_like(x[1:])
    for k in range(len(x) - 1):
        s = np.concatenate([x[k, :3], _body_rates(x[k, :3], x[k, 3:])])
        s = plant.integrate_sample(s, u_acting[k], config.vehicle.inertia,
                                   config.controller.sample_time, plant.PlantOptions().substeps,
                                   None if u_start is None else u_start[k], lag)
        predicted[k] = [*s[:3], *plant.euler_rates(s[0], s[1], s[3:])]
    return np.abs(predicted - x[1:]) / (64 * np.finfo(np.float32).eps * np.abs(x).max(axis=0))


@needs_qemu
def test_firmware_plant_matches_the_python_plant(paper, target_run):
    """Every sample of the target's float plant (plant.c) against generator/simulation/plant.py in
    double, from the same state and torque."""
    assert _plant_deviation(target_run, paper, target_run.u.astype(float)).max() <= 1.0
    assert np.abs(target_run.x).max(axis=0).min() > 0.01  # the run moves every component


def test_firmware_plant_applies_the_torque_a_sample_late_for_a_delay_config(work):
    """crazyflie.toml (without its lag) has input_delay_steps = 1: the firmware's plant (its
    host build) gets each torque one sample after the step that returned it, zero during the
    first."""
    config = without_lag()
    assert config.controller.input_delay_steps == 1
    controller = work / "controller_crazyflie"
    codegen_rti.generate(config, controller, config.name, "float")
    source = target_build.write_scenario_source(config, work / "scenario_crazyflie.c")
    build = target_build.build_firmware(controller, config.name, source,
                                        work / "build_host_crazyflie", cross=False)
    run = target_build.run_host(build.executable)
    u = run.u.astype(float)
    late = np.vstack([np.zeros((1, 3)), u[:-1]])
    assert _plant_deviation(run, config, late).max() <= 1.0
    assert _plant_deviation(run, config, u).max() > 1e3  # the two are told apart
    assert np.all(run.status >= 0)


def test_firmware_plant_lags_the_torque_for_an_actuator_config(work):
    """crazyflie.toml has [actuator] (72 ms) and the one-sample delay: the firmware's
    plant (its host build) lags each torque it gets like generator/simulation/plant.py."""
    config = load_config(CRAZYFLIE_TOML)
    lag = config.actuator.time_constant[0]
    controller = work / "controller_crazyflie_lag"
    codegen_rti.generate(config, controller, config.name, "float")
    source = target_build.write_scenario_source(config, work / "scenario_crazyflie_lag.c",
                                                steps=300)
    build = target_build.build_firmware(controller, config.name, source,
                                        work / "build_host_crazyflie_lag", cross=False)
    run = target_build.run_host(build.executable)
    late = np.vstack([np.zeros((1, 3)), run.u.astype(float)[:-1]])
    a = np.exp(-config.controller.sample_time / lag)
    applied = np.zeros_like(late)
    for k in range(1, len(late)):
        applied[k] = a * applied[k - 1] + (1 - a) * late[k - 1]
    assert _plant_deviation(run, config, late, applied, lag).max() <= 1.0
    assert _plant_deviation(run, config, late).max() > 1e3  # the lag is told apart
    assert np.all(run.status >= 0)


@needs_qemu
def test_rest_steps_are_bit_identical_to_the_host_build(paper, target_run, host_float_run):
    """While the set point is still zero the loop stays exactly at rest: every value is
    0 or computed from zeros, the same on both machines, bit for bit."""
    eta_d = scenarios.paper(paper).eta_d_sequence(1500)
    rest = int(np.argmax(np.any(eta_d != 0, axis=1)))
    assert rest >= 5
    assert np.array_equal(target_run.u[:rest].view(np.uint32),
                          host_float_run.u[:rest].view(np.uint32))
    assert np.array_equal(target_run.x[:rest].view(np.uint32),
                          host_float_run.x[:rest].view(np.uint32))
    # At rest one subproblem is solved, at lam = 0, from the empty working set, on both.
    for counts in ("status", "qp_solves", "multiplier_steps", "qp_iterations"):
        assert np.array_equal(getattr(target_run, counts)[:rest],
                              getattr(host_float_run, counts)[:rest])
    assert np.all(target_run.qp_solves[:rest] == 1)
    assert np.all(target_run.multiplier_steps[:rest] == 0)


def _deviation(a, b, u_max) -> np.ndarray:
    """Per torque axis the largest |u_a - u_b| / u_max, per state component the largest
    |x_a - x_b| over the run, and the number of steps whose statuses differ."""
    du = np.max(np.abs(a.u.astype(float) - b.u.astype(float)), axis=0) / u_max
    dx = np.max(np.abs(a.x.astype(float) - b.x.astype(float)), axis=0)
    return np.concatenate([du, dx, [np.count_nonzero(a.status != b.status)]])


# The target runs the same C as the host float build (controller, plant.c, main.c) on the
# same float inputs, in the same IEEE-754 binary32 arithmetic (x86-64 SSE has no excess
# precision; the M4F's FPv4 rounds to nearest with subnormals, FPSCR.FZ = 0 after reset), and
# neither build contracts a*b+c into a fused multiply-add (ISO C99, -std=c99, implies
# -ffp-contract=off in gcc). What differs is libm: newlib's sinf/cosf/tanf against glibc's,
# each within 1 ulp of the exact value, so they differ by at most 2 ulp (sqrtf is correctly
# rounded in both). The closed loop's response to rounding is, to first order, linear in
# the size of the perturbation. The float-vs-double host comparison perturbs every
# operation by up to 0.5 ulp; the target-vs-host one perturbs a subset of them (the libm
# calls) by up to 2 ulp, 4 times as much: so the target's deviation from the host float
# build stays within 4 times float's deviation from double, per torque axis, per state
# component and in the number of steps whose status differs (measured: at most 1.8 times).
LIBM_TO_FLOAT_ROUNDING = 4.0


@needs_qemu
def test_target_trajectory_matches_the_host_float_build(paper, target_run, host_float_run,
                                                        host_double_run):
    u_max = np.array(paper.constraints.torque_max)
    target = _deviation(target_run, host_float_run, u_max)
    float_precision = _deviation(host_float_run, host_double_run, u_max)
    assert float_precision[:9].max() > 0  # the yardstick is not trivially zero
    over = target > LIBM_TO_FLOAT_ROUNDING * float_precision
    assert not over.any(), (f"target vs host float {target}, host float vs double "
                            f"{float_precision}")
    # The closed loops end in the same state, to the same precision.
    final = np.abs(target_run.final_state.astype(float) - host_float_run.final_state)
    final_precision = np.abs(host_float_run.final_state.astype(float) -
                             host_double_run.final_state)
    assert np.all(final <= LIBM_TO_FLOAT_ROUNDING * np.maximum(final_precision,
                                                               float_precision[3:9]))


# ---- target-report -----------------------------------------------------------------------


@needs_qemu
def test_target_report_json(paper, work, target_run, capsys):
    out = work / "report"
    assert cli.main(["target-report", str(PAPER_TOML), "--json", "--out", str(out),
                     "--scenarios", "paper,jumps"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert json.loads((out / "target_report.json").read_text()) == data
    assert data["controller"] == paper.name and data["precision"] == "float"
    figures = data["figures"]
    assert set(figures) == {"instructions_mean", "instructions_max", "flash", "ram", "stack"}
    goals = {"instructions_mean": 70_000, "instructions_max": 150_000, "flash": 64 * 1024,
               "ram": 16 * 1024, "stack": 1024}
    for key, figure in figures.items():
        assert figure["value"] > 0 and figure["source"]
        assert figure["goal"] == goals.get(key)
        if figure["goal"] is not None:
            assert figure["ratio"] == pytest.approx(figure["value"] / figure["goal"])
    # The same generator, flags and QEMU as the target_run fixture: the same instructions,
    # up to the timer's resolution of one tick (40 instructions) per step.
    assert abs(figures["instructions_mean"]["value"] - target_run.mean_instructions) <= 40
    assert figures["instructions_max"]["value"] >= figures["instructions_mean"]["value"]
    sections = data["sections"]
    assert figures["flash"]["value"] == sections["text"] + sections["rodata"]
    assert figures["ram"]["value"] == (sections["data"] + sections["bss"] +
                                       sections["workspace"])
    assert 1024 < sections["text"] < 1024 * 1024
    assert sections["workspace"] > 4 * 15 * 15  # at least the QP Hessian in float
    # The static bound covers what the firmware measured by painting the stack.
    assert data["stack"]["measured_bytes"] <= figures["stack"]["value"]
    assert data["stack"]["worst_case_path"][0] == f"{paper.name}_step"
    assert {"sinf", "cosf"} <= set(data["dependencies"])
    assert data["checks"] == {"no_double_soft_float": True, "double_soft_float_symbols": [],
                              "no_dynamic_memory": True, "dynamic_memory_symbols": []}
    assert sum(data["run"]["status_counts"].values()) == data["run"]["steps"] == 1500
    assert any("instructions, not cycles" in note for note in data["notes"])
    # The worst case per scenario, prepare and feedback timed apart; paper is the figures' run.
    assert list(data["scenarios"]) == ["paper", "jumps"]
    paper_run = data["scenarios"]["paper"]
    assert paper_run["max"] == figures["instructions_max"]["value"]
    assert paper_run["mean"] == figures["instructions_mean"]["value"]
    for run in data["scenarios"].values():
        assert run["steps"] == 1500 and sum(run["status_counts"].values()) == 1500
        assert 0 < run["prepare_max"] < run["max"] and 0 < run["feedback_max"] <= run["max"]
        assert run["prepare_max"] + run["feedback_max"] >= run["max"]
        assert run["prepare_mean"] + run["feedback_mean"] == pytest.approx(run["mean"])
        assert run["median"] <= run["max"]
        # The slowest steps, slowest first, with their work within the step's budget.
        slowest = run["slowest"]
        assert len(slowest) == 3
        assert (slowest[0]["instructions"], slowest[0]["step"]) == (run["max"], run["max_step"])
        assert [t["instructions"] for t in slowest] == sorted(
            (t["instructions"] for t in slowest), reverse=True)
        assert len({t["step"] for t in slowest}) == 3
        for t in slowest:
            assert t["prepare"] + t["feedback"] == t["instructions"]
            assert t["prepare"] <= run["prepare_max"] and t["feedback"] <= run["feedback_max"]
            assert str(t["status"]) in run["status_counts"]
            assert 1 <= t["subproblems"] <= paper.rti.max_linearizations
            assert 0 <= t["multiplier_steps"] <= paper.rti.multiplier_steps
            assert 0 <= t["qp_iterations"] <= paper.rti.qp_max_iterations
            assert 0 < t["work"] <= paper.rti.max_work
    assert data["budget"] == {"max_linearizations": paper.rti.max_linearizations,
                              "qp_max_iterations": paper.rti.qp_max_iterations,
                              "multiplier_steps": paper.rti.multiplier_steps,
                              "max_work": paper.rti.max_work,
                              "envelope_instructions": work_budget.envelope(paper).instructions}
    # every step of every scenario within the envelope `design` prints (docs/method.md §8.11)
    assert max(r["max"] for r in data["scenarios"].values()) <= data["budget"][
        "envelope_instructions"]
    # The paper scenario's slowest step is a set-point change: the terminal set moves and the
    # multiplier search takes at least one step (docs/method.md §8.11).
    assert data["scenarios"]["paper"]["slowest"][0]["multiplier_steps"] >= 1


@pytest.mark.parametrize("given, level", [("O3", "-O3"), ("-Os", "-Os"), ("O2", "-O2")])
def test_the_optimization_is_taken_with_or_without_its_dash(given, level):
    args = cli.build_parser().parse_args(["target-report", str(PAPER_TOML),
                                          f"--optimization={given}"])
    assert args.optimization == level
    args = cli.build_parser().parse_args(["target-report", str(PAPER_TOML), "--optimization",
                                          given.lstrip("-")])
    assert args.optimization == level


def test_an_unknown_optimization_is_refused(capsys):
    with pytest.raises(SystemExit) as exited:
        cli.main(["target-report", str(PAPER_TOML), "--optimization", "O1"])
    assert exited.value.code == 2
    assert "expected one of O2, O3, Os, got 'O1'" in capsys.readouterr().err


def test_missing_toolchain_is_a_clear_error(monkeypatch, capsys):
    real_which = shutil.which
    monkeypatch.setattr(shutil, "which",
                        lambda name: None if name.startswith("arm-none-eabi-") else
                        real_which(name))
    with pytest.raises(TargetError, match="apt-get install gcc-arm-none-eabi"):
        target_build.find_tools()
    assert cli.main(["target-report", str(PAPER_TOML)]) == 1
    assert "arm-none-eabi-gcc" in capsys.readouterr().err


def test_missing_qemu_is_a_clear_error(monkeypatch):
    real_which = shutil.which
    monkeypatch.setattr(shutil, "which", lambda name: None if name == "qemu-system-arm" else
                        real_which(name))
    if not HAVE_TOOLCHAIN:
        pytest.skip("the Arm cross toolchain is not installed (apt-get install "
                    "gcc-arm-none-eabi libnewlib-arm-none-eabi)")
    with pytest.raises(TargetError, match="apt-get install qemu-system-arm"):
        target_build.find_tools(need_qemu=True)
    assert target_build.find_tools(need_qemu=False).qemu is None


def test_incomplete_firmware_output_is_refused():
    with pytest.raises(TargetError, match="incomplete"):
        target_build.parse_firmware_output("firmware paper_quad paper 1500 40\nt 0 0 1 0\n")


def _firmware_text(trace_rows: list[str]) -> str:
    """A firmware output of len(trace_rows) steps (examples/firmware/main.c's lines)."""
    zero = "00000000"
    return "\n".join([f"firmware paper_quad paper {len(trace_rows)} 40",
                      "calibration 100000 2500", *trace_rows, "status 0 4",
                      "ticks 100 40 2", "phases 7 33", "instructions 1000 1600", "stack 800",
                      "final " + " ".join([zero] * 6), "final_decimal 0 0 0 0 0 0",
                      "checksum 0x811c9dc5", "end 0", ""])


def _trace_row(k: int, ticks: int, prepare: int, iterations: int, solves: int,
               multiplier_steps: int, status: int = 0, work: int = 0) -> str:
    zero = "00000000"
    return " ".join(["t", str(k), str(status), str(ticks), str(iterations), *[zero] * 9,
                     str(prepare), str(solves), str(multiplier_steps), str(work)])


def test_the_slowest_steps_are_listed_with_their_work():
    rows = [_trace_row(0, 10, 6, 0, 1, 0, work=16), _trace_row(1, 40, 7, 9, 2, 3, 2, 88),
            _trace_row(2, 25, 6, 3, 1, 1, work=54), _trace_row(3, 25, 6, 4, 1, 2, work=80)]
    run = target_build.parse_firmware_output(_firmware_text(rows))
    assert list(run.qp_solves) == [1, 2, 1, 1] and list(run.multiplier_steps) == [0, 3, 1, 2]
    assert list(run.work) == [16, 88, 54, 80]
    slowest = target_report.SlowStep.slowest(run)
    # Slowest first; of the two steps of 25 ticks the earlier one first.
    assert [t.step for t in slowest] == [1, 2, 3]
    assert slowest[0] == target_report.SlowStep(
        step=1, instructions=1600, prepare=280, feedback=1320, status=2, subproblems=2,
        multiplier_steps=3, qp_iterations=9, work=88)
    assert [t.step for t in target_report.SlowStep.slowest(run, count=10)] == [1, 2, 3, 0]


def test_a_trace_line_without_the_step_counts_is_refused():
    row = _trace_row(0, 10, 6, 0, 1, 0).rsplit(" ", 1)[0]  # the firmware of before: no work
    with pytest.raises(TargetError, match="17 fields"):
        target_build.parse_firmware_output(_firmware_text([row]))


# ---- the stack analysis ------------------------------------------------------------------

# Files as gcc -fstack-usage -fcallgraph-info=su writes them, for a.c with
#   int leaf(int);  static int helper(int) {... leaf ...}  int api(int) {... helper, sinf}
_SU = ("/src/a.c:3:12:helper\t48\tstatic\n"
       "/src/a.c:9:5:api\t16\tstatic\n"
       "/src/a.c:1:5:leaf\t8\tstatic\n")
_CI = ('graph: { title: "/src/a.c"\n'
       'node: { title: "/src/a.c:helper" label: "helper\\n/src/a.c:3:12\\n48 bytes (static)" }\n'
       'node: { title: "leaf" label: "leaf\\n/src/a.c:1:5\\n8 bytes (static)" }\n'
       'edge: { sourcename: "/src/a.c:helper" targetname: "leaf" label: "/src/a.c:4:9" }\n'
       'node: { title: "api" label: "api\\n/src/a.c:9:5\\n16 bytes (static)" }\n'
       'edge: { sourcename: "api" targetname: "/src/a.c:helper" label: "/src/a.c:10:9" }\n'
       'node: { title: "sinf" label: "sinf\\n/usr/include/math.h:1:1" shape : ellipse }\n'
       'edge: { sourcename: "api" targetname: "sinf" label: "/src/a.c:11:9" }\n'
       'node: { title: "memset" label: "__builtin_memset\\n<built-in>" shape : ellipse }\n'
       'edge: { sourcename: "leaf" targetname: "memset" label: "/src/a.c:2:3" }\n'
       '}\n')
# objdump -d --no-show-raw-insn of the library functions that api reaches.
_DISASSEMBLY = """\
00001000 <sinf>:
    1000:	push	{r4, lr}
    1002:	sub	sp, #16
    1004:	bl	1100 <__rem>
    1008:	add	sp, #16
    100a:	pop	{r4, pc}

00001100 <__rem>:
    1100:	push.w	{r4, r5, r6, r7, r8, lr}
    1104:	vpush	{d8-d9}
    1108:	sub.w	sp, sp, #200	@ 0xc8
    110c:	b.w	1200 <__scale>

00001200 <__scale>:
    1200:	str.w	lr, [sp, #-4]!
    1204:	ldr.w	pc, [sp], #4
"""


def _compiled(tmp_path, su=_SU, ci=_CI):
    (tmp_path / "a.c.su").write_text(su)
    (tmp_path / "a.c.ci").write_text(ci)
    return target_stack.read_stack_usage(tmp_path)


def test_stack_bound_sums_the_deepest_chain(tmp_path):
    linked, refusals = target_stack.parse_disassembly(_DISASSEMBLY)
    assert linked["sinf"].frame == 8 + 16
    assert linked["__rem"].frame == 24 + 16 + 200 and linked["__rem"].callees == ("__scale",)
    assert linked["__scale"].frame == 4 and not refusals
    bound = target_stack.worst_case_stack("api", _compiled(tmp_path), linked, refusals)
    # api -> sinf -> __rem -> __scale (16 + 24 + 240 + 4) beats api -> helper -> leaf
    # (16 + 48 + 8, memset expanded inline: it is not in the firmware).
    assert bound.bytes == 284
    assert bound.path == ("api", "sinf", "__rem", "__scale")
    assert bound.frames["/src/a.c:helper"].frame == 48


def test_stack_bound_refuses_recursion(tmp_path):
    ci = _CI.replace('targetname: "memset"', 'targetname: "/src/a.c:helper"')
    with pytest.raises(target_stack.StackAnalysisError, match="recursion helper -> leaf"):
        target_stack.worst_case_stack("api", _compiled(tmp_path, ci=ci), {}, {})


def test_stack_bound_refuses_indirect_calls_and_dynamic_frames(tmp_path):
    ci = _CI.replace('targetname: "memset"', 'targetname: "__indirect_call"')
    linked, refusals = target_stack.parse_disassembly(_DISASSEMBLY)
    with pytest.raises(target_stack.StackAnalysisError, match="leaf makes an indirect call"):
        target_stack.worst_case_stack("api", _compiled(tmp_path, ci=ci), linked, refusals)
    with pytest.raises(target_stack.StackAnalysisError, match="dynamic stack frame"):
        _compiled(tmp_path, su=_SU.replace("48\tstatic", "48\tdynamic"))
    _, refusals = target_stack.parse_disassembly(
        _DISASSEMBLY.replace("sub.w\tsp, sp, #200\t@ 0xc8", "sub\tsp, r3"))
    with pytest.raises(target_stack.StackAnalysisError, match="lowers sp by a register"):
        target_stack.worst_case_stack("api", _compiled(tmp_path), linked, refusals)
    _, refusals = target_stack.parse_disassembly(
        _DISASSEMBLY.replace("bl\t1100 <__rem>", "blx\tr3"))
    assert "indirect call" in refusals["sinf"]


@needs_qemu
@pytest.mark.parametrize("horizon", [5, 10])
def test_a_configuration_without_an_rti_table_stays_within_its_envelope(tmp_path, horizon):
    """The paper's Table 1 values without an [rti] table (the auto work budget and the 4 %
    margin) at N = 5 and 10: on paper, steps and jumps in the firmware, every step within the
    envelope `design` prints (docs/method.md §8.11), and at N = 5 within 150,000 instructions
    with a mean on paper within 70,000."""
    text = PAPER_TOML.read_text(encoding="utf-8").split("\n[rti]\n")[0] + "\n"
    path = tmp_path / "table1.toml"
    path.write_text(text.replace("horizon_steps = 5", f"horizon_steps = {horizon}"))
    config = load_config(path)
    envelope = work_budget.envelope(config)
    report = target_report.target_report(config, tmp_path / "out", timeout=QEMU_TIMEOUT)
    assert [s.scenario for s in report.scenarios] == list(target_report.REPORT_SCENARIOS)
    for scenario in report.scenarios:
        assert scenario.max <= envelope.instructions, scenario.scenario
        assert scenario.prepare_max <= envelope.prepare, scenario.scenario
        assert all(s.work <= envelope.max_work for s in scenario.slowest)
    if horizon == 5:
        assert envelope.instructions <= target_report.GOAL_INSTRUCTIONS_MAX
        assert report.scenarios[0].mean <= target_report.GOAL_INSTRUCTIONS_MEAN


@needs_qemu
def test_target_report_measures_a_set_point_file(tmp_path, capsys):
    """--setpoints adds a file's closed loop (examples/near_limits.csv: the paper's sines at
    95 % of the angle limit) after the named scenarios, with its own figures; a bad file is a
    usage error (exit 2)."""
    assert cli.main(["target-report", str(PAPER_TOML), "--json", "--scenarios", "paper",
                     "--setpoints", str(EXAMPLES / "near_limits.csv"), "--samples", "200"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert list(data["scenarios"]) == ["paper", "setpoints:near_limits.csv"]
    run = data["scenarios"]["setpoints:near_limits.csv"]
    assert run["steps"] == 200 and 0 < run["mean"] <= run["max"]
    assert run["max"] <= data["budget"]["envelope_instructions"]
    bad = tmp_path / "bad.csv"
    bad.write_text("t,phi_d,theta_d,psi_d\n0,1.0,0,0\n")  # beyond the 5 deg limit
    assert cli.main(["target-report", str(PAPER_TOML), "--setpoints", str(bad)]) == 2
    assert "not below the angle limit" in capsys.readouterr().err
