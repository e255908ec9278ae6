"""The simulated vehicle (plant.py): analytic cases, integrator accuracy, agreement with the
controller's eta_dot-form model, measurement noise, input delay, inertia mismatch, disturbance and actuator lag."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from attitude_nmpc.config import load_config
from attitude_nmpc.design.procedure import design
from attitude_nmpc.problem.model import as_array, build_model
from attitude_nmpc.simulation.plant import (Plant, PlantError, PlantOptions, euler_rates,
                                            integrate_sample, rigid_body_derivative)

from helpers.paths import PAPER_TOML

CONFIG = load_config(PAPER_TOML)
J = np.array(CONFIG.vehicle.inertia)
U_MAX = np.array(CONFIG.constraints.torque_max)
DT = CONFIG.controller.sample_time

# The analytic solutions below are polynomials of degree <= 2 in t, which RK4 integrates
# exactly; what is left is round-off: ~1e-16 relative per operation over a few hundred RK4
# substeps, so 1e-12 relative leaves two orders of magnitude of margin.
EXACT_RTOL = 1e-12


def random_states(rng, count, angle, rate):
    """[eta, omega] with |angles| <= angle (rad) and |rates| <= rate (rad/s), and torques
    within the limits of the paper's vehicle."""
    states = np.column_stack([rng.uniform(-angle, angle, (count, 3)),
                              rng.uniform(-rate, rate, (count, 3))])
    torques = rng.uniform(-1, 1, (count, 3)) * U_MAX
    return states, torques


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_torque_free_spin_about_a_principal_axis(axis):
    rate = 1.5
    plant = Plant(CONFIG)
    start = np.zeros(6)
    start[3 + axis] = rate
    plant.reset(start)
    for _ in range(40):
        plant.advance(np.zeros(3))
    t = 40 * DT
    expected = np.zeros(6)
    expected[axis] = rate * t  # level attitude: W^-1 = I along the spin, (1)
    expected[3 + axis] = rate  # omega x J omega = 0 about a principal axis, (2)
    np.testing.assert_allclose(plant.state, expected, rtol=EXACT_RTOL, atol=1e-15)


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("mismatch", [(1.0, 1.0, 1.0), (2.0, 0.5, 1.5)])
def test_constant_torque_from_rest(axis, mismatch):
    plant = Plant(CONFIG, PlantOptions(inertia_mismatch=mismatch))
    u = np.zeros(3)
    u[axis] = 0.5 * U_MAX[axis]
    steps = 5
    for _ in range(steps):
        plant.advance(u)
    t = steps * DT
    true_inertia = mismatch[axis] * J[axis]
    expected = np.zeros(6)
    expected[3 + axis] = u[axis] * t / true_inertia
    expected[axis] = u[axis] * t**2 / (2 * true_inertia)
    np.testing.assert_allclose(plant.state, expected, rtol=EXACT_RTOL, atol=1e-15)


def test_inertia_mismatch_scales_the_response():
    """Same torques, the vehicle twice as heavy about x: half the roll acceleration."""
    u = np.array([1e-4, 0.0, 0.0])
    nominal, heavy = Plant(CONFIG), Plant(CONFIG, PlantOptions(inertia_mismatch=(2, 1, 1)))
    for _ in range(3):
        nominal.advance(u)
        heavy.advance(u)
    np.testing.assert_allclose(heavy.state[3], 0.5 * nominal.state[3], rtol=EXACT_RTOL)
    np.testing.assert_allclose(heavy.state[0], 0.5 * nominal.state[0], rtol=EXACT_RTOL)


def reference_sample(state, u, inertia=J):
    """DOP853 at rtol 1e-13 of the same equations: error ~1e-13, far below what is tested."""
    sol = solve_ivp(lambda t, s: rigid_body_derivative(s, u, inertia), (0.0, DT), state,
                    method="DOP853", rtol=1e-13, atol=1e-14)
    return sol.y[:, -1]


@pytest.mark.parametrize("angle, rate, bound", [(math.radians(5), 2.0, 1e-10),
                                                (0.7, 6.0, 1e-9)])
