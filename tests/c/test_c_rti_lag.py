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
from attitude_nmpc.simulation.scenarios import jumps, paper, steps
from attitude_nmpc.verify import lockstep_rti as lockstep

from helpers.crazyflie import text_without
from helpers.paths import CRAZYFLIE_TOML
from helpers.public_headers import RTI_LAG_PUBLIC, leaks

pytestmark = pytest.mark.slow  # C builds and whole closed loops

LAG = 0.072
# The lag's lockstep: python-rti forms the lag's QP as the C does (controllers/lag_qp.py), so what
# is left is the rounding of the few numpy products outside it (the fallback law's: 1e-16 u_max
# measured on jumps) and another CPU's libm. A difference that reached the QP's data would
# come out as about cond x eps (cond 4e6 to 4e7: 1e-10 to 1e-9 u_max), far above this bound.
LAG_LOCKSTEP_TOLERANCE = 1e-12


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    """crazyflie.toml with its lag and without its [disturbance] table."""
    path = tmp_path_factory.mktemp("lag") / "crazyflie_lag.toml"
    path.write_text(text_without()
                    + f"\n[actuator]\ntime_constant = {LAG}\n", encoding="utf-8")
    return load_config(path)


def test_the_header_keeps_the_measured_state(config):
    files = codegen_rti.render(config, "crazyflie", "double")
    assert "#define CRAZYFLIE_NX 6 " in files["crazyflie_config.h"]
    assert "#define CRAZYFLIE_NX_PREDICTION 9 " in files["crazyflie_internal.h"]
    assert "NX_PREDICTION" not in files["crazyflie_config.h"]  # not the user's
    assert "applied_torque[CRAZYFLIE_NU]" in files["crazyflie.h"]
    assert "#define NMPC_RTI_LAG 1" in files["nmpc_rti_config.h"]


def test_the_public_headers_define_only_the_public_macros(config, tmp_path):
    for name, text in codegen_rti.render(config, "crazyflie", "float").items():
        if name.endswith(".h"):
            (tmp_path / name).write_text(text)
    assert leaks(tmp_path, "crazyflie", RTI_LAG_PUBLIC) == {
        "internal macros in the public headers": [], "public macros missing": []}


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
def config_with_disturbance():
    """examples/crazyflie.toml: its lag (72 ms) and its bound (6e-4 / 6e-4 / 1e-4 N m)."""
    config = load_config(CRAZYFLIE_TOML)
    assert config.actuator.time_constant == (LAG,) * 3
    assert config.disturbance.torque_max == (6e-4, 6e-4, 1e-4)
    return config


def test_double_lockstep_with_the_lag_and_the_observer(config_with_disturbance, build_root):
    """The observer on the augmented prediction, with a 2 mm / 1 mm centre-of-mass offset's
    torque on the plant: the statuses and iterates identical, the torques and d_hat within
    LAG_LOCKSTEP_TOLERANCE u_max of python-rti's (measured 0: the same bits)."""
    config = config_with_disturbance
    pair = lockstep.LockstepPair(config, build_root)
    run_closed_loop(config, pair, paper(config), None,
                    lockstep.modeled_plant(config, (5.7e-4, -2.9e-4, 0.0)), progress=False)
    report = pair.report()
    assert report.status_mismatches == 0
    assert report.first_iterate_difference is None
    assert report.max_du_ratio <= LAG_LOCKSTEP_TOLERANCE
    assert report.max_dd_ratio <= LAG_LOCKSTEP_TOLERANCE


@pytest.mark.parametrize("scenario", [paper, steps, jumps])
def test_double_lockstep_with_the_lag(config, build_root, scenario):
    """Identical statuses and QP iterates on every step, the torques and the applied torque's
    estimates within LAG_LOCKSTEP_TOLERANCE u_max. python-rti forms the lag's QP with the C's
    kernels in the C's order (controllers/lag_qp.py), so the QPs are the same bits: measured 0 on
    paper and steps, 1e-16 u_max on jumps (the fallback law's numpy products)."""
    pair = lockstep.LockstepPair(config, build_root)
    run_closed_loop(config, pair, scenario(config), None, lockstep.modeled_plant(config),
                    progress=False)
    report = pair.report()
    assert report.steps == 1500
    assert report.status_mismatches == 0
    assert report.first_iterate_difference is None
    assert report.max_du_ratio <= LAG_LOCKSTEP_TOLERANCE
    assert report.max_dd_ratio <= LAG_LOCKSTEP_TOLERANCE


