#!/usr/bin/env python3
"""Where the float C controller departs from the double one, step by step (the diagnosis of
verify --precision float with the actuator lag, docs/method.md §12.4).

The double c-rti closed loop runs `paper` on the plant its configuration expects
(lockstep_rti.modeled_plant). At every step the double controller's state (plan, working set,
multiplier, linearization, estimates: every field of the workspace's layout but the solver's
own storage) is copied into a float controller, and both step on the same measurement: the
difference of their torques is float's local error, one step's rounding, not carried over
from earlier steps. Printed per QCQP status of the double step (qp.h: 0 SOLVED, 1
MAX_ITERATIONS, 4 INEXACT, 5 PENALIZED): the steps, and the local error's median, 90th
percentile and maximum (max_i |u_float,i - u_double,i| / u_max,i). With an [actuator] table
also the median over the steps of ||g||_inf / ||T'g||_inf, the QP gradient in the commands
against the one in the applied torques (the cancellation T' makes of g's rounding).

    python3 scripts/measure_float_departure.py examples/crazyflie.toml [--steps 1500]
"""
from __future__ import annotations

import argparse
import sys
from collections import defaultdict

import numpy as np

from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.c_rti import CRtiController
from attitude_nmpc.design.procedure import design as run_design
from attitude_nmpc.problem import lag_basis
from attitude_nmpc.problem.model import build_model
from attitude_nmpc.problem.subproblem import SubproblemData
from attitude_nmpc.verify.lockstep_rti import closed_loop


def _flat_pointer(controller: CRtiController, name: str):
    """Field `name` of the workspace's layout as a flat pointer and its length (None for a
    scalar)."""
    ffi = controller.ffi
    value = getattr(controller.internal, name)
    if isinstance(value, (int, float)):
        return None, None
    item = ffi.typeof(value)
    while item.kind == "array":
        item = item.item
    return ffi.cast(f"{item.cname} *", value), ffi.sizeof(value) // ffi.sizeof(item)


def read(controller: CRtiController, name: str) -> np.ndarray:
    pointer, length = _flat_pointer(controller, name)
    return np.array([pointer[i] for i in range(length)])


def copy_state(source: CRtiController, target: CRtiController) -> None:
    """Every field of source's workspace into target's (double to float: rounded), but the
    QP solver's storage (its factors, read only by a resumed QP)."""
    for name, _ in source.ffi.typeof(source.internal[0]).fields:
        if name == "solver_storage":
            continue
        pointer, length = _flat_pointer(source, name)
        if pointer is None:
            setattr(target.internal, name, getattr(source.internal, name))
            continue
        destination, _ = _flat_pointer(target, name)
        for i in range(length):
            destination[i] = pointer[i]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("config")
    parser.add_argument("--steps", type=int, default=None, help="default: the whole scenario")
    args = parser.parse_args()
    config = load_config(args.config)
    u_max = np.array(config.constraints.torque_max, dtype=float)
    T = None
    if config.actuator is not None:
        design = run_design(config)
        model = build_model(config, design)
        T = lag_basis.for_controller(config, model, SubproblemData.from_design(config, design)).T
    trajectory = closed_loop(config, "double", args.steps)
    double, single = CRtiController(config, "double"), CRtiController(config, "float")
    errors, ratios = defaultdict(list), []
    nz = len(read(double, "plan"))
    for k in range(trajectory.steps):
        copy_state(double, single)
        a = double.step(trajectory.x_measured[k], trajectory.eta_d[k])
        b = single.step(trajectory.x_measured[k], trajectory.eta_d[k])
        errors[a.details["qp_status"]].append(float(np.max(np.abs(a.u - b.u) / u_max)))
        if T is not None and a.details["qp_status"] in (4, 5):
            g = read(double, "qp_g")[:nz]
            ratios.append(np.max(np.abs(g)) / max(np.max(np.abs(T.T @ g)), 1e-300))
    print(f"{config.name}: float's local error on `paper`, {trajectory.steps} steps")
    print("  QCQP status  steps  median    90th pct  max")
    for status in sorted(errors):
        e = np.array(errors[status])
        print(f"  {status:11d}  {len(e):5d}  {np.median(e):.2e}  {np.percentile(e, 90):.2e}  "
              f"{np.max(e):.2e}")
    if ratios:
        print(f"  ||g||_inf / ||T'g||_inf on the INEXACT and PENALIZED steps: median "
              f"{np.median(ratios):.0f}, max {np.max(ratios):.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
