"""`attitude-nmpc design CONFIG [--json]`: Procedure 1 and its certificates, with a
[disturbance] table the torque left for control and the disturbance estimator, and the
step's work budget with the instruction envelope it implies.

Exit status: 0 when every certificate holds, 1 when one fails, 2 for a bad configuration
(a ConfigError, reported by cli.main).
"""
from __future__ import annotations

import json
import math
import sys
from dataclasses import asdict

import numpy as np

from attitude_nmpc import api
from attitude_nmpc.commands.arguments import config_command
from attitude_nmpc.design.certificates import Certification
from attitude_nmpc.commands.outcome import EXIT_FAILED, EXIT_OK
from attitude_nmpc.config import AXIS_SHARES, derive_torque_boxes, load_config
from attitude_nmpc.design import torque_boxes
from attitude_nmpc.design.procedure import Design
from attitude_nmpc.problem import work_budget
from attitude_nmpc.design.estimator import DisturbanceEstimator, Worst


# Set points of the report's eps (33) table, as fractions of the angle limit.
SET_POINT_FRACTIONS = (0.0, 0.5, 0.9)


def add_parser(subparsers) -> None:
    parser = config_command(
        subparsers, "design", "run Procedure 1 and check its certificates",
        "Compute the offline design of Procedure 1 (Table 1 quantities) and check the "
        "stability certificates, in continuous time and for the sampled controller. Exit 0 "
        "when all hold, 1 when one fails.")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object instead of the readable report")
    parser.set_defaults(run=run)


def run(args) -> int:
    config = load_config(args.config)
    d = api.design(config)
    certification = api.certify(config, d)
    envelope = work_budget.envelope(config)
    if args.json:
        document = {**design_json(d, certification), "work_budget": work_budget_json(envelope)}
        if config.motors is not None:
            document["motors"] = motors_json(config)
        print(json.dumps(document, indent=2))
    else:
        report = design_report(config.name, config.source, d, certification)
        if config.motors is not None:  # the derivation of the torque boxes, after the title
            title, rest = report.split("\n", 1)
            report = "\n".join([title, "", *torque_boxes.report_lines(
                config.motors, derive_torque_boxes(config.motors),
                config.constraints.torque_max), rest])
        print(report)
        print(work_budget_report(envelope))
    warning = work_budget.warning(config)
    if warning:
        print(f"attitude-nmpc design: warning: {warning}", file=sys.stderr)
    return EXIT_OK if certification.all_hold else EXIT_FAILED


def motors_json(config) -> dict:
    """The "motors" entry of --json (with a [motors] table): the torque boxes' derivation."""
    b = derive_torque_boxes(config.motors)
    return {"lever": b.lever, "hover_thrust": b.hover_thrust, "headroom": b.headroom,
            "usable": b.usable, "axis_shares": list(AXIS_SHARES),
            "thrust_per_axis": list(b.thrust_per_axis), "deliverable": list(b.exact),
            "boxes": list(b.boxes), "torque_max": list(config.constraints.torque_max)}


def eps_terms(d: Design, eta_d) -> dict[str, float]:
    """The three terms of (33) for a set point; eps is their minimum."""
    room = d.angle_max - max(abs(eta_d[0]), abs(eta_d[1]))
    return {"eps_max": d.eps_max, "angle": room, "rate": d.eps_rate_bound}


def _set_points(d: Design):
    return [(f * d.angle_max, 0.0, 0.0) for f in SET_POINT_FRACTIONS]


def _number(value: float):
    """A JSON number; null for a value that is not finite (JSON has no NaN)."""
    value = float(value)
    return value if math.isfinite(value) else None


def _matrix(a) -> list:
    return [[_number(v) for v in row] for row in np.atleast_2d(a)]


def _vector(a) -> list:
    return [_number(v) for v in np.ravel(a)]


def _worst_json(worst: Worst) -> dict:
    return {"value": _number(worst.value), "x": _vector(worst.at.x),
            "net_torque": _vector(worst.at.net_torque)}


def disturbance_json(d: Design) -> dict:
    """The "disturbance" entry of --json (with a [disturbance] table)."""
    e = d.estimator
    return {
        "torque_max": _vector(e.bound),
        "control_torque_max": _vector(d.control_torque_max),
        "estimator": {
            "bandwidth": _number(e.bandwidth),
            "pole": _number(e.pole),
            "gain": _matrix(e.gain),
            "set_point_spectral_radius": _worst_json(e.set_point_spectral_radius),
            "spectral_radius": _worst_json(e.spectral_radius),
            "contraction": _worst_json(e.contraction),
            "grid_points": e.grid_points,
        },
    }


