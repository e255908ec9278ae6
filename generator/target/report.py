"""The Cortex-M4F footprint of a generated float controller: `attitude-nmpc target-report`.

Generates the controller (--precision float), cross-builds it with its closed-loop firmware
(examples/firmware/, `-fstack-usage -fcallgraph-info=su`), runs the firmware in QEMU
(mps2-an386, -icount shift=0) over the `paper` scenario, and measures:

- flash: text + rodata of the controller's library objects (`arm-none-eabi-size -A`), before
  the linker drops anything; the libm/libgcc functions it calls are listed apart;
- RAM: data + bss of the same objects, plus the workspace the caller must own (the size of
  the firmware's static `<name>_workspace`, `arm-none-eabi-nm -S`);
- stack: the worst case of `<name>_step` over its call tree (target/stack.py), with the
  deepest stack the firmware measured by painting as a check;
- instructions per step: SysTick ticks around each `<name>_step` times 40 (QEMU counts
  instructions, not cycles: no pipeline, no flash wait states);
- that neither a double-precision soft-float routine (`__aeabi_d*`) nor malloc & co. is
  referenced by the library or linked into the firmware;
- the worst case per scenario (REPORT_SCENARIOS: paper, steps, jumps; the same controller and
  flags, one firmware per scenario): the mean, median and slowest step, and the instructions
  of <name>_prepare and <name>_feedback apart (the firmware times each half), so that a
  firmware that runs prepare in one tick and feedback in the next knows each half's budget;
  and the slowest steps with the work each one did (subproblems, multiplier steps, active-set
  iterations, from <name>_info), against the step's budget of the `[rti]` table, and the
  slowest step against the instruction envelope of its work budget (problem/work_budget.py,
  what `attitude-nmpc design` prints).

The goals are a benchmark, reported with the ratio figure / goal, never enforced here.
"""
from __future__ import annotations

import re
import subprocess
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from attitude_nmpc.codegen import rti as codegen_rti
from attitude_nmpc import statuses
from attitude_nmpc.target import build as target_build
from attitude_nmpc.target import stack as target_stack
from attitude_nmpc.config import Config
from attitude_nmpc.simulation.scenarios import Scenario
from attitude_nmpc.problem import work_budget
from attitude_nmpc.target.build import FirmwareBuild, FirmwareRun, TargetError, Tools

KIB = 1024
GOAL_INSTRUCTIONS_MEAN = 70_000  # per step, on paper (issue 11)
GOAL_INSTRUCTIONS_MAX = 150_000  # the slowest step of every scenario (issue 11): < 1 ms at
# 168 MHz with room for cycles per instruction and flash wait states (10 ms sample)
REPORT_SCENARIOS = ("paper", "steps", "jumps")
SLOWEST_STEPS = 3  # the slowest steps listed per scenario
GOAL_FLASH = 64 * KIB
GOAL_RAM = 16 * KIB
GOAL_STACK = 1 * KIB  # the Crazyflie stabilizer task has about 1.8 KB in all
SOFT_DOUBLE = re.compile(r"^__aeabi_d")  # __aeabi_dadd, __aeabi_dmul, __aeabi_d2f, ...
DYNAMIC_MEMORY = ("malloc", "calloc", "realloc", "free", "_malloc_r", "_calloc_r",
                  "_realloc_r", "_free_r", "_sbrk", "_sbrk_r")
QEMU_NOTE = ("QEMU counts instructions, not cycles: under -icount shift=0 one instruction is "
             "1 ns of virtual time and SysTick ticks at 25 MHz, so 1 tick = 40 instructions "
             "(checked by a calibration loop in the same run). A real Cortex-M4F needs more "
             "cycles than instructions (loads, branches, divisions, flash wait states).")


@dataclass(frozen=True)
class Figure:
    key: str
    label: str
    value: float
    unit: str
    source: str
    goal: float | None  # None: reported without a goal

    @property
    def ratio(self) -> float | None:
        return None if self.goal is None else self.value / self.goal


