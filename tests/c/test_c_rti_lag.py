"""The generated C controller with an [actuator] table (issue 25): warning-free in double and
float, the prediction state [x, tau] behind the public x[6], and in lockstep with python-rti
on a plant with the same lag (the paper and jumps scenarios)."""
import subprocess

import numpy as np
import pytest

from attitude_nmpc.build import cbuild
from attitude_nmpc.codegen import rti as codegen_rti
from attitude_nmpc.controllers.registry import make_controller
from attitude_nmpc.simulation.plant import Plant, PlantOptions
from attitude_nmpc.config import load_config
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.simulation.scenarios import jumps, paper
from attitude_nmpc.verify import lockstep_rti as lockstep

from helpers.paths import CRAZYFLIE_TOML
from helpers.rti_steps import ObservedPair, hessian_condition

pytestmark = pytest.mark.slow  # C builds and whole closed loops

LAG = 0.072
ILL_CONDITIONED = 1e-8  # cond eps of a QP whose active-set path may follow rounding


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    path = tmp_path_factory.mktemp("lag") / "crazyflie_lag.toml"
    path.write_text(CRAZYFLIE_TOML.read_text(encoding="utf-8")
                    + f"\n[actuator]\ntime_constant = {LAG}\n", encoding="utf-8")
    return load_config(path)


def test_the_header_keeps_the_measured_state(config):
    files = codegen_rti.render(config, "crazyflie", "double")
    assert "#define CRAZYFLIE_NX 6 " in files["crazyflie_config.h"]
    assert "#define CRAZYFLIE_NX_PREDICTION 9 " in files["crazyflie_config.h"]
    assert "applied_torque[CRAZYFLIE_NU]" in files["crazyflie.h"]
    assert "#define NMPC_RTI_LAG 1" in files["nmpc_rti_config.h"]


@pytest.mark.parametrize("precision", ["double", "float"])
def test_warning_free_with_the_lag(config, tmp_path, precision):
    """Every .c file compiles alone under the strict flags (any warning an error)."""
    codegen_rti.generate(config, tmp_path, "crazyflie", precision)
    for c_file in cbuild.sources(tmp_path):
        done = subprocess.run([*cbuild.compiler(), *cbuild.STRICT_FLAGS, "-O2",
                               f"-I{tmp_path}", "-c", str(c_file), "-o",
                               str(tmp_path / (c_file.stem + ".o"))],
                              capture_output=True, text=True)
        assert done.returncode == 0 and done.stderr == "", done.stderr


def test_c_rti_carries_the_applied_torque(config):
    """Through the public API (x[6]), info.applied_torque is the plant's applied torque on a
    plant with the same lag (the one-sample delay of crazyflie.toml on both)."""
    controller = make_controller("c-rti", config)
    plant = Plant(config, PlantOptions(actuator_lag=LAG, input_delay=True))
    scenario = paper(config)
    for k in range(100):
        result = controller.step(plant.measure(), scenario.eta_d(k))
        np.testing.assert_allclose(result.details["applied_torque"], plant.actuator_torque,
                                   rtol=0, atol=1e-15)
        plant.advance(result.u)


@pytest.fixture(scope="module")
def config_with_disturbance(tmp_path_factory):
    path = tmp_path_factory.mktemp("lag_d") / "crazyflie_lag_d.toml"
    path.write_text(CRAZYFLIE_TOML.read_text(encoding="utf-8")
                    + f"\n[actuator]\ntime_constant = {LAG}\n"
                    + "\n[disturbance]\ntorque_max = [6e-4, 6e-4, 1e-4]\n", encoding="utf-8")
    return load_config(path)


def test_double_lockstep_with_the_lag_and_the_observer(config_with_disturbance, build_root):
    """The observer on the augmented prediction: d_hat within 1e-12 u_max of python-rti's
    (measured 1.5e-16), the statuses and iterates identical, the torques within the
    conditioning's bound (measured 1.4e-9 u_max), with a 2 mm / 1 mm centre-of-mass offset's
    torque on the plant."""
    config = config_with_disturbance
    pair = lockstep.LockstepPair(config, build_root)
    conditions = []
    observed = ObservedPair(pair, lambda p: conditions.append(
        max(hessian_condition(s) for s in p.python.last_trace.subproblems)))
    run_closed_loop(config, observed, paper(config), None,
                    lockstep.modeled_plant(config, (5.7e-4, -2.9e-4, 0.0)), progress=False)
    report = pair.report()
    assert report.status_mismatches == 0
    assert report.first_iterate_difference is None
    bounds = np.maximum(lockstep.DOUBLE_TOLERANCE, np.array(conditions) * np.finfo(float).eps)
    du = np.array([c.du_ratio for c in report.comparisons])
    assert np.all(du <= bounds), (int(np.argmax(du / bounds)), float(np.max(du / bounds)))
    assert report.max_dd_ratio <= 1e-12