def test_rk4_substeps_accuracy_and_order(angle, rate, bound):
    """Within the paper's limits (5 deg, 2 rad/s) and far beyond (40 deg, 6 rad/s), at up to
    full torque: the default 10 substeps are within the accuracy plant.py states (1e-10 and
    1e-9 rad or rad/s per sample), and halving the substep divides the error by about 2^4
    (fourth order)."""
    rng = np.random.default_rng(7)
    states, torques = random_states(rng, 20, angle, rate)
    worst = {5: 0.0, 10: 0.0}
    for s0, u in zip(states, torques):
        ref = reference_sample(s0, u)
        for n in worst:
            worst[n] = max(worst[n], np.max(np.abs(integrate_sample(s0, u, J, DT, n) - ref)))
    assert worst[10] < bound
    assert 12 < worst[5] / worst[10] < 20  # 16 for an exactly fourth-order method


def model_state(model, plant_state):
    """[eta, eta_dot] of model.py from the plant's [eta, omega], with the plant's W^-1."""
    return np.array([*plant_state[:3], *euler_rates(plant_state[0], plant_state[1],
                                                    plant_state[3:])])


def test_plant_agrees_with_the_eta_dot_model():
    """The body-rate form (1)-(2) and the eta_dot form (6)/(9) of model.py, integrated from the
    same state with the same held torque, give the same state after one sample. Both are
    integrated to ~1e-11 (plant: RK4 substeps; model: DOP853 at rtol 1e-12), so any
    difference above 1e-9 would be a modelling difference, not integration error."""
    model = build_model(CONFIG, design(CONFIG))
    rng = np.random.default_rng(11)
    states, torques = random_states(rng, 20, 0.5, 4.0)
    for s0, u in zip(states, torques):
        x0 = model_state(model, s0)
        np.testing.assert_allclose(as_array(model.body_rates(x0)), s0[3:], rtol=1e-12)
        sol = solve_ivp(lambda t, x: as_array(model.dynamics(x, u)), (0.0, DT), x0,
                        method="DOP853", rtol=1e-12, atol=1e-14)
        plant = Plant(CONFIG)
        plant.reset(s0)
        plant.advance(u)
        np.testing.assert_allclose(model_state(model, plant.state), sol.y[:, -1],
                                   rtol=0, atol=1e-9)


def test_controller_rk4_is_within_its_truncation_error_of_the_plant():
    """model.rk4 (one RK4 step over the whole sample, what the controllers predict with) is
    off the plant by its own truncation error. The error of one step is estimated by
    Richardson extrapolation against two half steps (e ~ 16/15 (x_1 - x_2)), in the max norm
    over the state: per component the leading term can cancel. The bound allows a factor of
    2 on the estimate, which is exact only to leading order."""
    model = build_model(CONFIG, design(CONFIG))

    def rk4(x, u, h):
        k1 = as_array(model.dynamics(x, u))
        k2 = as_array(model.dynamics(x + 0.5 * h * k1, u))
        k3 = as_array(model.dynamics(x + 0.5 * h * k2, u))
        k4 = as_array(model.dynamics(x + h * k3, u))
        return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    rng = np.random.default_rng(5)
    states, torques = random_states(rng, 20, math.radians(5), 2.0)
    for s0, u in zip(states, torques):
        x0 = model_state(model, s0)
        one_step = as_array(model.rk4(x0, u))
        np.testing.assert_allclose(one_step, rk4(x0, u, DT), rtol=1e-14, atol=1e-15)
        estimate = 16 / 15 * np.max(np.abs(one_step - rk4(rk4(x0, u, DT / 2), u, DT / 2)))
        plant = Plant(CONFIG)
        plant.reset(s0)
        plant.advance(u)
        error = np.max(np.abs(one_step - model_state(model, plant.state)))
        assert 0.5 * estimate <= error <= 2 * estimate


def test_measurement_without_noise_is_the_true_eta_dot_state():
    model = build_model(CONFIG, design(CONFIG))
    plant = Plant(CONFIG)
    plant.reset([0.05, -0.07, 0.3, 1.2, -0.8, 0.5])
    x = plant.measure()
    np.testing.assert_array_equal(x[:3], plant.eta)
    # The plant's W^-1 against model.py's, written separately.
    np.testing.assert_allclose(x[3:], as_array(model.eta_dot_from_rates(plant.eta, plant.omega)),
                               rtol=1e-14, atol=1e-15)