@dataclass(frozen=True)
class SlowStep:
    """One of a scenario's slowest steps and the work it did (<name>_info)."""

    step: int
    instructions: int  # prepare + feedback
    prepare: int
    feedback: int
    status: int
    subproblems: int  # qp_solves: linearizations whose QCQP was solved
    multiplier_steps: int
    qp_iterations: int
    work: int  # work units charged on the step's budget ([rti] max_work)

    @staticmethod
    def slowest(run: FirmwareRun, count: int = SLOWEST_STEPS) -> list["SlowStep"]:
        """The `count` slowest steps of the trace, slowest first (the earlier step first
        on a tie)."""
        per_tick = run.instructions_per_tick
        order = np.argsort(-run.ticks, kind="stable")[:count]
        return [SlowStep(step=int(k), instructions=int(run.ticks[k]) * per_tick,
                         prepare=int(run.prepare_ticks[k]) * per_tick,
                         feedback=int(run.ticks[k] - run.prepare_ticks[k]) * per_tick,
                         status=int(run.status[k]), subproblems=int(run.qp_solves[k]),
                         multiplier_steps=int(run.multiplier_steps[k]),
                         qp_iterations=int(run.qp_iterations[k]),
                         work=int(run.work[k])) for k in order]


@dataclass(frozen=True)
class ScenarioRun:
    """Instructions per step of one scenario's closed loop (from the firmware's trace)."""

    scenario: str
    steps: int
    mean: float
    median: float
    max: int
    max_step: int
    prepare_mean: float
    prepare_max: int
    feedback_mean: float
    feedback_max: int
    status_counts: dict[str, int]
    slowest: list[SlowStep]

    @staticmethod
    def of(run: FirmwareRun) -> "ScenarioRun":
        per_tick = run.instructions_per_tick
        step = run.ticks * per_tick
        prepare = run.prepare_ticks * per_tick
        feedback = step - prepare
        return ScenarioRun(
            scenario=run.scenario, steps=run.steps, mean=run.mean_instructions,
            median=float(np.median(step)), max=run.instructions_max,
            max_step=run.max_ticks_step, prepare_mean=float(np.mean(prepare)),
            prepare_max=run.max_prepare_ticks * per_tick,
            feedback_mean=float(np.mean(feedback)),
            feedback_max=run.max_feedback_ticks * per_tick,
            status_counts={str(k): v for k, v in sorted(run.status_counts.items())},
            slowest=SlowStep.slowest(run))


@dataclass
class TargetReport:
    controller: str
    configuration: str
    optimization: str
    compiler: str
    qemu: str
    figures: list[Figure]
    sections: dict[str, int]  # text, rodata, data, bss of the library; workspace
    dependencies: dict[str, int]  # library functions the controller calls: bytes each
    stack_path: list[str]
    stack_measured: int
    run: dict  # steps, status counts, calibration, final state, checksum
    soft_double_symbols: list[str]
    dynamic_memory_symbols: list[str]
    notes: list[str] = field(default_factory=list)
    scenarios: list[ScenarioRun] = field(default_factory=list)  # the first is `run`'s
    # the step's budget ([rti] table; max_work "none" without a work budget) and the envelope
    # of its work budget (the slowest step's instructions that `design` prints)
    budget: dict[str, int | str] = field(default_factory=dict)

    def figure(self, key: str) -> Figure:
        return next(f for f in self.figures if f.key == key)

    def as_json(self) -> dict:
        return {
            "controller": self.controller, "configuration": self.configuration,
            "precision": "float", "optimization": self.optimization,
            "compiler": self.compiler, "qemu": self.qemu,
            "figures": {f.key: {"value": f.value, "unit": f.unit, "goal": f.goal,
                                "ratio": f.ratio, "source": f.source} for f in self.figures},
            "sections": self.sections, "dependencies": self.dependencies,
            "stack": {"worst_case_path": self.stack_path, "measured_bytes": self.stack_measured},
            "run": self.run,
            "checks": {"no_double_soft_float": not self.soft_double_symbols,
                       "double_soft_float_symbols": self.soft_double_symbols,
                       "no_dynamic_memory": not self.dynamic_memory_symbols,
                       "dynamic_memory_symbols": self.dynamic_memory_symbols},
            "notes": self.notes,
            "scenarios": {r.scenario: {**{k: v for k, v in r.__dict__.items()
                                          if k not in ("scenario", "slowest")},
                                       "slowest": [asdict(step) for step in r.slowest],
                                       "max_goal": GOAL_INSTRUCTIONS_MAX}
                          for r in self.scenarios},
            "budget": self.budget,
        }


# ---- the measurements -------------------------------------------------------------------