@pytest.mark.parametrize("scenario", [paper, jumps])
def test_double_lockstep_with_the_lag(config, build_root, scenario):
    """Identical statuses and QP iterates on every step, the torques within
    max(DOUBLE_TOLERANCE, cond * eps) of u_max, cond that of the step's QP Hessian (as on the
    nominal jump profile, test_c_rti_lockstep.py): the lag's terminal set is stiff in the
    torque's direction (cond 4e6 median, up to 3e7 on paper, against 9e5 without the lag).
    Measured: paper 8.7e-10 u_max at most (3.8e-10 on certified steps), jumps 2.6e-9 (0.07
    of its bound). The applied torque's estimates agree to rounding (the C estimate is reset
    to python-rti's every step, like the torque in flight: lockstep_rti.LockstepPair). The
    `steps` scenario is left out: its least-violation plans diverge between C and Python
    after step ~650 with or without the lag (examples/crazyflie.toml alone: 0.95 u_max at
    step 657), a chaotic closed loop on QPs of cond 1e8 and more."""
    pair = lockstep.LockstepPair(config, build_root)
    conditions = []
    observed = ObservedPair(pair, lambda p: conditions.append(
        max(hessian_condition(s) for s in p.python.last_trace.subproblems)))
    run_closed_loop(config, observed, scenario(config), None, lockstep.modeled_plant(config),
                    progress=False)
    report = pair.report()
    assert report.steps == 1500
    assert report.status_mismatches == 0
    bounds = np.maximum(lockstep.DOUBLE_TOLERANCE, np.array(conditions) * np.finfo(float).eps)
    # The QP iterates are identical except on a QP so ill-conditioned (cond eps > 1e-8,
    # cond > 4.5e7) that the active-set method's choice between nearly tied constraints
    # follows the last bits: jumps, step 1147 (cond 6.4e8), 2 iterations against 1, the
    # same status and torque (5.7e-17 u_max), since the lag-aware fallback law's run.
    differing = [c.step for c in report.comparisons if c.iterate_difference is not None]
    assert all(bounds[k] > ILL_CONDITIONED for k in differing), (
        [(k, bounds[k]) for k in differing])
    assert len(differing) <= 1
    du = np.array([c.du_ratio for c in report.comparisons])
    assert np.all(du <= bounds), (int(np.argmax(du / bounds)), float(np.max(du / bounds)))
    assert report.max_dd_ratio <= 1e-12


PLANT_LAG = 0.07  # s: issue 25's plant, 70 ms against the example's modeled 72 ms


@pytest.mark.parametrize("scenario_name, angle_bound", [("paper", 1.0), ("steps", 1.0),
                                                         ("jumps", 1.02)])
def test_the_lag_example_keeps_its_limits_on_the_lagged_plant(build_root, scenario_name,
                                                              angle_bound):
    """examples/crazyflie_lag.toml (c-rti, double) on the plant with a 70 ms first-order lag
    and the one-sample delay: paper and steps within the angle and rate limits with no step
    of the fallback law, jumps within 1.02x (issue 25). Measured: angle 0.79x / 0.96x /
    0.962x, rate 0.22x / 0.65x / 0.96x, no step of the law on any (docs/method.md §12.6);
    before the stop rows jumps reached 1.34x and 1.53x."""
    from attitude_nmpc.simulation.metrics import compute_metrics
    from attitude_nmpc.simulation.scenarios import by_name
    from attitude_nmpc import statuses
    from helpers.paths import EXAMPLES
    config = load_config(EXAMPLES / "crazyflie_lag.toml")
    controller = make_controller("c-rti", config, build_root=build_root)
    trajectory = run_closed_loop(config, controller, by_name(scenario_name, config), None,
                                 PlantOptions(actuator_lag=PLANT_LAG, input_delay=True),
                                 progress=False)
    ratios = compute_metrics(trajectory, config)["max_constraint_ratio"]
    assert max(ratios["phi"], ratios["theta"]) <= angle_bound
    assert max(ratios["omega_x"], ratios["omega_y"]) <= 1.0
    if scenario_name != "jumps":
        assert statuses.FALLBACK_LAW not in set(trajectory.status.tolist())


def test_the_lag_example_holds_level_with_the_centre_of_mass_off(build_root):
    """The 2 mm / 1 mm centre-of-mass offset (5.7e-4, 2.85e-4 N m) on the lagged plant with
    the delay, from the level rest state: no violation, the mean error over the last 0.5 s
    below 0.01 deg (issue 25; measured 1e-11 deg, the largest tilt 4.1 deg while the observer
    learns the torque). Before the rung-1 check, with the gains -25/-7, the shifted plan flew
    open loop and the tilt reached 35 deg."""
    from attitude_nmpc.simulation.metrics import compute_metrics
    from attitude_nmpc.simulation.scenarios import Scenario
    from helpers.paths import EXAMPLES
    config = load_config(EXAMPLES / "crazyflie_lag.toml")
    controller = make_controller("c-rti", config, build_root=build_root)
    level = Scenario("level", config.controller.sample_time, np.array([0.0]),
                     np.zeros((1, 3)), 1500)
    trajectory = run_closed_loop(config, controller, level, None,
                                 PlantOptions(actuator_lag=PLANT_LAG, input_delay=True,
                                              disturbance=(5.7e-4, 2.85e-4, 0.0)),
                                 progress=False)
    metrics = compute_metrics(trajectory, config)
    assert all(n == 0 for n in metrics["constraint_violations"].values())
    error = np.degrees(np.mean(trajectory.eta[-50:] - trajectory.eta_d[-50:], axis=0))
    assert np.max(np.abs(error)) <= 0.01