def test_noise_is_seeded_reproducible_and_of_the_requested_size():
    options = PlantOptions(gyro_noise=0.02, angle_noise=0.001, seed=3)
    a, b = Plant(CONFIG, options), Plant(CONFIG, options)
    other = Plant(CONFIG, PlantOptions(gyro_noise=0.02, angle_noise=0.001, seed=4))
    first = np.array([a.measure() for _ in range(4000)])
    np.testing.assert_array_equal(first, [b.measure() for _ in range(4000)])
    assert not np.allclose(first, [other.measure() for _ in range(4000)])
    # At rest and level, eta_dot = W^-1(eta_meas) omega_meas ~ omega_meas to first order.
    # The sample std of 4000 normals has a relative standard error of 1/sqrt(8000) = 1.1 %:
    # 5 % is more than 4 standard errors.
    np.testing.assert_allclose(first[:, :3].std(axis=0), 0.001, rtol=0.05)
    np.testing.assert_allclose(first[:, 3:].std(axis=0), 0.02, rtol=0.05)
    # The sample mean has a standard error of std / sqrt(4000): allow 4 of them.
    assert np.all(np.abs(first.mean(axis=0)) < 4 * np.repeat([0.001, 0.02], 3) / math.sqrt(4000))
    # A new reset starts the same noise sequence again.
    a.reset()
    np.testing.assert_array_equal(a.measure(), first[0])


def test_noise_does_not_touch_the_true_state():
    noisy = Plant(CONFIG, PlantOptions(gyro_noise=0.05, angle_noise=0.01, seed=1))
    clean = Plant(CONFIG)
    for k in range(20):
        noisy.measure()
        u = np.array([1e-4, -2e-4, 5e-5]) * math.sin(k)
        noisy.advance(u)
        clean.advance(u)
    np.testing.assert_array_equal(noisy.state, clean.state)


def test_gyro_noise_alone_leaves_the_angles_exact():
    plant = Plant(CONFIG, PlantOptions(gyro_noise=0.1, seed=2))
    plant.reset([0.01, 0.02, 0.03, 0, 0, 0])
    x = plant.measure()
    np.testing.assert_array_equal(x[:3], [0.01, 0.02, 0.03])
    assert np.all(x[3:] != 0)


def test_input_delay_shifts_the_torque_by_one_sample():
    commands = [np.array([1e-4, -1e-4, 2e-5]) * (k + 1) for k in range(6)]
    delayed = Plant(CONFIG, PlantOptions(input_delay=True))
    direct = Plant(CONFIG)
    applied = [delayed.advance(u) for u in commands]
    np.testing.assert_array_equal(applied[0], np.zeros(3))
    for k in range(1, 6):
        np.testing.assert_array_equal(applied[k], commands[k - 1])
    for u in [np.zeros(3)] + commands[:-1]:
        direct.advance(u)
    np.testing.assert_array_equal(delayed.state, direct.state)


def test_disturbance_adds_to_the_applied_torque():
    """A constant body torque d: the vehicle moves as under u + d, and advance() still
    returns the torque the actuators applied (u), not u + d."""
    d = np.array([2e-4, -1e-4, 5e-5])
    u = np.array([1e-4, 3e-4, -2e-4])
    disturbed = Plant(CONFIG, PlantOptions(disturbance=tuple(d)))
    reference = Plant(CONFIG)
    for _ in range(4):
        np.testing.assert_array_equal(disturbed.advance(u), u)
        reference.advance(u + d)
    np.testing.assert_array_equal(disturbed.state, reference.state)


