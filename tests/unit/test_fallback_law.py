"""The fallback law of rung 3 (reference/fallback_law.py, docs/method.md §9) on the paper's model:
closed loop under the law alone from its viable set keeps the angle and rate limits; its torque
is finite and within the bounds from any state; inside its limits it is the CTC law."""
import itertools

import numpy as np
import pytest

from attitude_nmpc.config import load_config
from attitude_nmpc.design.procedure import design as run_design
from attitude_nmpc.reference.fallback_law import FallbackLaw, in_viable_set
from attitude_nmpc.problem.model import as_array, build_model

from helpers.paths import EXAMPLES, PAPER_TOML

# The limits hold on every sample up to rounding of the RK4 step (1e-16 relative): 1e-6.
LIMIT_TOLERANCE = 1e-6


@pytest.fixture(scope="module")
def paper():
    config = load_config(PAPER_TOML)
    design = run_design(config)
    model = build_model(config, design)
    return config, model, FallbackLaw.from_design(config, design)


def _closed_loop(config, model, law, x, eta_d, steps):
    """Worst |angle| / angle_max and |omega_xy| / rate_max over `steps` samples of the model
    under the law alone; asserts finite torques within their bounds."""
    worst_angle = worst_rate = 0.0
    x = np.array(x, dtype=float)
    for _ in range(steps):
        u = law.torque(model, x, eta_d)
        assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= law.u_max)
        x = as_array(model.rk4(x, u))
        omega = as_array(model.body_rates(x))
        worst_angle = max(worst_angle, np.abs(x[:2]).max() / config.constraints.angle_max)
        worst_rate = max(worst_rate, np.abs(omega[:2]).max() / config.constraints.rate_max)
    return worst_angle, worst_rate


def _toward_limit(law, p, fraction, braking):
    """The Euler rate at `fraction` of the most the viable set holds from angle p, toward the
    limit on the side of the fraction's sign (the stopping point p + v|v|/(2a) on the limit
    at fraction +-1)."""
    side = 1.0 if fraction >= 0 else -1.0
    room = max(law.angle_max - side * p, 0.0)
    return fraction * min(np.sqrt(2.0 * braking * room), law.rate_max)


def _grid(law, braking):
    """Angles across the range, rates up to the braking bound toward either limit (both axes
    at once, mirrored), the yaw rate at its bound of either sign."""
    for p, f, yaw in itertools.product(np.linspace(-1.0, 1.0, 5), (-1.0, -0.5, 0.0, 0.5, 1.0),
                                       (-1.0, 1.0)):
        angle = 0.999 * p * law.angle_max
        rate = 0.999 * _toward_limit(law, angle, f, braking)
        yield np.array([angle, -angle, 0.5, rate, -rate, yaw * law.yaw_rate_max])


def test_the_law_keeps_the_limits_from_a_grid_of_its_viable_set(paper):
    config, model, law = paper
    angle_max = config.constraints.angle_max
    worst = [0.0, 0.0]
    # the rates on the braking bound that the yaw rate's coupling takes beyond the body-rate
    # limit are not in the set: left out
    states = [x for x in _grid(law, law.acceleration[0]) if in_viable_set(law, model, x)]
    assert len(states) == 38  # of 50
    for k, x in enumerate(states):
        side = 1.0 if k % 2 else -1.0  # set points at +-95 % of the limit, yaw 3 rad away
        eta_d = np.array([0.95 * side * angle_max, -0.95 * side * angle_max, 0.5 + 3.0 * side])
        angle, rate = _closed_loop(config, model, law, x, eta_d, 30)
        worst = [max(worst[0], angle), max(worst[1], rate)]
    assert worst[0] <= 1.0 + LIMIT_TOLERANCE
    assert worst[1] <= 1.0 + LIMIT_TOLERANCE
    # not vacuous: the grid drives the angles onto the law's tightened limit (0.98)
    assert worst[0] >= 0.975


