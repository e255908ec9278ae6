"""The prediction model with the actuator lag ([actuator] table): the exact lag over the held
sample, RK4 for the rigid body like the plant, the terminal ingredients' linearization, the
certificates, and python-rti's estimate of the applied torque."""
from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.python_rti import PythonRtiController
from attitude_nmpc.design.certificates import certify
from attitude_nmpc.design.procedure import design
from attitude_nmpc.problem.model import NX_LAG, as_array, build_model
from attitude_nmpc.simulation.plant import Plant, PlantOptions, integrate_sample
from attitude_nmpc.simulation.scenarios import by_name

from helpers.crazyflie import lag_free_text, text_without
from helpers.paths import CRAZYFLIE_TOML, PAPER_TOML

LAG = 0.072


def lagged(tmp_path, source, time_constant=LAG, name="lagged.toml"):
    """source with [actuator] time_constant (and without its own [actuator], [disturbance])."""
    path = tmp_path / name
    path.write_text(text_without(source=source)
                    + f"\n[actuator]\ntime_constant = {time_constant!r}\n", encoding="utf-8")
    return load_config(path)


@pytest.fixture(scope="module")
def crazyflie_lag(tmp_path_factory):
    """crazyflie.toml's vehicle with the lag and the terminal gains -2/-2 (the lag's mechanics
    and the figures below were measured with them; the example's own -25/-7 are tested on the
    lagged plant in tests/c/test_c_rti_lag.py)."""
    path = tmp_path_factory.mktemp("lag") / "lagged.toml"
    path.write_text(lag_free_text() + f"\n[actuator]\ntime_constant = {LAG!r}\n",
                    encoding="utf-8")
    return load_config(path)


def test_the_lag_is_exact_over_the_held_sample(crazyflie_lag):
    model = build_model(crazyflie_lag, design(crazyflie_lag))
    assert model.nx == NX_LAG
    x = np.array([0.1, -0.05, 0.3, 0.4, -0.2, 0.1, 1e-3, -5e-4, 1e-4])
    u = np.array([-1.5e-3, 1.2e-3, -2e-4])
    a = math.exp(-crazyflie_lag.controller.sample_time / LAG)
    tau_next = as_array(model.rk4(x, u))[6:]
    # a tau + (1 - a) u: a few roundings of numbers of 1e-3
    np.testing.assert_allclose(tau_next, a * x[6:] + (1 - a) * u, rtol=0, atol=1e-18)


def _one_sample_error(config, delta):
    """The model's error over one sample of delta against the plant's integration of the
    same lagged torque (400 substeps: a reference)."""
    config = config.with_changes(sample_time=delta)
    model = build_model(config, design(config))
    eta, omega = np.array([0.1, -0.05, 0.3]), np.array([0.5, -0.3, 0.2])
    tau0, u = np.array([1e-3, -5e-4, 1e-4]), np.array([-1.5e-3, 1.2e-3, -2e-4])
    reference = integrate_sample(np.concatenate([eta, omega]), u, config.vehicle.inertia,
                                 delta, 400, tau0, LAG)
    rate = as_array(model.eta_dot_from_rates(eta, omega))
    predicted = as_array(model.rk4(np.concatenate([eta, rate, tau0]), u))
    true_rate = as_array(model.eta_dot_from_rates(reference[:3], reference[3:]))
    return max(np.max(np.abs(predicted[:3] - reference[:3])),
               np.max(np.abs(predicted[3:6] - true_rate)))


def test_the_rigid_body_sees_the_plants_torque(crazyflie_lag):
    """The model integrates the plant's lagged torque to RK4's order: its one-sample error
    falls as delta^5 (by 32 when delta halves; 16 accepted). A torque evaluated at the wrong
    stage times (held, or the lag's Euler step) would leave an O(delta^2) or O(delta^3) error:
    a ratio of 4 to 8."""
    ratio = (_one_sample_error(crazyflie_lag, 0.01)
             / _one_sample_error(crazyflie_lag, 0.005))
    assert ratio > 16


@pytest.mark.parametrize("source, time_constant", [(CRAZYFLIE_TOML, LAG),
                                                   (PAPER_TOML, 0.03)])