def lagged_step_response(u, inertia, lag, t):
    """omega and the angle about one principal axis, from rest, under a torque step u seen
    through the lag tau du_a/dt = u - u_a (u_a(0) = 0): omega = u/J (t - tau (1 - e^(-t/tau))),
    angle = u/J (t^2/2 - tau t + tau^2 (1 - e^(-t/tau)))."""
    decay = 1.0 - math.exp(-t / lag)
    return (u / inertia * (t - lag * decay),
            u / inertia * (0.5 * t**2 - lag * t + lag**2 * decay))


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_actuator_lag_step_response_is_the_closed_form(axis):
    """The lag's exact solution inside the RK4 stages: against the closed-form step response
    of a 20 ms lag over 5 time constants. The lag enters omega as the integral of an
    exponential, which RK4 integrates as Simpson's rule: a relative error of about
    (h / tau)^4 / 2880 = 2e-9 per substep (h = 1 ms); 1e-8 is five times that."""
    lag, steps = 0.02, 10
    u = np.zeros(3)
    u[axis] = 0.5 * U_MAX[axis]
    plant = Plant(CONFIG, PlantOptions(actuator_lag=lag))
    for _ in range(steps):
        np.testing.assert_array_equal(plant.advance(u), u)  # the command, the lag's input
    t = steps * DT
    omega, angle = lagged_step_response(u[axis], J[axis], lag, t)
    expected = np.zeros(6)
    expected[3 + axis], expected[axis] = omega, angle
    np.testing.assert_allclose(plant.state, expected, rtol=1e-8, atol=1e-15)
    # The lag's own state is exact: u_a = u (1 - e^(-t/tau)).
    np.testing.assert_allclose(plant.actuator_torque[axis], u[axis] * (1 - math.exp(-t / lag)),
                               rtol=1e-14)
    # The lag matters here: at t = 5 tau the angle is 68 % of the unlagged u t^2 / (2 J).
    unlagged = u[axis] * t**2 / (2 * J[axis])
    assert plant.state[axis] / unlagged == pytest.approx(0.6795, abs=1e-4)


def test_actuator_lag_error_is_fourth_order_in_the_substep():
    """Halving the substep divides the error against the closed form by about 2^4 = 16."""
    lag, steps, u = 0.005, 5, np.array([0.5 * U_MAX[0], 0.0, 0.0])
    exact, _ = lagged_step_response(u[0], J[0], lag, steps * DT)
    errors = []
    for substeps in (5, 10):
        plant = Plant(CONFIG, PlantOptions(actuator_lag=lag, substeps=substeps))
        for _ in range(steps):
            plant.advance(u)
        errors.append(abs(plant.state[3] - exact))
    assert 13 < errors[0] / errors[1] < 17


def test_actuator_lag_follows_a_changing_command_and_disturbance():
    """Commands that change every sample, a disturbance and the delay: the lag's state after
    each sample is the exact recursion u_a <- u + (u_a - u) e^(-delta/tau) of the applied
    torques (the disturbance acts on the body directly, it is not lagged)."""
    lag = 0.015
    commands = [np.array([1e-4, -2e-4, 5e-5]) * (-1) ** k * (k + 1) for k in range(6)]
    plant = Plant(CONFIG, PlantOptions(actuator_lag=lag, input_delay=True,
                                       disturbance=(1e-5, 0.0, -1e-5)))
    u_a, decay = np.zeros(3), math.exp(-DT / lag)
    for u in commands:
        applied = plant.advance(u)
        u_a = applied + (u_a - applied) * decay
        np.testing.assert_allclose(plant.actuator_torque, u_a, rtol=1e-14, atol=1e-20)


def test_gimbal_lock_is_reported():
    plant = Plant(CONFIG)
    with pytest.raises(PlantError, match="90 deg"):
        for _ in range(100):  # full pitch torque: theta passes 90 deg after about 0.1 s
            plant.advance([0.0, U_MAX[1], 0.0])


@pytest.mark.parametrize("options", [dict(inertia_mismatch=(1, 0, 1)),
                                     dict(inertia_mismatch=(1, 1)),
                                     dict(gyro_noise=-0.1), dict(angle_noise=math.nan),
                                     dict(disturbance=(0, 0)),
                                     dict(disturbance=(0, math.inf, 0)),
                                     dict(actuator_lag=-0.01), dict(actuator_lag=math.nan),
                                     dict(substeps=0)])
def test_bad_plant_options_are_refused(options):
    with pytest.raises(ValueError):
        PlantOptions(**options)


def test_a_bad_torque_is_refused():
    with pytest.raises(ValueError, match="3 finite"):
        Plant(CONFIG).advance([0.0, math.nan, 0.0])