PLANT_LAG = 0.07  # s: issue 25's plant, 70 ms against the example's modeled 72 ms


@pytest.mark.parametrize("scenario_name, angle_bound", [("paper", 1.0), ("steps", 1.0),
                                                         ("jumps", 1.02)])
def test_the_lag_example_keeps_its_limits_on_the_lagged_plant(build_root, scenario_name,
                                                              angle_bound):
    """examples/crazyflie.toml (c-rti, double) on the plant with a 70 ms first-order lag
    and the one-sample delay: paper and steps within the angle and rate limits with no step
    of the fallback law, jumps within 1.02x (issue 25). Measured: angle 0.79x / 0.96x /
    0.962x, rate 0.22x / 0.65x / 0.96x, no step of the law on any (docs/method.md §12.6);
    before the stop rows jumps reached 1.34x and 1.53x."""
    from attitude_nmpc.simulation.metrics import compute_metrics
    from attitude_nmpc.simulation.scenarios import by_name
    from attitude_nmpc import statuses
    config = load_config(CRAZYFLIE_TOML)
    controller = make_controller("c-rti", config, build_root=build_root)
    trajectory = run_closed_loop(config, controller, by_name(scenario_name, config), None,
                                 PlantOptions(actuator_lag=PLANT_LAG, input_delay=True),
                                 progress=False)
    ratios = compute_metrics(trajectory, config)["max_constraint_ratio"]
    assert max(ratios["phi"], ratios["theta"]) <= angle_bound
    assert max(ratios["omega_x"], ratios["omega_y"]) <= 1.0
    if scenario_name != "jumps":
        assert statuses.FALLBACK_LAW not in set(trajectory.status.tolist())


def test_the_float_controller_follows_double_with_the_lag(build_root):
    """examples/crazyflie.toml in float (the Cortex-M4F's arithmetic) against double on the
    lagged plant, `steps` (set points up to 95 % of the angle limit): no QP fails and the
    settled roll and pitch RMS are within 0.2 deg of double's (measured 0.30 / 0.55 against
    0.32 / 0.56 deg). On the 69 ms motor plant, with the lag's QP factored in the commands,
    the float controller settled to 11.5 / 13.9 deg (-2/-2 gains), and with the multiplier
    search's Hessians formed as sums 98 QPs failed NOT_POSITIVE_DEFINITE and it settled to
    1.34 / 1.31 deg against double's 0.34 / 0.57 (docs/method.md §12.4)."""
    from attitude_nmpc.reference import qp
    from attitude_nmpc.simulation.metrics import compute_metrics
    from attitude_nmpc.simulation.scenarios import by_name
    config = load_config(CRAZYFLIE_TOML)
    settled, failed = {}, []
    for precision in ("double", "float"):
        controller = make_controller("c-rti", config, build_root=build_root,
                                     precision=precision)
        step = controller.step

        def watched(x, eta_d, step=step):
            result = step(x, eta_d)
            failed.append(result.details["qp_status"] == qp.NOT_POSITIVE_DEFINITE)
            return result
        controller.step = watched
        trajectory = run_closed_loop(config, controller, by_name("steps", config), None,
                                     PlantOptions(actuator_lag=PLANT_LAG, input_delay=True),
                                     progress=False)
        settled[precision] = compute_metrics(trajectory, config)["settled_rms_angle_error_deg"]
    assert not any(failed)
    for axis in range(2):
        assert abs(settled["float"][axis] - settled["double"][axis]) <= 0.2, settled


def test_the_lag_example_holds_level_with_the_centre_of_mass_off(build_root):
    """The 2 mm / 1 mm centre-of-mass offset (5.7e-4, 2.85e-4 N m) on the lagged plant with
    the delay, from the level rest state: no violation, the mean error over the last 0.5 s
    below 0.01 deg (issue 25; measured 1e-11 deg, the largest tilt 4.1 deg while the observer
    learns the torque). Before the rung-1 check, with the gains -25/-7, the shifted plan flew
    open loop and the tilt reached 35 deg."""
    from attitude_nmpc.simulation.metrics import compute_metrics
    from attitude_nmpc.simulation.scenarios import Scenario
    config = load_config(CRAZYFLIE_TOML)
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
