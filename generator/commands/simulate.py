"""`attitude-nmpc simulate`: run a controller in closed loop with the simulated vehicle."""
from __future__ import annotations

import sys
from pathlib import Path

from attitude_nmpc.simulation.closed_loop import ClosedLoopError, run_closed_loop
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.registry import (ControllerUnavailable, controller_names,
                                                make_controller)
from attitude_nmpc.simulation.metrics import compute_metrics, summary, write_metrics
from attitude_nmpc.simulation.plant import PlantOptions
from attitude_nmpc.simulation.scenarios import SCENARIO_NAMES, SetpointError, by_name, from_csv
from attitude_nmpc.simulation.trajectory_io import write_trajectory
from attitude_nmpc.commands.outcome import EXIT_OK, error, failed
from attitude_nmpc.commands.arguments import (add_motor_arguments, add_samples_option,
                                              config_command, motor_options, nonnegative_number,
                                              number_triple, positive_number,
                                              positive_triple)


DESCRIPTION = """\
Run a controller in closed loop with the simulated vehicle (the rigid body (1)-(2), integrated
independently of the controller's model) through a scenario of set points, from the level rest
state. Prints a summary; with --out, writes trajectory.csv and metrics.json there (and the
figures of the paper's Figs. 1-4 and a Table-2-style timing summary with --plot)."""

EPILOG = """\
set-point file (--setpoints): a CSV with the header t,phi_d,theta_d,psi_d (seconds, radians);
each row holds from its t until the next row, the first t is 0, t strictly increases, and
|phi_d|, |theta_d| stay below the angle limit. The last row holds for 1 s unless --samples says
otherwise.
exit status: 0 done, 1 the run failed (the steps before the failure are written to --out),
2 bad configuration, set-point file, option or output directory."""


def add_parser(subparsers) -> None:
    p = config_command(subparsers, "simulate",
                       "run a controller in closed loop with the simulated vehicle",
                       DESCRIPTION, EPILOG, raw_description=True)
    p.add_argument("--controller", required=True, choices=controller_names(),
                   help="python-ipopt: the paper's full NLP solved by IPOPT every step; "
                        "python-rti: the SQP-RTI reference in Python; c-rti: the generated C "
                        "controller through cffi; ctc: the saturated computed-torque law (7)-(8); "
                        "pid: the Crazyflie firmware's cascaded attitude and rate PID in its "
                        "1 kHz loop (--plant motors)")
    source = p.add_mutually_exclusive_group()
    source.add_argument("--scenario", choices=SCENARIO_NAMES,
                        help="built-in set points (default: paper): paper = a smooth reference "
                             "within 80%% of the angle limit, held for 0.1 s, 15 s (Fig. 1); "
                             "steps = set-point jumps up to nearly the full angle range, 15 s; "
                             "jumps = every 0.5 s, roll/pitch to 95%% of the limit and yaw by "
                             "3-6 rad together, 15 s")
    source.add_argument("--setpoints", metavar="FILE",
                        help="set points from a CSV file (format below) instead of a scenario")
    add_samples_option(p, help="number of samples to run (default: the scenario's length, "
                                "1500 for paper, steps and jumps)")
    p.add_argument("--out", metavar="DIR",
                   help="write trajectory.csv and metrics.json into DIR (created if needed)")
    p.add_argument("--plot", action="store_true",
                   help="also write PNG figures (angles, eps, rates, torques, controller) and "
                        "timing.txt into --out")
    p.add_argument("--precision", choices=("double", "float"),
                   help="arithmetic of the generated C controller (c-rti only; default double)")
    plant = p.add_argument_group("simulated vehicle")
    add_motor_arguments(plant)
    inertia = plant.add_mutually_exclusive_group()
    inertia.add_argument("--inertia-mismatch", type=positive_number, nargs=3,
                         metavar=("FX", "FY", "FZ"), default=(1.0, 1.0, 1.0),
                         help="the true inertia is diag(FX Jx, FY Jy, FZ Jz) while the "
                              "controller uses J of the configuration (default: 1 1 1)")
    inertia.add_argument("--plant-inertia-scale", type=positive_triple, metavar="FX,FY,FZ",
                         dest="inertia_mismatch", help="the same as --inertia-mismatch, "
                         "comma-separated")
    plant.add_argument("--disturbance", type=number_triple, metavar="DX,DY,DZ",
                       default=(0.0, 0.0, 0.0),
                       help="a constant body torque on the vehicle, N m, added to the "
                            "controller's (default: 0,0,0); a controller with a "
                            "[disturbance] table estimates it")
    plant.add_argument("--gyro-noise", type=nonnegative_number, metavar="STD", default=0.0,
                       help="standard deviation of the gyro (body rate) noise, rad/s "
                            "(default: 0)")
    plant.add_argument("--angle-noise", type=nonnegative_number, metavar="STD", default=0.0,
                       help="standard deviation of the Euler angle noise, rad (default: 0)")
    plant.add_argument("--input-delay", action="store_true",
                       help="apply each torque one sample late (zero during the first sample)")
    plant.add_argument("--actuator-lag", type=nonnegative_number, metavar="SECONDS",
                       default=0.0,
                       help="time constant of a first-order lag from the commanded to the "
                            "applied torque on the simulated vehicle, s (default: 0, none; "
                            "the controller models it only with an [actuator] table)")
    plant.add_argument("--seed", type=int, metavar="N", default=0,
                       help="seed of the measurement noise (default: 0)")
    p.set_defaults(run=run)