def design_json(d: Design, certification: Certification) -> dict:
    """The --json object. Keys C, M, eps_max, L, K, Q, P, R_star, R, certificates are a
    contract; the others are extras ("disturbance" only with a [disturbance] table)."""
    extras = {} if d.estimator is None else {"disturbance": disturbance_json(d)}
    return {
        "C": _vector(d.C),
        "M": _vector(d.M),
        "eps_max": _number(d.eps_max),
        "L": _number(d.L),
        "K": _matrix(d.K),
        "Q": _matrix(d.Q),
        "P": _matrix(d.P),
        "R_star": _matrix(d.R_star),
        "R": _matrix(d.R),
        "certificates": {c.name: {"holds": c.holds, "margin": _number(c.margin)}
                         for c in certification.certificates},
        "all_hold": certification.all_hold,
        "terminal_weight": d.terminal_weight,
        "terminal_weight_scale": _number(d.terminal_weight_scale),
        "P_continuous": _matrix(d.P_continuous),
        "P_discrete": _matrix(d.P_discrete),
        "S": _matrix(d.S),
        "eps_rate_bound": _number(d.eps_rate_bound),
        "sampled_decrease_by_terminal_weight": {
            weight: {"holds": c.holds, "margin": _number(c.margin)}
            for weight, c in certification.sampled_decrease_by_weight.items()},
        "eps_at_set_points": [{"eta_d": list(eta_d), "eps": _number(d.eps(eta_d))}
                              for eta_d in _set_points(d)],
        "samples": certification.samples,
        "seed": certification.seed,
        **extras,
    }


def _format_matrix(a, indent: str) -> str:
    # + 0.0 turns the solvers' signed zeros into plain zeros.
    rows = [" ".join(f"{v + 0.0: .4e}" for v in row) for row in np.atleast_2d(a)]
    return "\n".join(indent + "[" + row + " ]" for row in rows)


def _format_vector(a) -> str:
    return " ".join(f"{v:.5g}" for v in a)


def _format_worst(worst: Worst) -> str:
    x = worst.at.x
    return (f"{worst.value:.5f} (margin {1.0 - worst.value:.3e}) at phi = "
            f"{np.degrees(x[0]):.2f} deg, theta = {np.degrees(x[1]):.2f} deg, eta_dot = "
            f"[{_format_vector(x[3:])}] rad/s, net torque = "
            f"[{_format_vector(worst.at.net_torque)}] N m")


def estimator_report(e: DisturbanceEstimator, indent: str) -> list[str]:
    """The lines on the disturbance estimator: its law, gain and certificate."""
    return [
        "Disturbance estimator (estimator.py): d_hat = clamp(d_hat- + K_o (eta_dot - "
        "RK4(x-, u- + d_hat-)[3:6]), -d_max, d_max)",
        f"  bandwidth {e.bandwidth:g} rad/s: error eigenvalue at the level hover "
        f"exp(-bandwidth delta) = {e.pole:.5f}",
        "  K_o (N m per rad/s)", _format_matrix(e.gain, indent),
        f"  worst spectral radius of I - K_o G ({e.grid_points} grid points of the envelope: "
        "|phi|, |theta| <= angle_max, |omega_i| <= rate_max, |u + d| <= torque_max + d_max)",
        f"    at the set points    {_format_worst(e.set_point_spectral_radius)}",
        f"    over the envelope    {_format_worst(e.spectral_radius)}",
        f"  worst ||I - K_o G||_2  {_format_worst(e.contraction)}", ""]


def work_budget_json(e: work_budget.Envelope) -> dict:
    """The step's work budget and its instruction envelope (docs/method.md §8.11)."""
    return {"setting": e.setting, "max_work": e.max_work if e.instructions is not None else None,
            "work_linearization": e.work_linearization, "charges": asdict(e.charges),
            "prepare_instructions": e.prepare, "feedback_fixed_instructions": e.feedback_fixed,
            "instructions_per_unit": e.instructions_per_unit,
            "envelope_instructions": e.instructions}


