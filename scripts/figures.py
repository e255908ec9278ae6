#!/usr/bin/env python3
"""Measures the README's figures and writes them: docs/figures.json (the figures, each with
its command, date and commit), docs/figures.md (each figure with its details, between the
markers of DETAILS_BLOCK; the page's hand-written sections after them are kept) and the
README's two tables (between the markers `<!-- figures:begin -->` ... `<!-- figures:end -->`
and `<!-- campaign:begin -->` ... `<!-- campaign:end -->`).

    python3 scripts/figures.py                  # every figure (the campaigns: minutes each)
    python3 scripts/figures.py --only bench-paper,target-paper
    python3 scripts/figures.py --list           # the figures and their commands
    python3 scripts/figures.py --render         # rewrite the two tables from figures.json

Each figure is measured by the same library calls as its command (the `command` column),
which a reader can run to see the full output. Figures left out by --only keep their stored
value, date and commit. Timings depend on the machine: the script records where it ran.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

REPO = Path(__file__).resolve().parents[1]
STORE = REPO / "docs" / "figures.json"
DETAILS = REPO / "docs" / "figures.md"
README = REPO / "README.md"
EXAMPLES = REPO / "examples"


@dataclass(frozen=True)
class Measured:
    cell: str  # the README's one-line figure
    details: str  # markdown for docs/figures.md


@dataclass(frozen=True)
class FigureSpec:
    key: str
    what: str
    command: str  # the CLI command that shows the same figures, from the repository root
    measure: Callable[[], Measured]
    table: str = "figures"  # the README's block: figures, or campaign (minutes each)


def _load(name: str):
    from attitude_nmpc.config import load_config
    return load_config(EXAMPLES / name)


def _k(value: float) -> str:
    return f"{value / 1000:.1f} k"


# -- the measurements ---------------------------------------------------------------------

def _bench(name: str) -> Measured:
    from attitude_nmpc.verify import bench_rti
    config = _load(name)
    (run,) = bench_rti.bench(config)
    d, f = run.runs["double"].step_us, run.runs["float"].step_us
    scenarios = {"paper": run.runs["double"], **run.worst_case}
    ratios = ", ".join(f"{s} {r.step_us.max / r.step_us.median:.2f}"
                       for s, r in scenarios.items())
    cell = (f"median {d.median:.1f} / {f.median:.1f} us, max {d.max:.1f} / {f.max:.1f} us "
            f"(double / float); max / median (double): {ratios}")
    if run.ipopt.step_us is not None:
        cell += (f"; python-ipopt {run.ipopt.step_us.mean / 1000:.1f} ms per step "
                 f"({run.ratio:.0f}x the C mean)")
    return Measured(cell, "```\n" + bench_rti.report([run]) + "\n```")


def _verify(name: str) -> Measured:
    from attitude_nmpc.verify import lockstep_rti
    report = lockstep_rti.double_lockstep(_load(name), progress=False)
    iterates = ("QP iterates identical" if report.first_iterate_difference is None
                else f"first QP iterate difference at step {report.first_iterate_difference.step}")
    cell = (f"max {report.max_du_ratio:.1e} u_max over {report.steps} steps, "
            f"{report.status_mismatches} status mismatches, {iterates}")
    return Measured(cell, "```\n" + report.summary() + "\n```")


def _target(name: str) -> Measured:
    from attitude_nmpc.target.report import format_report, target_report
    report = target_report(_load(name))
    mean = report.figure("instructions_mean").value
    slowest = " / ".join(_k(r.max) for r in report.scenarios)
    names = " / ".join(r.scenario for r in report.scenarios)
    cell = (f"mean {_k(mean)} instructions per step (median {_k(report.scenarios[0].median)}), "
            f"slowest {names} {slowest}; flash {report.figure('flash').value / 1024:.1f} KiB, "
            f"RAM {report.figure('ram').value / 1024:.1f} KiB, stack "
            f"{report.figure('stack').value:.0f} B")
    return Measured(cell, "```\n" + format_report(report) + "\n```")


def _jumps(name: str, delay: bool) -> Measured:
    from attitude_nmpc import api, statuses
    from attitude_nmpc.simulation.plant import PlantOptions
    config = _load(name)
    parts, details = [], []
    for precision in ("double", "float"):
        run = api.simulate(config, "c-rti", scenario="jumps", precision=precision,
                           plant=PlantOptions(input_delay=delay))
        m = run.metrics
        beyond = sum(m["constraint_violations"][k] for k in ("phi", "theta", "omega_x",
                                                             "omega_y"))
        worst = max(m["max_constraint_ratio"][k] for k in ("phi", "theta", "omega_x",
                                                           "omega_y"))
        law = m["status_counts"][str(statuses.FALLBACK_LAW)]["count"]
        parts.append(f"{precision}: {beyond} samples beyond a limit (worst ratio "
                     f"{worst:.3f}), {law} steps of the fallback law, "
                     f"{m['certified_steps']} / {m['steps']} certified")
        details.append(f"- {precision}: `metrics.json` " + json.dumps(
            {k: m[k] for k in ("max_constraint_ratio", "certified_steps", "steps")}))
    return Measured("; ".join(parts), "\n".join(details))


LAG_SCENARIOS = ("paper", "steps", "jumps")  # the lag figures of issue 25


def _lagged_scenarios(name: str, lag: float) -> Measured:
    """c-rti on paper, steps and jumps, the plant with a first-order lag and the delay."""
    from attitude_nmpc import api, statuses
    from attitude_nmpc.simulation.plant import PlantOptions
    config = _load(name)
    plant = PlantOptions(actuator_lag=lag, input_delay=True)
    parts, details = [], []
    for scenario in LAG_SCENARIOS:
        m = api.simulate(config, "c-rti", scenario=scenario, plant=plant).metrics
        angle = max(m["max_constraint_ratio"][k] for k in ("phi", "theta"))
        rate = max(m["max_constraint_ratio"][k] for k in ("omega_x", "omega_y"))
        beyond = sum(m["constraint_violations"][k] for k in ("phi", "theta", "omega_x",
                                                             "omega_y"))
        law = m["status_counts"][str(statuses.FALLBACK_LAW)]["count"]
        rms = " / ".join(f"{v:.2f}" for v in m["rms_angle_error_deg"])
        settled = " / ".join(f"{v:.2f}" for v in m["settled_rms_angle_error_deg"])
        parts.append(f"{scenario}: {beyond} samples beyond a limit (angle {angle:.3f}x, rate "
                     f"{rate:.2f}x), {law} steps of the fallback law, {m['certified_steps']} / "
                     f"{m['steps']} certified, RMS {rms} deg, settled {settled} deg")
        details.append(f"- {scenario}: `metrics.json` " + json.dumps(
            {k: m[k] for k in ("max_constraint_ratio", "constraint_violations",
                               "status_counts", "rms_angle_error_deg",
                               "settled_rms_angle_error_deg")}))
    return Measured("; ".join(parts), "\n".join(details))


def _settled_against_ipopt(name: str, lag: float) -> Measured:
    """c-rti's settled RMS against python-ipopt's on the same augmented OCP, per scenario and
    axis (c-rti / python-ipopt), on the plant with a first-order lag. The configuration
    without its [disturbance] table for both: the Ipopt backend refuses it. Twice: on the
    plant with the one-sample delay (the file's input_delay_steps; python-ipopt does not
    carry the delay, c-rti does), and without the delay with input_delay_steps = 0 (the same
    OCP from the same state for both)."""
    from attitude_nmpc import api, statuses
    from attitude_nmpc.simulation.plant import PlantOptions
    config = replace(_load(name), disturbance=None)
    cases = (("with the delay", config, True),
             ("without the delay", config.with_changes(input_delay_steps=0), False))
    parts, details = [], []
    for label, case, delay in cases:
        plant = PlantOptions(actuator_lag=lag, input_delay=delay)
        worst, cells, laws = 0.0, [], []
        for scenario in LAG_SCENARIOS:
            runs = {c: api.simulate(case, c, scenario=scenario, plant=plant).metrics
                    for c in ("c-rti", "python-ipopt")}
            rti, ipopt = (runs[c]["settled_rms_angle_error_deg"] for c in runs)
            ratios = [r / i for r, i in zip(rti, ipopt)]
            worst = max(worst, *ratios)
            cells.append(f"{scenario} " + " / ".join(f"{r:.2f}" for r in ratios))
            ipopt_run = runs["python-ipopt"]
            laws.append(f"{ipopt_run['status_counts'][str(statuses.FALLBACK_LAW)]['count']} / "
                        f"{ipopt_run['steps']}")
            for c, m in runs.items():
                law = m["status_counts"][str(statuses.FALLBACK_LAW)]["count"]
                settled = " / ".join(f"{v:.2f}" for v in m["settled_rms_angle_error_deg"])
                details.append(f"- {label}, {scenario}, {c}: settled RMS {settled} deg, "
                               f"{m['certified_steps']} / {m['steps']} certified, {law} steps "
                               f"of the fallback law; `metrics.json` " + json.dumps(
                                   {k: m[k] for k in ("settled_rms_angle_error_deg",
                                                      "rms_angle_error_deg",
                                                      "max_constraint_ratio",
                                                      "status_counts")}))
        parts.append(f"{label}: " + ", ".join(cells) + f" (worst {worst:.2f}; python-ipopt "
                     f"on its fallback law {', '.join(laws)} steps)")
    return Measured("; ".join(parts), "\n".join(details))


def _paper(name: str) -> Measured:
    from attitude_nmpc import api
    m = api.simulate(_load(name), "c-rti").metrics
    rms = " / ".join(f"{v:.3f}" for v in m["rms_angle_error_deg"])
    cell = (f"{m['certified_steps']} / {m['steps']} certified, RMS {rms} deg, "
            f"{m['solves_per_step']['mean']:.3f} QPs per step")
    return Measured(cell, "`metrics.json` " + json.dumps(
        {k: m[k] for k in ("rms_angle_error_deg", "certified_steps", "max_constraint_ratio")}))


def _hold(name: str, disturbance: tuple[float, float, float], delay: bool) -> Measured:
    from attitude_nmpc import api
    from attitude_nmpc.simulation.plant import PlantOptions
    from attitude_nmpc.simulation.scenarios import from_csv
    config = _load(name)
    scenario = from_csv(EXAMPLES / "hold.csv", config)
    m = api.simulate(config, "c-rti", scenario=scenario, steps=1500,
                     plant=PlantOptions(disturbance=disturbance, input_delay=delay)).metrics
    error = max(abs(v) for v in m["final_mean_error_deg"])
    angle = max(m["max_constraint_ratio"][k] for k in ("phi", "theta"))
    rate = max(m["max_constraint_ratio"][k] for k in ("omega_x", "omega_y"))
    violations = sum(m["constraint_violations"].values())
    cell = (f"mean error over the last 0.5 s at most {error:.1e} deg, {violations} samples "
            f"beyond a limit, max ratio angle {angle:.2f}, rate {rate:.2f}")
    return Measured(cell, "`metrics.json` " + json.dumps(
        {k: m[k] for k in ("final_mean_error_deg", "max_constraint_ratio")}))


def _campaign(name: str, runs: int, lag_ms: tuple[float, float] | None = None,
              lag_ratio: tuple[float, float] | None = None) -> Measured:
    """lag_ms: the unmodelled lag's range; lag_ratio: with [actuator], the true lag as a
    ratio of the modeled one (the campaign command's default then)."""
    from attitude_nmpc.simulation import campaign
    from attitude_nmpc.simulation.campaign_report import summary_table
    config = _load(name)
    if lag_ratio is not None:
        modeled = campaign.configured_lag(config)
        ranges = campaign.DrawRanges(lag_range=(lag_ratio[0] * modeled,
                                                lag_ratio[1] * modeled),
                                     configured_lag=modeled)
    else:
        ranges = campaign.DrawRanges() if lag_ms is None else campaign.DrawRanges(
            lag_range=(lag_ms[0] * 1e-3, lag_ms[1] * 1e-3))
    report = campaign.run_campaign(config, runs, workers=2, delay_compensation=True,
                                   ranges=ranges, progress=False)
    a = report["aggregate"]
    reasons = a["failed_by_reason"]
    offset = a["steady_state_offset_deg"]
    worst = a["worst_constraint"]
    lag = a["actuator_lag"]["largest_without_divergence_s"]
    off = a["offset_failed_by_axis"]
    cell = (f"**{a['runs_failed']} / {a['runs']} failed** (diverged {reasons['diverged']}, "
            f"beyond 1.5x a limit {reasons['limit']}, more than 1 deg off {reasons['offset']}: "
            f"on roll / pitch / yaw {off['phi']} / {off['theta']} / {off['psi']}); "
            f"p95 offset {offset['p95']:.3g} deg (p50 {offset['p50']:.3g}); worst ratio "
            f"{worst['ratio']:.3g} ({worst['bound']}); largest lag without divergence "
            + ("-" if lag is None else f"{1e3 * lag:.1f} ms"))
    margin = a["actuator_lag"].get("largest_ratio_without_divergence")
    if margin is not None:
        cell += f" ({margin:.2f}x the modeled lag: the lag margin)"
    if report["aggregate_overload"] is not None:
        over = report["aggregate_overload"]
        cell += f"; at 1.5x the disturbance bound {over['runs_failed']} / {over['runs']} failed"
    return Measured(cell, "```\n" + summary_table(report) + "\n```")


HOLD_DISTURBANCE = (8.6e-4, -8.6e-4, 3.4e-4)  # 20 % of paper.toml's torque_max, signs + - +

FIGURES = (
    FigureSpec("bench-paper", "C step, `paper.toml`, N = 5 (host)",
               "attitude-nmpc bench examples/paper.toml", lambda: _bench("paper.toml")),
    FigureSpec("bench-crazyflie", "C step, `crazyflie.toml` (its one-sample delay and its lag "
               "on the plant)", "attitude-nmpc bench examples/crazyflie.toml",
               lambda: _bench("crazyflie.toml")),
    FigureSpec("verify-paper", "C against python-rti, double, `paper`",
               "attitude-nmpc verify examples/paper.toml --precision double",
               lambda: _verify("paper.toml")),
    FigureSpec("target-paper", "Cortex-M4F (float, -O2, QEMU), `paper.toml`",
               "attitude-nmpc target-report examples/paper.toml",
               lambda: _target("paper.toml")),
    FigureSpec("paper-c-rti", "`paper` scenario, c-rti, nominal plant",
               "attitude-nmpc simulate examples/paper.toml --controller c-rti",
               lambda: _paper("paper.toml")),
    FigureSpec("jumps-paper", "`jumps` (set points every 0.5 s, yaw by 3-6 rad), nominal plant",
               "attitude-nmpc simulate examples/paper.toml --controller c-rti --scenario jumps",
               lambda: _jumps("paper.toml", delay=False)),
    FigureSpec("hold-observer", "hold 15 s under 20 % of `torque_max`, with the observer",
               "attitude-nmpc simulate examples/paper_disturbance.toml --controller c-rti "
               "--setpoints examples/hold.csv --samples 1500 --disturbance 8.6e-4,-8.6e-4,3.4e-4",
               lambda: _hold("paper_disturbance.toml", HOLD_DISTURBANCE, delay=False)),
    FigureSpec("hold-observer-delay", "the same, one-sample delay on the plant and "
               "`input_delay_steps = 1`",
               "attitude-nmpc simulate examples/paper_disturbance_delay.toml --controller c-rti "
               "--setpoints examples/hold.csv --samples 1500 --input-delay "
               "--disturbance 8.6e-4,-8.6e-4,3.4e-4",
               lambda: _hold("paper_disturbance_delay.toml", HOLD_DISTURBANCE, delay=True)),
    FigureSpec("lag-crazyflie", "`crazyflie.toml` (72 ms in the model) on the plant with "
               "a 70 ms lag and the one-sample delay, `--scenario` paper, steps, jumps",
               "attitude-nmpc simulate examples/crazyflie.toml --controller c-rti "
               "--scenario paper --actuator-lag 0.07 --input-delay",
               lambda: _lagged_scenarios("crazyflie.toml", 0.07)),
    FigureSpec("lag-crazyflie-ipopt", "settled RMS, c-rti / python-ipopt on the same augmented "
               "OCP (`crazyflie.toml` without its `[disturbance]` table, which python-ipopt "
               "refuses), the 70 ms lag, with and without the delay; roll / pitch / yaw",
               "attitude-nmpc simulate examples/crazyflie.toml --controller c-rti "
               "--scenario paper --actuator-lag 0.07 --input-delay",
               lambda: _settled_against_ipopt("crazyflie.toml", 0.07)),
    FigureSpec("verify-lag", "C against python-rti, double, `crazyflie.toml` (the lag)",
               "attitude-nmpc verify examples/crazyflie.toml --precision double",
               lambda: _verify("crazyflie.toml")),
    FigureSpec("target-lag", "Cortex-M4F (float, -O2, QEMU), `crazyflie.toml` (the "
               "firmware's plant with the lag)", "attitude-nmpc target-report "
               "examples/crazyflie.toml", lambda: _target("crazyflie.toml")),
    FigureSpec("campaign-paper", "`paper.toml`, lag 0-30 ms unmodelled",
               "attitude-nmpc campaign examples/paper.toml --runs 1000 --delay-compensation",
               lambda: _campaign("paper.toml", 1000), "campaign"),
    FigureSpec("campaign-paper-5ms", "`paper.toml`, lag 0-5 ms unmodelled",
               "attitude-nmpc campaign examples/paper.toml --runs 1000 --delay-compensation "
               "--actuator-lag-ms 0,5", lambda: _campaign("paper.toml", 1000, (0, 5)),
               "campaign"),
    FigureSpec("campaign-lag", "`crazyflie.toml` (72 ms modeled), true lag 0.5-2x the "
               "modeled (36-144 ms)", "attitude-nmpc campaign examples/crazyflie.toml "
               "--runs 1000 --delay-compensation",
               lambda: _campaign("crazyflie.toml", 1000, lag_ratio=(0.5, 2.0)), "campaign"),
    FigureSpec("campaign-paper-lag", "`paper_lag.toml` (the paper's tuning, 72 ms modeled), "
               "true lag 0.5-2x the modeled (36-144 ms)", "attitude-nmpc campaign "
               "examples/paper_lag.toml --runs 1000 --delay-compensation",
               lambda: _campaign("paper_lag.toml", 1000, lag_ratio=(0.5, 2.0)), "campaign"),
    FigureSpec("campaign-disturbance", "`paper_disturbance.toml` (the observer), no lag",
               "attitude-nmpc campaign examples/paper_disturbance.toml --runs 1000 "
               "--delay-compensation --actuator-lag-ms 0,0",
               lambda: _campaign("paper_disturbance.toml", 1000, (0, 0)), "campaign"),
    FigureSpec("campaign-flight", "`flight.toml` (a tuning for flight, §11.1), lag 0-30 ms "
               "unmodelled", "attitude-nmpc campaign examples/flight.toml --runs 1000 "
               "--delay-compensation", lambda: _campaign("flight.toml", 1000), "campaign"),
)
BLOCKS = {"figures": ("<!-- figures:begin -->", "<!-- figures:end -->"),
          "campaign": ("<!-- campaign:begin -->", "<!-- campaign:end -->")}
DETAILS_BLOCK = ("<!-- details:begin (scripts/figures.py writes this part) -->",
                 "<!-- details:end -->")


# -- the store and the tables ----------------------------------------------------------

def _commit() -> str:
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO,
                          capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO,
                           capture_output=True, text=True).stdout.strip()
    return head + ("+changes" if dirty else "")


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores"