@pytest.mark.slow  # 400 states x 60 samples (~11 s)
def test_the_law_keeps_the_limits_from_random_states_of_its_emergency_viable_set(paper):
    """The emergency braking extends the set the law keeps (verified here, not proven)."""
    config, model, law = paper
    angle_max, rate_max = config.constraints.angle_max, config.constraints.rate_max
    rng = np.random.default_rng(11)
    worst, tried = [0.0, 0.0], 0
    while tried < 400:
        x = np.concatenate([rng.uniform(-1, 1, 2) * law.angle_max, rng.uniform(-3, 3, 1),
                            rng.uniform(-1, 1, 2) * rate_max,
                            rng.uniform(-1, 1, 1) * law.yaw_rate_max])
        if tried % 2:  # half of them moving as fast as the set allows toward a limit
            for i in range(2):
                x[3 + i] = _toward_limit(law, x[i], rng.choice([-1.0, 1.0]) * rng.uniform(0.9, 1),
                                         law.emergency[i])
        if not in_viable_set(law, model, x, emergency=True):
            continue
        tried += 1
        eta_d = np.concatenate([rng.uniform(-0.95, 0.95, 2) * angle_max, rng.uniform(-6, 6, 1)])
        angle, rate = _closed_loop(config, model, law, x, eta_d, 60)
        worst = [max(worst[0], angle), max(worst[1], rate)]
    assert worst[0] <= 1.0 + LIMIT_TOLERANCE
    assert worst[1] <= 1.0 + LIMIT_TOLERANCE


def test_the_torque_is_finite_and_bounded_from_any_state(paper):
    config, model, law = paper
    eta_d = np.array([0.05, -0.05, 2.0])
    for angles, rates in itertools.product(
            ([0.0, 0.0], [1.5, -1.5], [0.3, np.pi / 2], [-np.pi / 2, 0.08]),
            ([0.0, 0.0, 0.0], [100.0, -100.0, 100.0], [-3.0, 2.5, -40.0])):
        x = np.array(angles + [0.3] + rates)
        u = law.torque(model, x, eta_d)
        assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= law.u_max), (x, u)


def test_short_of_its_limits_the_law_is_the_ctc_law(paper):
    _, model, law = paper
    x = np.array([0.01, -0.02, 0.3, 0.1, -0.05, 0.2])
    eta_d = np.array([0.02, 0.0, 0.5])
    ctc = np.clip(as_array(model.ctc(x, eta_d)), -law.u_max, law.u_max)
    # mu -> next rate -> mu again: rounding of v + delta mu, relative 1e-12 of u_max
    np.testing.assert_allclose(law.torque(model, x, eta_d), ctc, rtol=0,
                               atol=1e-12 * law.u_max.max())


def test_outside_its_viable_set_the_law_brakes_with_the_emergency_acceleration(paper):
    config, model, law = paper
    # roll at 97 % of the limit, moving out at 1.9 rad/s: the stopping distance under the
    # braking a is beyond the limit, under the emergency braking within it
    x = np.array([0.97 * config.constraints.angle_max, 0.0, 0.0, 1.9, 0.0, 0.0])
    assert not in_viable_set(law, model, x)
    u = law.torque(model, x, np.zeros(3))
    W, b = (as_array(m) for m in model.ctc_terms(x))
    braking = law.inertia[0] * -law.emergency[0] + b[0]
    assert u[0] == pytest.approx(braking, rel=1e-12)
    assert abs(u[0]) > 0.85 * law.u_max[0]


def test_with_the_lag_the_command_gives_the_law_its_mean_torque_over_the_sample():
    """crazyflie.toml (72 ms modeled): the command of lag_command, held over a sample of
    the exact lag from the applied torque tau_0, averages to the torque the law wants (where
    the box allows it); the law applied at once gave 7 % of a change on average over the
    first sample, the law's braking seven samples late on `jumps` (docs/method.md §12.6)."""
    config = load_config(EXAMPLES / "crazyflie.toml")
    law = FallbackLaw.from_design(config, run_design(config))
    T, delta = 0.072, config.controller.sample_time
    u_max = np.array(config.constraints.torque_max)
    tau0 = np.array([0.3, -0.2, 0.1]) * u_max
    mean = tau0 + np.array([0.03, -0.03, 0.02]) * u_max  # reachable within the box
    u = law.lag_command(mean, tau0)
    assert np.all(np.abs(u) < u_max)
    # The mean of tau(s) = u + (tau0 - u) exp(-s / T) over [0, delta], by quadrature.
    s = (np.arange(20000) + 0.5) * delta / 20000  # the midpoint rule
    achieved = np.mean(u[:, None] + (tau0 - u)[:, None] * np.exp(-s / T), axis=1)
    np.testing.assert_allclose(achieved, mean, rtol=0, atol=1e-9 * np.max(u_max))
    # Beyond what one sample can reach: the full box toward it.
    far = law.lag_command(-u_max, u_max)
    np.testing.assert_array_equal(far, -u_max)
    # Without the table the law's torque is its command.
    paper = load_config(PAPER_TOML)
    assert FallbackLaw.from_design(paper, run_design(paper)).lag_mean_share is None