def work_budget_report(e: work_budget.Envelope) -> str:
    """The lines on the step's work budget: the budget chosen, its envelope, the charges."""
    c = e.charges
    return "\n".join([
        "",
        "Work budget of a step ([rti] max_work, docs/method.md §8.11)",
        f"  {e.summary()}",
        f"  charges (units): QP {c.qp}, at a multiplier +{c.hessian}, per warm-start "
        f"constraint {c.warm_start}, iteration {c.iteration}, resumed QP {c.resume}, "
        f"multiplier step {c.model}, held or released constraint {c.change}, "
        f"relinearization {e.work_linearization}"])


def design_report(name: str, source: str | None, d: Design, cert: Certification) -> str:
    """The readable report: Table 1 quantities, certificates, eps (33) at a few set points,
    and with a [disturbance] table the torque left for control and the estimator."""
    indent = " " * 6
    lines = [f"attitude-nmpc design: {name}" + (f" ({source})" if source else ""), ""]
    if d.estimator is not None:
        lines += [f"Disturbance bound d_max = [{_format_vector(d.estimator.bound)}] N m: "
                  "Procedure 1 runs on the torque left for control,",
                  f"  torque_max - d_max = [{_format_vector(d.control_torque_max)}] N m "
                  "(u_e = -d_hat at the set point; the CTC terminal law cancels d_hat)", ""]
    if d.lag is not None:
        lines += [f"Actuator lag T = [{_format_vector(d.lag.time_constant)}] s in the state "
                  "[eta, eta_dot, tau] (docs/method.md §12): the terminal law is the CTC law",
                  "  extended through the lag, S, R* and P are 9 x 9 (the set and weight in "
                  "D(eta_d) (x - x_e)), and eps_max is",
                  "  the lag's torque term (§12.2) instead of (20); C, M and L are the "
                  "paper's, unused", ""]
    lines += ["Procedure 1 (SI units; Table 1 as corrected in docs/method.md §6)",
             f"  C (18)        {_format_vector(d.C)}",
             f"  M (19)        {_format_vector(d.M)}",
             f"  eps_max {'(lag)' if d.lag is not None else '(20) '} {d.eps_max:.5g}",
             f"  L (23)        {d.L:.5g}",
             "  K (29)", _format_matrix(d.K, indent),
             f"  Q (11)        diag {' '.join(f'{v:g}' for v in np.diag(d.Q))}",
             f"  R (11)        diag {' '.join(f'{v:g}' for v in np.diag(d.R))}",
             "  R* (38)", _format_matrix(d.R_star, indent),
             "  P continuous (37)", _format_matrix(d.P_continuous, indent),
             "  P discrete (docs/method.md §7)", _format_matrix(d.P_discrete, indent),
             f"  terminal weight in use: {d.terminal_weight} P"
             + (f" x {d.terminal_weight_scale:g} (terminal_weight_scale)"
                if d.terminal_weight_scale != 1 else ""), ""]

    lines.append("Terminal set radius eps (33) = min(eps_max, angle room, rate term), with "
                 f"eps_max = {d.eps_max:.5g}, rate term = {d.eps_rate_bound:.5g}")
    for eta_d in _set_points(d):
        terms = eps_terms(d, eta_d)
        binding = min(terms, key=terms.get)
        lines.append(f"  phi_d = {np.degrees(eta_d[0]):6.2f} deg: eps = {d.eps(eta_d):.5g}"
                     f"  ({binding} term binds)")
    lines.append("")
    if d.estimator is not None:
        lines += estimator_report(d.estimator, indent)

    lines.append(f"Certificates ({cert.samples} sampled points of X_f, seed {cert.seed}; "
                 "margin >= 0 holds)")
    width = max(len(c.name) for c in cert.certificates)
    for c in cert.certificates:
        verdict = "PASS" if c.holds else "FAIL"
        lines.append(f"  {verdict}  {c.name:<{width}}  {c.margin: .3e}  {c.description}")
    lines.append("  sampled decrease for each terminal weight (margin per ||x - x_e||^2):")
    for weight, c in cert.sampled_decrease_by_weight.items():
        verdict = "PASS" if c.holds else "FAIL"
        lines.append(f"    {verdict}  {weight:<10}  {c.margin: .3e}")
    lines.append("")
    lines.append("all certificates hold" if cert.all_hold else
                 "FAILED: " + ", ".join(c.name for c in cert.certificates if not c.holds))
    return "\n".join(lines)
