"""The Cortex-M4F target: cross-build a generated float controller and its closed-loop
firmware (examples/firmware/), run the firmware in QEMU, and read what it prints.

- `write_scenario_source`: the firmware's scenario (set points of generator/simulation/scenarios.py,
  the vehicle of the configuration) as a C table, so that the target, the host build of the
  same firmware and the Python closed loop see the same inputs;
- `build_firmware`: CMake with cmake/arm-none-eabi-cortex-m4f.cmake (target) or without it
  (the same program for the host); the controller is add_subdirectory'd unchanged;
- `run_qemu` / `run_host`: run it with a timeout and parse its output (`FirmwareRun`).

QEMU runs `-M mps2-an386 -icount shift=0`: one instruction is 1 ns of virtual time and
SysTick ticks at 25 MHz, so the firmware's tick counts are instructions / 40. QEMU counts
instructions, not cycles.
"""
from __future__ import annotations

import re
import shutil
import struct
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from attitude_nmpc.codegen.rti import c_literal
from attitude_nmpc import resources
from attitude_nmpc.config import Config
from attitude_nmpc.simulation.plant import PlantOptions
from attitude_nmpc.simulation.scenarios import Scenario, by_name

QEMU_MACHINE = "mps2-an386"
CROSS_PREFIX = "arm-none-eabi-"
DEFAULT_OPTIMIZATION = "-O2"
# What the figures need from the compiler: .su files (stack of each function) and .ci files
# (each function's callees, gcc >= 10) next to every object file.
STACK_FLAGS = "-fstack-usage -fcallgraph-info=su"


class TargetError(RuntimeError):
    """The target build or run failed, or a tool is missing; the message says what to do."""


@dataclass(frozen=True)
class Tools:
    """The cross tools and QEMU, found on PATH."""

    gcc: str
    size: str
    nm: str
    objdump: str
    qemu: str | None  # None where only building is needed


def find_tools(need_qemu: bool = True) -> Tools:
    found = {}
    missing = []
    for key, name in (("gcc", "gcc"), ("size", "size"), ("nm", "nm"), ("objdump", "objdump")):
        path = shutil.which(CROSS_PREFIX + name)
        found[key] = path
        if path is None:
            missing.append(CROSS_PREFIX + name)
    if missing:
        raise TargetError(f"the Arm cross toolchain is missing ({', '.join(missing)} not on "
                          "PATH); on Debian: apt-get install gcc-arm-none-eabi "
                          "libnewlib-arm-none-eabi binutils-arm-none-eabi")
    qemu = shutil.which("qemu-system-arm")
    if need_qemu and qemu is None:
        raise TargetError("qemu-system-arm is missing (not on PATH); on Debian: apt-get "
                          "install qemu-system-arm")
    if shutil.which("cmake") is None:
        raise TargetError("cmake is missing (not on PATH); on Debian: apt-get install cmake")
    return Tools(qemu=qemu, **found)


def toolchain_file() -> Path:
    return resources.cmake_dir() / "arm-none-eabi-cortex-m4f.cmake"


def firmware_dir() -> Path:
    return resources.firmware_dir()


# ---- the scenario table ----------------------------------------------------------------

def scenario_label(scenario: Scenario) -> str:
    """The scenario's name as the firmware prints it: one word of letters, digits and _.:-
    (a set-point file's name may hold anything else)."""
    return re.sub(r"[^A-Za-z0-9_.:-]", "_", scenario.name)