def load_store() -> dict:
    return json.loads(STORE.read_text()) if STORE.exists() else {}


def readme_table(store: dict, table: str) -> str:
    lines = ["| what | figure | command | measured |", "|---|---|---|---|"]
    for spec in FIGURES:
        entry = store.get(spec.key)
        if entry is None or spec.table != table:
            continue
        lines.append(f"| {spec.what} | {entry['cell']} | `{spec.command}` | "
                     f"{entry['date']}, {entry['commit']} |")
    return "\n".join(lines)


def details_page(store: dict) -> str:
    lines = ["# Figures", "",
             "Written by `python3 scripts/figures.py` (do not edit this part by hand): each",
             "figure of the README's table with the output it was read from. Timings are of the",
             "machine named with them; QEMU counts instructions, not cycles. The measurements",
             "behind the defaults of docs/method.md follow, after this part.", ""]
    for spec in FIGURES:
        entry = store.get(spec.key)
        if entry is None:
            continue
        lines += [f"## {spec.what}", "", f"`{spec.command}` ({entry['date']}, commit "
                  f"{entry['commit']}, {entry['machine']})", "", entry["cell"], "",
                  entry["details"], ""]
    return "\n".join(lines)


def with_block(text: str, begin: str, end: str, content: str, where: str) -> str:
    """text with what lies between its markers begin and end replaced by content."""
    if text.count(begin) != 1 or text.count(end) != 1:
        raise SystemExit(f"{where} needs exactly one {begin} ... {end} block")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{content}\n{end}{tail}"