def test_the_terminal_linearization_is_the_models(tmp_path, source, time_constant):
    """design/lag_terminal.py writes the closed loop at the level set point per axis; it is
    the CasADi model's Jacobian there (both exact: agreement to rounding)."""
    config = lagged(tmp_path, source, time_constant)
    d = design(config)
    model = build_model(config, d)
    x = ca.SX.sym("x", NX_LAG)
    u = model.ctc(x, ca.DM.zeros(3))
    jacobians = ca.Function("j", [x], [ca.jacobian(model.dynamics(x, u), x),
                                       ca.jacobian(model.rk4(x, u), x), ca.jacobian(u, x)])
    A_c, A_d, K_u = (np.array(m) for m in jacobians(ca.DM.zeros(NX_LAG)))
    for mine, casadi in ((d.lag.A_c, A_c), (d.lag.A_d, A_d), (d.lag.K_u, K_u)):
        np.testing.assert_allclose(mine, casadi, rtol=1e-12, atol=1e-12 * np.max(np.abs(casadi)))


@pytest.mark.parametrize("source, time_constant", [(CRAZYFLIE_TOML, LAG),
                                                   (CRAZYFLIE_TOML, 2 * LAG),
                                                   (PAPER_TOML, 0.03)])
def test_every_certificate_holds_with_the_lag(tmp_path, source, time_constant):
    config = lagged(tmp_path, source, time_constant)
    d = design(config)
    certification = certify(config, d, build_model(config, d))
    failed = [(c.name, c.margin) for c in certification.certificates if not c.holds]
    assert failed == []
    names = {c.name for c in certification.certificates}
    assert {"C1_bound", "C2_bound", "C2_sampled", "C2_applied_sampled", "C3_invariance_lmi",
            "C3_sampled", "C4_lyapunov", "C4_sampled", "sampled_invariance",
            "sampled_decrease"} <= names


def test_without_the_terminal_map_the_decrease_fails(tmp_path):
    """The set point's coordinates D(eta_d) are needed: with D = I the sampled decrease fails
    (docs/method.md §12.2), so the certificate sees the difference."""
    config = lagged(tmp_path, PAPER_TOML, 0.03)
    d = design(config)
    model = build_model(config, d)
    without = replace(d)  # a copy whose terminal map is the identity
    object.__setattr__(without, "terminal_map", lambda eta_d: np.eye(NX_LAG))
    assert certify(config, without, model)["sampled_decrease"].margin < 0
    assert certify(config, d, model)["sampled_decrease"].margin > 0


@pytest.mark.parametrize("delay", [False, True])
def test_python_rti_carries_the_applied_torque(crazyflie_lag, delay):
    """On a plant with the same lag the estimate is the plant's applied torque (the same
    recursion; rounding only), with and without the one-sample delay, and the closed loop
    keeps the limits without the fallback law (paper scenario, 300 steps)."""
    config = crazyflie_lag.with_changes(input_delay_steps=int(delay))
    controller = PythonRtiController(config)
    plant = Plant(config, PlantOptions(actuator_lag=LAG, input_delay=delay))
    scenario = by_name("paper", config, 300)
    statuses = []
    for k in range(300):
        result = controller.step(plant.measure(), scenario.eta_d(k))
        np.testing.assert_allclose(result.details["applied_torque"], plant.actuator_torque,
                                   rtol=0, atol=1e-18)
        statuses.append(result.status)
        plant.advance(result.u)
        assert np.max(np.abs(plant.eta[:2])) <= config.constraints.angle_max
        assert np.max(np.abs(plant.omega[:2])) <= config.constraints.rate_max
    assert 3 not in statuses
    assert statuses.count(0) > 150


@pytest.mark.parametrize("delay", [False, True])
def test_python_ipopt_solves_the_augmented_ocp(crazyflie_lag, delay):
    """python-ipopt on the same augmented OCP: its x0 carries the same estimate (with the
    delay, carried with the torque in flight, as the plant applies it), and its certified
    plans' rollouts are 9-state and keep the limits (60 steps of paper)."""
    from attitude_nmpc.controllers.python_ipopt import PythonIpoptController
    config = crazyflie_lag.with_changes(input_delay_steps=int(delay))
    controller = PythonIpoptController(config)
    assert controller.ocp.nx == NX_LAG
    plant = Plant(config, PlantOptions(actuator_lag=LAG, input_delay=delay))
    scenario = by_name("paper", config, 60)
    certified = 0
    for k in range(60):
        result = controller.step(plant.measure(), scenario.eta_d(k))
        np.testing.assert_allclose(result.details["applied_torque"], plant.actuator_torque,
                                   rtol=0, atol=1e-18)
        certified += result.status == 0
        plant.advance(result.u)
    assert certified > 30
    assert np.max(np.abs(plant.eta[:2])) <= config.constraints.angle_max