def write_scenario_source(config: Config, path, scenario: str | Scenario = "paper",
                          steps: int | None = None) -> Path:
    """Write the C definition of firmware_scenario_data (examples/firmware/scenario.h) for a
    built-in scenario (its name) or any Scenario (a set-point file's, scenarios.from_csv).

    The set points are the scenario's (double) values as float literals, i.e. rounded to
    the nearest float, exactly what a float controller receives from the Python closed loop
    too. The plant is the configuration's vehicle with the default PlantOptions (no
    mismatch, no noise, 10 RK4 substeps; with an [actuator] table its lag), from the level
    rest state."""
    sc = by_name(scenario, config, steps) if isinstance(scenario, str) else scenario
    n = sc.length if steps is None else int(steps)
    if n < 1:
        raise ValueError(f"steps must be >= 1, got {n}")
    eta_d = sc.eta_d_sequence(n)
    options = PlantOptions()
    lit = lambda v: c_literal(v, "float")
    rows = ",\n".join(f"    {{{', '.join(lit(v) for v in row)}}}" for row in eta_d)
    inertia = ", ".join(lit(j) for j in config.vehicle.inertia)
    # With an [actuator] table the plant has the configured lag (one time constant: the mean
    # of the table's); without it none (0).
    lag = 0.0 if config.actuator is None else float(np.mean(config.actuator.time_constant))
    plant = (f"{{{{{inertia}}}, {lit(config.controller.sample_time)}, {options.substeps}, "
             f"{lit(lag)}}}")
    label = scenario_label(sc)
    text = f"""\
/* The `{label}` scenario of configuration "{config.name}" for examples/firmware, written by
 * attitude_nmpc.target.build.write_scenario_source; do not edit. */
#include "scenario.h"

static const float eta_d[{n}][3] = {{
{rows}
}};

const firmware_scenario firmware_scenario_data = {{
    "{label}",
    {n},
    {plant},
    {{0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f}},
    eta_d,
}};
"""
    path = Path(path)
    path.write_text(text, encoding="utf-8", newline="\n")
    return path


# ---- building --------------------------------------------------------------------------

def _completed(command: list[str], what: str, timeout: float) -> subprocess.CompletedProcess:
    """The finished command (any exit status); TargetError if it cannot run or times out."""
    try:
        return subprocess.run(command, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise TargetError(f"{what} did not finish within {timeout:g} s: "
                          f"{' '.join(command)}") from None
    except OSError as exc:
        raise TargetError(f"{what}: cannot run {command[0]}: {exc.strerror}") from None


def _run(command: list[str], what: str, timeout: float) -> subprocess.CompletedProcess:
    """The command, finished with exit status 0; TargetError otherwise."""
    done = _completed(command, what, timeout)
    if done.returncode != 0:
        raise TargetError(f"{what} failed (exit status {done.returncode}): "
                          f"{' '.join(command)}\n{done.stdout}{done.stderr}")
    return done


def cmake_build(source_dir, build_dir, *, cross: bool, defines: dict[str, str] | None = None,
                optimization: str = DEFAULT_OPTIMIZATION, extra_c_flags: str = "",
                timeout: float = 600.0) -> Path:
    """Configure and build a CMake project (Release with `optimization`); cross: with the
    Cortex-M4F toolchain file. Returns the build directory."""
    build_dir = Path(build_dir)
    # Extra flags go with the build type's: CMAKE_C_FLAGS would replace the toolchain file's
    # CPU flags (CMAKE_C_FLAGS_INIT).
    release_flags = " ".join(f for f in (optimization, extra_c_flags) if f)
    command = ["cmake", "-S", str(source_dir), "-B", str(build_dir),
               "-DCMAKE_BUILD_TYPE=Release", f"-DCMAKE_C_FLAGS_RELEASE={release_flags}"]
    if cross:
        command.append(f"-DCMAKE_TOOLCHAIN_FILE={toolchain_file()}")
    command += [f"-D{key}={value}" for key, value in (defines or {}).items()]
    what = "the Cortex-M4F build" if cross else "the host build"
    _run(command, f"{what} (cmake configure)", timeout)
    _run(["cmake", "--build", str(build_dir)], f"{what} (cmake --build)", timeout)
    return build_dir


@dataclass(frozen=True)
class FirmwareBuild:
    build_dir: Path
    executable: Path  # nmpc_firmware.elf (target) or nmpc_firmware (host)
    library: Path  # the controller's static library lib<name>.a
    library_objects_dir: Path  # its object, .su and .ci files
    cross: bool


def build_firmware(controller_dir, name: str, scenario_source, build_dir, *, cross: bool,
                   trace: bool = True, optimization: str = DEFAULT_OPTIMIZATION,
                   stack_usage: bool = False) -> FirmwareBuild:
    """Build examples/firmware around the generated controller in controller_dir."""
    extra = STACK_FLAGS if stack_usage else ""
    build_dir = cmake_build(firmware_dir(), build_dir, cross=cross, optimization=optimization,
                            extra_c_flags=extra, defines={
                                "CONTROLLER_DIR": str(Path(controller_dir).resolve()),
                                "CONTROLLER_NAME": name,
                                "FIRMWARE_SCENARIO": str(Path(scenario_source).resolve()),
                                "FIRMWARE_TRACE": "ON" if trace else "OFF"})
    executable = build_dir / ("nmpc_firmware.elf" if cross else "nmpc_firmware")
    library = build_dir / "controller" / f"lib{name}.a"
    for path in (executable, library):
        if not path.is_file():
            raise TargetError(f"the firmware build did not produce {path}")
    return FirmwareBuild(build_dir=build_dir, executable=executable, library=library,
                         library_objects_dir=build_dir / "controller" / "CMakeFiles" /
                         f"{name}.dir", cross=cross)


# ---- running and reading the output ----------------------------------------------------

def _float_from_bits(text: str) -> np.float32:
    return np.float32(struct.unpack(">f", bytes.fromhex(text))[0])


@dataclass
class FirmwareRun:
    """What the firmware printed (examples/firmware/main.c documents the lines)."""

    controller: str
    scenario: str
    steps: int
    instructions_per_tick: int  # 40 on the target, 0 on the host (no timer)
    status_counts: dict[int, int]
    total_ticks: int
    max_ticks: int
    max_ticks_step: int
    max_prepare_ticks: int  # the slowest <name>_prepare
    max_feedback_ticks: int  # the slowest <name>_feedback
    instructions_mean: int  # rounded by the firmware; see mean_instructions for the exact mean
    instructions_max: int
    stack_bytes: int  # deepest stack of <name>_step measured by painting (0 on the host)
    calibration_instructions: int  # a loop of this many instructions ...
    calibration_ticks: int  # ... took this many ticks (0 on the host)
    final_state: np.ndarray  # float32 (6,)
    checksum: int
    exit_status: int
    text: str
    # The trace (FIRMWARE_TRACE), one row per step: status, ticks (prepare + feedback),
    # qp_iterations, u, x, the ticks of prepare, qp_solves, multiplier_steps and work (the
    # step's work, from <name>_info).
    status: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    ticks: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    qp_iterations: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    u: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=np.float32))
    x: np.ndarray = field(default_factory=lambda: np.zeros((0, 6), dtype=np.float32))
    prepare_ticks: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    qp_solves: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    multiplier_steps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    work: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def mean_instructions(self) -> float:
        return self.total_ticks * self.instructions_per_tick / max(self.steps, 1)


