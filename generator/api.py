"""attitude-nmpc from Python: the pipeline's stages as functions, for notebooks and scripts.

    from attitude_nmpc import api
    config = api.load_config("examples/paper.toml")
    d = api.design(config)                              # Procedure 1 (a frozen Design)
    certification = api.certify(config, d)              # every certificate, with margins
    files = api.generate(config, "out/paper_quad")      # the C controller (refused if uncertified)
    library = api.build("out/paper_quad")               # a shared library of it, for cffi
    run = api.simulate(config, "c-rti")                 # a closed loop: trajectory and metrics
    report = api.campaign(config, runs=20)              # Monte Carlo robustness runs

Each function takes the previous stage's frozen dataclass (or a Config) and returns its own;
the command line (attitude-nmpc ...) is a thin layer over the same functions.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from attitude_nmpc import backends
from attitude_nmpc.build import cbuild
from attitude_nmpc.codegen.rti import GenerateError
from attitude_nmpc.config import Config, load_config
from attitude_nmpc.controllers.registry import make_controller
from attitude_nmpc.design import procedure
from attitude_nmpc.design.certificates import Certification, certify as _certify
from attitude_nmpc.design.generation_checks import refusals as _refusals
from attitude_nmpc.design.procedure import Design
from attitude_nmpc.design.estimator import with_estimator
from attitude_nmpc.problem.model import build_model
from attitude_nmpc.simulation.campaign import run_campaign
from attitude_nmpc.simulation.campaign_replay import Replayed, replay_run
from attitude_nmpc.simulation.closed_loop import Trajectory, run_closed_loop
from attitude_nmpc.simulation.metrics import compute_metrics
from attitude_nmpc.simulation.plant import PlantOptions
from attitude_nmpc.simulation.scenarios import Scenario, by_name

__all__ = ["load_config", "design", "certify", "refusals", "generate", "build", "simulate",
           "campaign", "replay_campaign_run", "Simulation"]


def design(config: Config) -> Design:
    """Procedure 1 for config and, with a [disturbance] table, the disturbance observer
    designed and certified on the prediction model (Design.estimator)."""
    return with_estimator(config, procedure.design(config), build_model)


def certify(config: Config, d: Design | None = None, **sampling) -> Certification:
    """Every certificate of the design d of config (designed here if None), continuous time
    and sampled data; `sampling` takes `samples` and `seed` of the terminal-set sample."""
    d = design(config) if d is None else d
    return _certify(config, d, build_model(config, d), **sampling)


def refusals(config: Config, d: Design | None = None) -> list[str]:
    """Why `generate` would refuse this design without force (empty: it is certified)."""
    d = design(config) if d is None else d
    return _refusals(config, d, build_model(config, d))


def generate(config: Config, out_dir, *, backend: str = backends.DEFAULT,
             precision: str = "double", name: str | None = None,
             force: bool = False) -> list[Path]:
    """Write the C controller of config into out_dir (see `attitude-nmpc generate --help`);
    returns the files written. An uncertified design raises GenerateError unless force."""
    if backend not in backends.BACKENDS:
        raise GenerateError(f"unknown backend {backend!r}; choose one of "
                            f"{', '.join(backends.BACKENDS)}")
    reasons = [] if force else refusals(config)
    if reasons:
        raise GenerateError(f"{config.name} is not certified: " + "; ".join(reasons))
    generate_files = backends.BACKENDS[backend].function("generate")
    return generate_files(config, Path(out_dir), name, precision)


def build(controller_dir, *, name: str | None = None, build_root=None) -> Path:
    """Compile a generated RTI controller folder into a shared library (cached by the hash
    of its sources; build_root: where, default a folder under the system's temp dir);
    returns its path. name: the library's name (default: the folder's name)."""
    controller_dir = Path(controller_dir)
    return cbuild.build(controller_dir, name or controller_dir.name, build_root=build_root)


@dataclass(frozen=True)
class Simulation:
    """A closed loop: what happened every sample, and its figures (metrics.json)."""
    trajectory: Trajectory
    metrics: dict


def simulate(config: Config, controller: str = "python-rti",
             scenario: str | Scenario = "paper", steps: int | None = None,
             plant: PlantOptions = PlantOptions(), motors=None,
             **controller_options) -> Simulation:
    """Run a controller (registry names: python-rti, python-ipopt, c-rti, c-ipopt, ctc, pid;
    controller_options such as precision="float" for c-rti) on a scenario (a name of
    `simulate --scenario`, or a Scenario) against the plant simulator; motors: a
    simulation.motor_plant.MotorOptions for the motor-level plant (`--plant motors`)."""
    scenario = by_name(scenario, config, steps) if isinstance(scenario, str) else scenario
    trajectory = run_closed_loop(config, make_controller(controller, config,
                                                         **controller_options),
                                 scenario, steps, plant, motors=motors)
    return Simulation(trajectory, compute_metrics(trajectory, config))


def campaign(config: Config, runs: int, **options) -> dict:
    """Monte Carlo robustness runs of the generated C controller (the report of
    `attitude-nmpc campaign`); options as simulation.campaign.run_campaign takes them
    (seed, steps, workers, precision, delay_compensation, progress, ...)."""
    return run_campaign(config, runs, **options)


def replay_campaign_run(config: Config, index: int, **options) -> Replayed:
    """Run `index` of the campaign of these options flown again alone: its result (its
    entry of campaign.json's runs_detail) and its Trajectory (`attitude-nmpc campaign
    --replay-run I`); options as simulation.campaign_replay.replay_run takes them (seed,
    steps, precision, delay_compensation, ranges, ...)."""
    return replay_run(config, index, **options)