def test_the_ipopt_backend_refuses_the_lag_clearly(crazyflie_lag, tmp_path):
    """Its C predicts without the lag: refused before anything is written."""
    from attitude_nmpc.codegen.ipopt import generate
    from attitude_nmpc.codegen.rti import GenerateError
    with pytest.raises(GenerateError, match="not supported by the ipopt backend"):
        generate(crazyflie_lag, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_the_observer_runs_on_the_augmented_prediction(tmp_path):
    """With [disturbance] too: holding level under a 2 mm / 1 mm centre-of-mass offset's
    torque (m g 2 mm = 5.7e-4 N m) on a plant with the lag and the one-sample delay, the mean
    angle error over the last 0.5 s of 8 s is below 1e-6 deg (measured 1e-11) and d_hat
    converges to d; the estimator's certificates hold (examples/crazyflie.toml: its lag,
    72 ms, and its bound, 6e-4 / 6e-4 / 1e-4 N m)."""
    config = load_config(CRAZYFLIE_TOML)
    assert config.actuator.time_constant == (LAG,) * 3
    controller = PythonRtiController(config)
    d = np.array([5.7e-4, -2.85e-4, 0.0])
    plant = Plant(config, PlantOptions(actuator_lag=LAG, input_delay=True, disturbance=d))
    angles = []
    for k in range(800):
        result = controller.step(plant.measure(), np.zeros(3))
        plant.advance(result.u)
        angles.append(plant.eta.copy())
        assert np.max(np.abs(plant.eta[:2])) <= config.constraints.angle_max
    assert np.max(np.abs(np.degrees(np.mean(angles[-50:], axis=0)))) < 1e-6
    np.testing.assert_allclose(result.details["disturbance"], d, rtol=0, atol=1e-9)
    certification = certify(config, controller.design, controller.model)
    assert certification.all_hold


def test_the_crazyflie_example_is_certified():
    """examples/crazyflie.toml: the 72 ms lag and the 2 mm offset's bound, every
    certificate holding (the observer's included)."""
    config = load_config(CRAZYFLIE_TOML)
    assert config.actuator.time_constant == (0.072, 0.072, 0.072)
    assert config.disturbance.torque_max[0] >= 0.029 * 9.81 * 0.002  # m g 2 mm
    d = design(config)
    from attitude_nmpc.design.estimator import with_estimator
    d = with_estimator(config, d, build_model)
    certification = certify(config, d, build_model(config, d))
    assert certification.all_hold, [c.name for c in certification.certificates if not c.holds]


def test_the_lockstep_bound_follows_the_conditioning(crazyflie_lag):
    """verify's per-step bound (lockstep_rti.step_bound) is max(1e-9, cond eps) of the
    step's QP Hessians H + 2 lam Lq'Lq: above 1e-9 on the lag's stiff QPs."""
    from attitude_nmpc.verify.lockstep_rti import DOUBLE_TOLERANCE, step_bound
    controller = PythonRtiController(crazyflie_lag)
    plant = Plant(crazyflie_lag, PlantOptions(actuator_lag=LAG, input_delay=True))
    scenario = by_name("paper", crazyflie_lag, 40)
    bounds = []
    for k in range(40):
        result = controller.step(plant.measure(), scenario.eta_d(k))
        plant.advance(result.u)
        conditions = [np.linalg.cond(s.qcqp.H + 2 * s.result.lam * s.qcqp.Lq.T @ s.qcqp.Lq)
                      for s in controller.last_trace.subproblems]
        expected = max(DOUBLE_TOLERANCE, max(conditions) * np.finfo(float).eps)
        assert step_bound(controller) == pytest.approx(expected, rel=1e-6)
        bounds.append(step_bound(controller))
    assert min(bounds) >= DOUBLE_TOLERANCE and max(bounds) > DOUBLE_TOLERANCE


def test_the_ctc_baseline_runs_the_lag_law_on_its_estimate(crazyflie_lag):
    """`--controller ctc` with an [actuator] table: the lag's terminal law on [x, tau_hat],
    tau_hat carried by the exact lag from its own commands, so on a plant with the same lag
    (no delay) it is the plant's applied torque (rounding only). From a 5 deg tilt the loop
    decays as the CTC loop's poles -1 +- 1j (K = -2 / -2) do, e^-t: below 5 e^-6 = 0.0124 deg
    after 6 s, 0.02 accepted; a reset starts the estimate at zero again."""
    from attitude_nmpc.controllers.ctc import CtcController
    config = crazyflie_lag.with_changes(input_delay_steps=0)
    controller = CtcController(config)
    plant = Plant(config, PlantOptions(actuator_lag=LAG))
    plant.reset(np.array([math.radians(5.0), 0.0, 0.0, 0.0, 0.0, 0.0]))
    for _ in range(600):
        estimate = controller.applied_torque.copy()
        np.testing.assert_allclose(estimate, plant.actuator_torque, rtol=0, atol=1e-18)
        plant.advance(controller.step(plant.measure(), np.zeros(3)).u)
    print("tilt after 6 s, deg:", np.degrees(plant.eta))
    assert np.max(np.abs(np.degrees(plant.eta))) < 0.02
    controller.reset()
    assert np.all(controller.applied_torque == 0.0)


@pytest.mark.parametrize("gains, paper_shape", [((-2.0, -2.0), True), ((-25.0, -7.0), False),
                                                ((-64.0, -11.3), False)])
def test_the_terminal_set_shape_is_invariant_for_fast_gains(gains, paper_shape):
    """(30)'s I + k'k is kept where its LMI holds (crazyflie.toml's -2/-2); for a law as fast as
    the motors allow it fails (the LMI's largest eigenvalue > 0), and the shape adds the
    Lyapunov term: A' S + S A < 0 and S >= I + k'k >= I (the extents of (33) hold)."""
    from attitude_nmpc.design.lag_terminal import invariant_error_shape
    ka, kr = gains
    A = np.array([[0.0, 1.0], [ka, kr]])
    k = np.array([ka, kr])
    paper = np.eye(2) + np.outer(k, k)
    S = invariant_error_shape(A, k)
    assert (np.max(np.linalg.eigvalsh(A.T @ paper + paper @ A)) < 0) == paper_shape
    if paper_shape:
        np.testing.assert_array_equal(S, paper)
    assert np.max(np.linalg.eigvalsh(A.T @ S + S @ A)) < 0
    assert np.min(np.linalg.eigvalsh(S - paper)) >= -1e-12 * np.max(np.abs(S))


def test_the_stop_row_is_the_stopping_point_linearized_along_the_plan(crazyflie_lag):
    """subproblem.stop_row: at z = z_bar it is the stopping point p + T v + v|v|/(2A) of the
    plan's x_bar_N over angle_max, and its slope along z is that function's gradient there
    (finite differences of the linear model x_N = c_N + G_N z); the QP's stage-N angle rows
    are these, the earlier stages' the angles."""
    from attitude_nmpc.problem.subproblem import (ROWS_PER_STAGE, SubproblemData,
                                                  feedback_qp, linearize, stop_row)
    config = crazyflie_lag
    d = design(config)
    model = build_model(config, d)
    data = SubproblemData.from_design(config, d)
    assert data.stop_lag == (LAG, LAG)
    x = np.array([0.2, -0.1, 0.3, 2.0, -1.5, 0.4, 1e-3, -5e-4, 1e-4])
    eta_d = np.array([-0.3, 0.3, 0.0])
    plan = np.tile([-1.5e-3, 1.2e-3, 1e-4], (data.N, 1))
    lin = linearize(model, data, x, plan, None, eta_d)
    sub = feedback_qp(data, lin, x, eta_d, d.eps(eta_d))
    N, r = data.N, ROWS_PER_STAGE * (data.N - 1)
    c_N = lin.x_bar[N] - lin.G[N] @ lin.z_bar  # x = x_lin: x_N = c_N + G_N z

    def stopping(x_N, i):
        p, v, A = x_N[i], x_N[3 + i], data.stop_braking[i]
        return (p + LAG * v + v * abs(v) / (2 * A)) / data.angle_max

    tight = 1 - data.state_backoff
    for i in range(2):
        row, offset = stop_row(data, lin.G[N], c_N, lin.x_bar[N][3 + i], i)
        np.testing.assert_allclose(sub.A[r + i], row, rtol=0, atol=1e-15)
        np.testing.assert_allclose(sub.ubA[r + i], tight - offset, rtol=0, atol=1e-12)
        assert row @ lin.z_bar + offset == pytest.approx(stopping(lin.x_bar[N], i), abs=1e-12)
        dz = 1e-6 * np.eye(data.nz)[1 + i]
        slope = (stopping(c_N + lin.G[N] @ (lin.z_bar + dz), i)
                 - stopping(c_N + lin.G[N] @ (lin.z_bar - dz), i)) / 2e-6
        assert row[1 + i] == pytest.approx(slope, rel=1e-6)
        # the earlier stages: the angle itself
        np.testing.assert_allclose(sub.A[i], lin.G[1][i] / data.angle_max, rtol=0, atol=0)