def fnv1a_checksum(u: np.ndarray) -> int:
    """The firmware's checksum of the applied torques, recomputed from the trace: FNV-1a
    (32 bit) over the bytes of each float's IEEE bits, least significant byte first."""
    h = 2166136261
    for byte in np.asarray(u, dtype="<f4").tobytes():
        h = ((h ^ byte) * 16777619) & 0xFFFFFFFF
    return h


_SUMMARY_LINES = ("firmware", "calibration", "ticks", "phases", "instructions", "stack",
                  "final", "checksum", "end")


TRACE_FIELDS = 17  # after `t`: k, status, ticks, qp_iterations, u (3), x (6), prepare ticks,
# qp_solves, multiplier_steps, work


def parse_firmware_output(text: str) -> FirmwareRun:
    values: dict[str, list[str]] = {}
    statuses: dict[int, int] = {}
    trace = []
    for line in text.splitlines():
        words = line.split()
        if not words:
            continue
        key = words[0]
        if key == "t":
            trace.append(words[1:])
        elif key == "status":
            statuses[int(words[1])] = int(words[2])
        elif key == "error":
            raise TargetError(f"the firmware reported an error: {line}\n{text[-2000:]}")
        elif key in _SUMMARY_LINES:
            values[key] = words[1:]
    missing = [k for k in _SUMMARY_LINES if k not in values]
    if missing:
        raise TargetError(f"the firmware's output is incomplete (no {', '.join(missing)} "
                          f"line):\n{text[-2000:]}")
    head = values["firmware"]
    run = FirmwareRun(
        controller=head[0], scenario=head[1], steps=int(head[2]),
        instructions_per_tick=int(head[3]), status_counts=statuses,
        total_ticks=int(values["ticks"][0]), max_ticks=int(values["ticks"][1]),
        max_ticks_step=int(values["ticks"][2]),
        max_prepare_ticks=int(values["phases"][0]),
        max_feedback_ticks=int(values["phases"][1]),
        instructions_mean=int(values["instructions"][0]),
        instructions_max=int(values["instructions"][1]),
        stack_bytes=int(values["stack"][0]),
        calibration_instructions=int(values["calibration"][0]),
        calibration_ticks=int(values["calibration"][1]),
        final_state=np.array([_float_from_bits(w) for w in values["final"]], dtype=np.float32),
        checksum=int(values["checksum"][0], 16), exit_status=int(values["end"][0]), text=text)
    if trace:
        if [int(row[0]) for row in trace] != list(range(len(trace))):
            raise TargetError("the firmware's trace lines are not steps 0, 1, 2, ... in order")
        if any(len(row) != TRACE_FIELDS for row in trace):
            raise TargetError(f"the firmware's trace lines need {TRACE_FIELDS} fields after "
                              "`t` (examples/firmware/main.c documents them): is the "
                              "firmware older than this package?")
        run.status = np.array([int(row[1]) for row in trace])
        run.ticks = np.array([int(row[2]) for row in trace])
        run.qp_iterations = np.array([int(row[3]) for row in trace])
        run.u = np.array([[_float_from_bits(w) for w in row[4:7]] for row in trace],
                         dtype=np.float32)
        run.x = np.array([[_float_from_bits(w) for w in row[7:13]] for row in trace],
                         dtype=np.float32)
        run.prepare_ticks = np.array([int(row[13]) for row in trace])
        run.qp_solves = np.array([int(row[14]) for row in trace])
        run.multiplier_steps = np.array([int(row[15]) for row in trace])
        run.work = np.array([int(row[16]) for row in trace])
    return run