def run(args) -> int:
    if args.plot and not args.out:
        return error("simulate", "--plot needs --out DIR (the figures are written there)")
    config = load_config(args.config)  # a ConfigError is reported by the CLI (exit 2)
    try:
        motors = motor_options(args, config)
    except ValueError as exc:
        return error("simulate", str(exc))
    if args.controller == "pid" and args.input_delay:
        return error("simulate", "--input-delay is the NMPC task's one-sample delay; the pid "
                                 "controller runs in the firmware's loop without it")
    options = PlantOptions(inertia_mismatch=tuple(args.inertia_mismatch),
                           gyro_noise=args.gyro_noise, angle_noise=args.angle_noise,
                           input_delay=args.input_delay, seed=args.seed,
                           disturbance=args.disturbance, actuator_lag=args.actuator_lag)
    try:
        scenario = (from_csv(args.setpoints, config) if args.setpoints else
                    by_name(args.scenario or "paper", config, args.samples))
    except SetpointError as exc:
        return error("simulate", f"bad set-point file: {exc}")
    controller_options = {"precision": args.precision} if args.precision else {}
    try:
        controller = make_controller(args.controller, config, **controller_options)
    except ControllerUnavailable as exc:
        return error("simulate", str(exc))
    out = Path(args.out) if args.out else None
    if out is not None:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            return error("simulate",
                         f"cannot create the output directory {out}: {exc.strerror}")

    try:
        trajectory = run_closed_loop(config, controller, scenario, args.samples, options,
                                     motors=motors)
    except ClosedLoopError as exc:
        if out is not None and exc.trajectory.steps:
            path = write_trajectory(exc.trajectory, out)
            print(f"the {exc.trajectory.steps} steps before the failure are in {path}",
                  file=sys.stderr)
        return failed("simulate", f"the run stopped at {exc}")

    metrics = compute_metrics(trajectory, config)
    print(summary(metrics))
    if out is not None:
        written = [write_trajectory(trajectory, out), write_metrics(metrics, out)]
        if args.plot:
            # matplotlib only when figures are asked for
            from attitude_nmpc.simulation.plots import write_figures
            written += write_figures(trajectory, config, metrics, out)
        print("wrote " + ", ".join(str(p) for p in written))
    return EXIT_OK