def write_tables(store: dict) -> None:
    # docs/figures.md: the generated page between its markers; the hand-written sections after
    # them (the measurements behind the defaults, docs/method.md) are kept as they are.
    begin, end = DETAILS_BLOCK
    old = DETAILS.read_text() if DETAILS.exists() else f"{begin}\n{end}\n"
    DETAILS.write_text(with_block(old, begin, end, details_page(store), "docs/figures.md"))
    text = README.read_text()
    for table, (begin, end) in BLOCKS.items():
        text = with_block(text, begin, end, readme_table(store, table), "README.md")
    README.write_text(text)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", help="comma-separated figure keys (see --list)")
    parser.add_argument("--list", action="store_true", help="list the figures and exit")
    parser.add_argument("--skip-campaigns", action="store_true",
                        help="leave the 1000-run campaigns out (they keep their stored figures)")
    parser.add_argument("--render", action="store_true",
                        help="only rewrite the tables from docs/figures.json")
    args = parser.parse_args(argv)
    if args.list:
        for spec in FIGURES:
            print(f"{spec.key:22s} {spec.command}")
        return 0
    store = load_store()
    if not args.render:
        keys = [s.key for s in FIGURES]
        chosen = keys if not args.only else [k.strip() for k in args.only.split(",")]
        unknown = sorted(set(chosen) - set(keys))
        if unknown:
            parser.error(f"unknown figure(s) {', '.join(unknown)}; --list shows them")
        if args.skip_campaigns:
            chosen = [s.key for s in FIGURES if s.key in chosen and s.table != "campaign"]
        commit, machine = _commit(), _machine()
        for spec in FIGURES:
            if spec.key not in chosen:
                continue
            print(f"figures: {spec.key}: {spec.command}", file=sys.stderr, flush=True)
            measured = spec.measure()
            store[spec.key] = {"cell": measured.cell, "details": measured.details,
                               "command": spec.command, "date": datetime.date.today().isoformat(),
                               "commit": commit, "machine": machine}
            STORE.write_text(json.dumps(store, indent=1) + "\n")  # nothing lost on a failure
            print(f"  {measured.cell}", file=sys.stderr, flush=True)
    write_tables(store)
    print(f"wrote {STORE.relative_to(REPO)}, {DETAILS.relative_to(REPO)} and the README's table")
    return 0


if __name__ == "__main__":
    sys.exit(main())