def qemu_command(qemu: str, elf, console) -> list[str]:
    """QEMU with the firmware's semihosting console written to the file `console` (QEMU's
    stdio console is non-blocking and may drop output when its reader is slow)."""
    return [qemu, "-M", QEMU_MACHINE, "-icount", "shift=0", "-nographic", "-monitor", "none",
            "-serial", "none", "-chardev", f"file,id=semihosting,path={console}",
            "-semihosting-config", "enable=on,target=native,chardev=semihosting",
            "-kernel", str(elf)]


def _run_program(command: list[str], what: str, timeout: float,
                 console: Path | None = None) -> FirmwareRun:
    """Run, then parse the firmware's output: `console` if given, else its stdout."""
    done = _completed(command, what, timeout)
    output = done.stdout
    if console is not None:
        output = console.read_text(encoding="utf-8") if console.is_file() else ""
    try:
        run = parse_firmware_output(output)
    except TargetError as exc:
        raise TargetError(f"{what} (exit status {done.returncode}): {exc}\n"
                          f"{done.stderr}") from None
    if done.returncode != 0 or run.exit_status != 0:
        raise TargetError(f"{what} ended with exit status {done.returncode} (firmware: "
                          f"{run.exit_status}):\n{done.stderr}{output[-2000:]}")
    return run


def run_qemu(tools: Tools, elf, timeout: float = 300.0) -> FirmwareRun:
    """Run the firmware in QEMU (mps2-an386, -icount shift=0, semihosting)."""
    if tools.qemu is None:
        raise TargetError("qemu-system-arm is missing (not on PATH); on Debian: apt-get "
                          "install qemu-system-arm")
    console = Path(elf).with_name("semihosting_console.txt")
    console.unlink(missing_ok=True)
    return _run_program(qemu_command(tools.qemu, elf, console), "the firmware in QEMU",
                        timeout, console)


def run_host(executable, timeout: float = 300.0) -> FirmwareRun:
    """Run the host build of the firmware."""
    return _run_program([str(executable)], "the host build of the firmware", timeout)