def _output(command: list[str]) -> str:
    try:
        return subprocess.run(command, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        raise TargetError(f"cannot run {' '.join(command)}: {exc}") from None


_FLASH_OR_RAM = ((".text", "text"), (".rodata", "rodata"), (".data", "data"), (".bss", "bss"),
                 (".ARM.exidx", "text"), (".ARM.extab", "text"))  # unwind tables: flash


def library_sections(tools: Tools, library: Path) -> dict[str, int]:
    """Bytes of text, rodata, data and bss over the objects of a static library (SysV
    format of arm-none-eabi-size; -ffunction-sections gives one section per function)."""
    totals = {"text": 0, "rodata": 0, "data": 0, "bss": 0}
    for line in _output([tools.size, "-A", str(library)]).splitlines():
        words = line.split()
        if len(words) != 3 or not words[1].isdigit():
            continue
        for prefix, kind in _FLASH_OR_RAM:
            if words[0] == prefix or words[0].startswith(prefix + "."):
                totals[kind] += int(words[1])
                break
    return totals


def symbol_sizes(tools: Tools, elf: Path) -> dict[str, tuple[str, int]]:
    """name -> (nm type, size in bytes) of the ELF's sized symbols."""
    sizes = {}
    for line in _output([tools.nm, "-S", str(elf)]).splitlines():
        words = line.split()
        if len(words) == 4:
            sizes[words[3]] = (words[2], int(words[1], 16))
    return sizes


def undefined_symbols(tools: Tools, library: Path) -> set[str]:
    return {line.split()[-1] for line in _output([tools.nm, "-u", str(library)]).splitlines()
            if line.strip() and not line.endswith(":")}


def forbidden_symbols(names) -> tuple[list[str], list[str]]:
    """(double soft-float routines, dynamic-memory functions) among the names."""
    names = sorted(set(names))
    return ([n for n in names if SOFT_DOUBLE.match(n)],
            [n for n in names if n in DYNAMIC_MEMORY])


def dependency_sizes(compiled: target_stack.CompiledCalls,
                     linked: dict[str, target_stack.FunctionFrame],
                     sizes: dict[str, tuple[str, int]]) -> dict[str, int]:
    """The functions outside the controller that its functions call, transitively (libm,
    libgcc, libc), with their sizes in the firmware."""
    pending = [c for f in compiled.frames.values() for c in f.callees
               if c not in compiled.frames]
    found: dict[str, int] = {}
    while pending:
        name = pending.pop()
        if name in found or name not in linked:
            continue
        found[name] = sizes.get(name, ("", 0))[1]
        pending.extend(linked[name].callees)
    return dict(sorted(found.items()))


def _version(command: list[str]) -> str:
    return _output(command).splitlines()[0].strip()


def measure(tools: Tools, config: Config, name: str, build: FirmwareBuild, run: FirmwareRun,
            optimization: str) -> TargetReport:
    sections = library_sections(tools, build.library)
    sizes = symbol_sizes(tools, build.executable)
    workspace = sizes.get("workspace", ("", None))[1]
    if workspace is None:
        raise TargetError(f"the firmware {build.executable} has no `workspace` symbol (the "
                          f"static {name}_workspace of examples/firmware/main.c)")
    sections["workspace"] = workspace

    compiled = target_stack.read_stack_usage(build.library_objects_dir)
    linked, refusals = target_stack.read_disassembly(tools.objdump, build.executable)
    bound = target_stack.worst_case_stack(f"{name}_step", compiled, linked, refusals)
    if run.stack_bytes > bound.bytes:
        raise TargetError(f"the firmware measured {run.stack_bytes} bytes of stack in "
                          f"{name}_step, more than the static bound {bound.bytes}: the call "
                          "graph analysis missed something")

    calibration = run.calibration_ticks * run.instructions_per_tick
    if abs(calibration - run.calibration_instructions) > 2 * run.instructions_per_tick:
        raise TargetError(f"the instruction count is not calibrated: a loop of "
                          f"{run.calibration_instructions} instructions took "
                          f"{run.calibration_ticks} ticks ({calibration} instructions at "
                          f"{run.instructions_per_tick} per tick); is QEMU run with "
                          "-icount shift=0?")

    dependencies = dependency_sizes(compiled, linked, sizes)
    per_step = run.ticks * run.instructions_per_tick  # empty without the firmware's trace
    soft_lib, dyn_lib = forbidden_symbols(undefined_symbols(tools, build.library))
    soft_elf, dyn_elf = forbidden_symbols(sizes)
    figures = [
        Figure("instructions_mean", "instructions per step, mean", run.mean_instructions,
               "instructions", f"QEMU {target_build.QEMU_MACHINE} -icount shift=0: SysTick "
               f"around {name}_step x {run.instructions_per_tick}, {run.steps} steps",
               GOAL_INSTRUCTIONS_MEAN),
        Figure("instructions_max", "instructions per step, max", run.instructions_max,
               "instructions", f"the same run, step {run.max_ticks_step}",
               GOAL_INSTRUCTIONS_MAX),
        Figure("flash", "flash (text + rodata)", sections["text"] + sections["rodata"],
               "bytes", f"arm-none-eabi-size -A lib{name}.a", GOAL_FLASH),
        Figure("ram", "RAM (data + bss + workspace)",
               sections["data"] + sections["bss"] + workspace, "bytes",
               f"arm-none-eabi-size -A lib{name}.a + nm -S of the static {name}_workspace",
               GOAL_RAM),
        Figure("stack", f"stack of {name}_step, worst case", bound.bytes, "bytes",
               "-fstack-usage over the -fcallgraph-info call tree (+ objdump for libm)",
               GOAL_STACK),
    ]
    notes = [QEMU_NOTE,
             f"flash excludes the {sum(dependencies.values())} "
             "bytes of libm/libc functions the controller calls (shared with the firmware, "
             "listed under dependencies).",
             "stack: the worst-case call chain (bytes of each frame) is " +
             " -> ".join(f"{f} ({bound.frames[k].frame})" for f, k in
                         zip(bound.path, bound.keys)) +
             f"; the firmware measured {run.stack_bytes} bytes by painting the stack around "
             "each step (the paths it took in this run)."]
    envelope = work_budget.envelope(config)  # what design prints (docs/method.md §8.11)
    return TargetReport(
        controller=name, configuration=config.name, optimization=optimization,
        compiler=_version([tools.gcc, "--version"]),
        qemu=_version([tools.qemu, "--version"]) if tools.qemu else "",
        figures=figures, sections=sections,
        dependencies=dependencies,
        stack_path=list(bound.path), stack_measured=run.stack_bytes,
        run={"scenario": run.scenario, "steps": run.steps,
             "status_counts": {str(k): v for k, v in sorted(run.status_counts.items())},
             "calibration": {"instructions": run.calibration_instructions,
                             "ticks": run.calibration_ticks,
                             "instructions_per_tick": run.instructions_per_tick},
             "total_ticks": run.total_ticks,
             **({"instructions_median": float(np.median(per_step)),
                 "instructions_p99": float(np.percentile(per_step, 99))} if per_step.size
                else {}),
             "final_state": [float(v) for v in run.final_state],
             "checksum": f"{run.checksum:#010x}"},
        soft_double_symbols=sorted(set(soft_lib) | set(soft_elf)),
        dynamic_memory_symbols=sorted(set(dyn_lib) | set(dyn_elf)), notes=notes,
        budget={"max_linearizations": config.rti.max_linearizations,
                "qp_max_iterations": config.rti.qp_max_iterations,
                "multiplier_steps": config.rti.multiplier_steps,
                **({"max_work": envelope.max_work,
                    "envelope_instructions": envelope.instructions}
                   if envelope.instructions is not None else {"max_work": "none"})})


def target_report(config: Config, out_dir=None, *, name: str | None = None,
                  optimization: str = target_build.DEFAULT_OPTIMIZATION,
                  steps: int | None = None, timeout: float = 300.0,
                  scenarios: tuple[str | Scenario, ...] = REPORT_SCENARIOS) -> TargetReport:
    """Generate, cross-build, run in QEMU and measure, on each scenario (a built-in one's name
    or a Scenario, such as a set-point file's; the figures: on the first). out_dir keeps the
    generated controller, the scenarios, the builds and the firmware's console output (else a
    temporary folder, removed afterwards)."""
    tools = target_build.find_tools(need_qemu=True)
    name = codegen_rti.check_name(name or config.name)
    with tempfile.TemporaryDirectory(prefix="attitude_nmpc_target_") as tmp:
        root = Path(out_dir) if out_dir is not None else Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        controller_dir = root / "controller"
        codegen_rti.generate(config, controller_dir, name, "float")
        runs = []
        for i, scenario in enumerate(scenarios):
            label = scenario if isinstance(scenario, str) else target_build.scenario_label(
                scenario)
            suffix = "" if i == 0 else "_" + re.sub(r"[^A-Za-z0-9_]", "_", label)
            source = target_build.write_scenario_source(
                config, root / f"scenario{suffix}.c", scenario, steps=steps)
            build = target_build.build_firmware(controller_dir, name, source,
                                                root / f"build{suffix}", cross=True,
                                                optimization=optimization, stack_usage=True)
            runs.append((build, target_build.run_qemu(tools, build.executable,
                                                      timeout=timeout)))
        report = measure(tools, config, name, runs[0][0], runs[0][1], optimization)
        report.scenarios = [ScenarioRun.of(run) for _, run in runs]
        return report


# ---- the table --------------------------------------------------------------------------

def _amount(value: float, unit: str) -> str:
    if unit == "bytes":
        return f"{value:,.0f} B ({value / KIB:.1f} KiB)"
    return f"{value:,.0f}"


def _indented_table(table: list[tuple[str, ...]]) -> list[str]:
    widths = [max(len(row[i]) for row in table) for i in range(len(table[0]))]
    return ["  " + "  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip()
            for row in table]


def format_report(report: TargetReport) -> str:
    rows = [("figure", "value", "goal", "ratio", "source")]
    for f in report.figures:
        goal = "" if f.goal is None else (_amount(f.goal, f.unit) if f.unit != "bytes"
                                          else f"{f.goal / KIB:g} KiB")
        ratio = "" if f.ratio is None else f"{f.ratio:.2f}"
        rows.append((f.label, _amount(f.value, f.unit), goal, ratio, f.source))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = [f"Cortex-M4F footprint of {report.controller} (configuration "
             f"{report.configuration!r}, float, {report.optimization}; {report.compiler}; "
             f"{report.qemu})", ""]
    for i, row in enumerate(rows):
        lines.append("  ".join(cell.ljust(w) for cell, w in zip(row[:4], widths)) +
                     "  " + row[4])
        if i == 0:
            lines.append("  ".join("-" * w for w in widths) + "  " + "-" * 6)
    s = report.sections
    if "instructions_median" in report.run:
        lines += ["", f"instructions per step: median {report.run['instructions_median']:,.0f}, "
                      f"99th percentile {report.run['instructions_p99']:,.0f}"]
    if report.scenarios:
        lines += ["", "worst case per scenario (instructions per step; prepare and feedback "
                      f"timed apart; goal for the slowest: {GOAL_INSTRUCTIONS_MAX:,}):"]
        table = [("scenario", "steps", "mean", "median", "max (step)", "prepare mean / max",
                  "feedback mean / max", "statuses")]
        for r in report.scenarios:
            table.append((r.scenario, str(r.steps), f"{r.mean:,.0f}", f"{r.median:,.0f}",
                          f"{r.max:,} ({r.max_step})",
                          f"{r.prepare_mean:,.0f} / {r.prepare_max:,}",
                          f"{r.feedback_mean:,.0f} / {r.feedback_max:,}",
                          " ".join(f"{c}:{n}" for c, n in r.status_counts.items())))
        lines += _indented_table(table)
        lines += ["", f"the {SLOWEST_STEPS} slowest steps per scenario and their work (from "
                      f"{report.controller}_info; the step's budget: " +
                      ", ".join(f"{k} {v}" for k, v in report.budget.items()) + "):"]
        table = [("scenario", "step", "instructions", "prepare", "feedback", "status",
                  "subproblems", "multiplier steps", "QP iterations", "work")]
        for r in report.scenarios:
            table += [(r.scenario, str(t.step), f"{t.instructions:,}", f"{t.prepare:,}",
                       f"{t.feedback:,}", str(t.status), str(t.subproblems),
                       str(t.multiplier_steps), str(t.qp_iterations), str(t.work))
                      for t in r.slowest]
        lines += _indented_table(table)
        bound = report.budget.get("envelope_instructions")
        if bound is not None:
            slowest = max(r.max for r in report.scenarios)
            lines += [f"the envelope of the work budget (attitude-nmpc design): {bound:,} "
                      f"instructions; the slowest step measured: {slowest:,} ("
                      + ("within" if slowest <= bound else "OVER THE ENVELOPE") + ")"]
    lines += ["",
              f"library sections: text {s['text']} B, rodata {s['rodata']} B, data "
              f"{s['data']} B, bss {s['bss']} B; caller-owned workspace {s['workspace']} B",
              "statuses: " + ", ".join(
                  f"{statuses.status_message(int(code))} ({code}): {count}"
                  for code, count in report.run["status_counts"].items()),
              "no double-precision soft float (__aeabi_d*): " +
              ("yes" if not report.soft_double_symbols else
               "NO: " + ", ".join(report.soft_double_symbols)),
              "no malloc/free: " + ("yes" if not report.dynamic_memory_symbols else
                                    "NO: " + ", ".join(report.dynamic_memory_symbols))]
    lines += [""] + [f"note: {n}" for n in report.notes]
    return "\n".join(lines)
