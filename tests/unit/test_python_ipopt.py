"""python-ipopt: the paper's method in closed loop, its certificate, and its fallback ladder."""
import numpy as np
import pytest

from attitude_nmpc import statuses
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.base import InputRefused
from attitude_nmpc.controllers.python_ipopt import shift_multipliers
from attitude_nmpc.problem.ipopt_options import CONVERGED
from attitude_nmpc.controllers.registry import make_controller
from attitude_nmpc.simulation.metrics import compute_metrics
from attitude_nmpc.problem.model import as_array
from attitude_nmpc.simulation.scenarios import paper

from helpers.paths import PAPER_TOML

CONFIG = load_config(PAPER_TOML)
U_MAX = np.array(CONFIG.constraints.torque_max)
ANGLE_MAX = CONFIG.constraints.angle_max
STEPS = 200


@pytest.fixture(scope="module")
def controller():
    return make_controller("python-ipopt", CONFIG)


@pytest.fixture(scope="module")
def paper_runs(controller):
    scenario = paper(CONFIG)
    ipopt = run_closed_loop(CONFIG, controller, scenario, STEPS, progress=False)
    ctc = run_closed_loop(CONFIG, make_controller("ctc", CONFIG), scenario, STEPS,
                          progress=False)
    return ipopt, ctc


def test_paper_reference_is_tracked_with_certified_plans_and_no_violation(paper_runs):
    """On the smooth reference every OCP is feasible, so every step is certified. The plant
    keeps every bound of (4)-(5) within metrics' 1e-6 relative tolerance: the plans satisfy
    them within CERTIFY_TOL on the RK4 model, and the plant differs from one RK4 step by
    ~1e-11 (plant.py), far below that."""
    ipopt, ctc = paper_runs
    metrics = compute_metrics(ipopt, CONFIG)
    assert metrics["certified_steps"] == STEPS
    assert all(count == 0 for count in metrics["constraint_violations"].values())
    assert np.all(np.abs(ipopt.u) <= U_MAX)  # clipped exactly
    # The NMPC tracks the held reference much more closely than its local CTC law (slow
    # gains K = -0.5, -0.8): measured 0.51 deg against 1.7 deg RMS on phi and theta.
    rms_ipopt = np.sqrt(np.mean((ipopt.eta - ipopt.eta_d)[:, :2] ** 2, axis=0))
    rms_ctc = np.sqrt(np.mean((ctc.eta - ctc.eta_d)[:, :2] ** 2, axis=0))
    assert np.all(rms_ipopt < 0.5 * rms_ctc)
    assert np.all(np.degrees(rms_ipopt) < 0.2 * np.degrees(ANGLE_MAX))


def test_details_report_ipopt_and_the_run_is_reproducible(paper_runs, controller):
    ipopt, _ = paper_runs
    iterations = ipopt.details["ipopt_iterations"]
    assert np.all(iterations >= 1) and np.all(iterations <= CONFIG.ipopt.max_iter)
    assert set(ipopt.details["ipopt_status"]) <= set(CONVERGED)
    assert np.all(ipopt.solves == 1)
    assert np.all(ipopt.details["ipopt_us"] <= ipopt.solve_us)
    # The reported cost is (11) on the rollout of the applied plan from the measured state.
    controller.reset()
    for k in range(30):
        result = controller.step(ipopt.x_measured[k], ipopt.eta_d[k])
        # reset() really forgets: the same measurements give the same torques, bit for bit.
        np.testing.assert_array_equal(result.u, ipopt.u_command[k])
        assert result.details["cost"] == controller.ocp.cost(
            ipopt.x_measured[k], ipopt.eta_d[k], controller.plan.u)
    assert np.all(ipopt.details["cost"] >= 0) and np.any(ipopt.details["cost"] > 0)


def test_converged_plan_is_a_local_optimum(controller):
    """Perturbing the applied plan's inputs (feasibly, inside the bounds) cannot lower the
    cost by more than Ipopt's tolerance: a check that the NLP minimizes (11)."""
    controller.reset()
    x = np.array([0.01, -0.02, 0.0, 0.1, 0.0, -0.2])
    eta_d = np.array([0.03, 0.01, 0.05])
    result = controller.step(x, eta_d)
    assert result.status == statuses.CERTIFIED
    ocp, plan, eps = controller.ocp, controller.plan, result.eps
    best = ocp.cost(x, eta_d, plan.u)
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(20):
        u = np.clip(plan.u + rng.normal(0, 1e-3, plan.u.shape) * U_MAX, -U_MAX, U_MAX)
        if ocp.is_certified(x, eta_d, eps, u, tol=0.0):
            checked += 1
            # Ipopt's tol (1e-8 on the objective scaled by ~1e-2) allows ~1e-10 of cost.
            assert ocp.cost(x, eta_d, u) >= best - 1e-9
    assert checked >= 5


def test_infeasible_set_point_jump_falls_back_to_the_saturated_ctc_law(controller):
    """From rest, a yaw jump of 0.42 rad cannot reach the terminal set in 5 samples (the
    yaw torque gives at most 77 rad/s^2, a*T^2/4 = 0.05 rad): Ipopt fails, there is no
    previous plan for this set point, so the saturated CTC law is applied."""
    controller.reset()
    x = np.zeros(6)
    eta_d = np.array([0.0, 0.0, 0.42])
    result = controller.step(x, eta_d)
    assert result.status == statuses.FALLBACK_LAW
    assert result.details["ipopt_status"] not in CONVERGED
    u_ctc = as_array(controller.model.ctc(x, eta_d))
    np.testing.assert_allclose(result.u, np.clip(u_ctc, -U_MAX, U_MAX), rtol=1e-15)
    assert np.all(np.isfinite(result.u)) and np.all(np.abs(result.u) <= U_MAX)
    assert result.solves == 1 and np.isfinite(result.details["cost"])


def test_failed_solve_with_an_unchanged_set_point_applies_the_shifted_plan(controller):
    """After a certified step, a measured state the OCP cannot bring into the terminal set
    (yaw 0.4 rad off, e.g. a disturbance) with the same set point: the previous plan, shifted,
    is applied (its second input). Its cost is that of the shifted inputs from the measured
    state."""
    controller.reset()
    eta_d = np.array([0.02, 0.0, 0.0])
    first = controller.step(np.zeros(6), eta_d)
    assert first.status == statuses.CERTIFIED
    previous = controller.plan
    x = np.array([0.0, 0.0, 0.4, 0.0, 0.0, 0.0])
    second = controller.step(x, eta_d)
    assert second.status == statuses.FALLBACK_SHIFTED
    np.testing.assert_array_equal(second.u, np.clip(previous.u[1], -U_MAX, U_MAX))
    shifted = controller.ocp.shifted(previous, eta_d)
    assert second.details["cost"] == pytest.approx(
        controller.ocp.cost(x, eta_d, shifted.u), rel=1e-12)
    # Changing the set point makes the shifted plan invalid: the CTC law is next.
    third = controller.step(x, eta_d + np.array([0.0, 0.0, 0.01]))
    assert third.status == statuses.FALLBACK_LAW
    # reset() forgets the plan, so a failure right after it cannot shift anything.
    controller.reset()
    assert controller.step(x, eta_d).status == statuses.FALLBACK_LAW


def test_set_point_on_the_angle_limit_is_refused_like_the_c_controllers_do(controller):
    """eps = angle_max - |phi_d| = 0: (12c) is empty. The generated C controllers refuse such
    a set point (SETPOINT_OUT_OF_RANGE), and so does python-ipopt, leaving its plan alone."""
    controller.reset()
    eta_d = np.array([0.02, 0.0, 0.0])
    controller.step(np.zeros(6), eta_d)
    plan = controller.plan
    (refusal,) = [s for s in statuses.INPUT_ERRORS if s.c_name == "SETPOINT_OUT_OF_RANGE"]
    with pytest.raises(InputRefused, match=f"status {refusal.code}"):
        controller.step(np.zeros(6), np.array([ANGLE_MAX, 0.0, 0.0]))
    assert controller.plan is plan


@pytest.mark.parametrize("x, eta_d", [(np.full(6, np.nan), np.zeros(3)),
                                      (np.zeros(5), np.zeros(3)),
                                      (np.zeros(6), np.array([0.0, np.inf, 0.0]))])
def test_bad_input_is_refused(controller, x, eta_d):
    with pytest.raises(ValueError):
        controller.step(x, eta_d)


def test_multiplier_shift_moves_stages_and_keeps_the_terminal_multiplier(controller):
    ocp = controller.ocp
    lam_g = np.arange(ocp.n_g, dtype=float)
    lam_x = -np.arange(ocp.n_w, dtype=float)
    g, x = shift_multipliers(ocp, lam_g, lam_x)
    np.testing.assert_array_equal(g[:8 * (ocp.N - 1)], lam_g[8:8 * ocp.N])
    np.testing.assert_array_equal(g[8 * (ocp.N - 1):], lam_g[8 * (ocp.N - 1):])
    np.testing.assert_array_equal(x[:9 * (ocp.N - 1)], lam_x[9:])
    np.testing.assert_array_equal(x[9 * (ocp.N - 1):], lam_x[9 * (ocp.N - 1):])


def test_with_the_input_delay_it_plans_from_the_state_one_sample_ahead():
    """input_delay_steps = 1: each step solves the OCP from the measured state predicted over
    one sample with the torque in flight (zero first, then the last command), as python-rti
    and the C controllers do. So it answers as the undelayed controller answers that
    predicted state, step after step (the same NLPs from the same warm starts; measured: the
    same torques to the bit), on 20 steps of `paper` on the delayed plant."""
    from attitude_nmpc.problem.model import build_model
    from attitude_nmpc.simulation.plant import Plant, PlantOptions
    delayed = make_controller("python-ipopt", CONFIG.with_changes(input_delay_steps=1))
    undelayed = make_controller("python-ipopt", CONFIG)
    model = build_model(CONFIG, undelayed.design)
    plant = Plant(CONFIG, PlantOptions(input_delay=True))
    scenario = paper(CONFIG)
    in_flight = np.zeros(3)
    for k in range(20):
        x = plant.measure()
        d = delayed.step(x, scenario.eta_d(k))
        u = undelayed.step(as_array(model.rk4(x, in_flight)), scenario.eta_d(k))
        assert d.status == u.status
        np.testing.assert_allclose(d.u, u.u, rtol=0, atol=1e-12 * U_MAX.max())
        in_flight = d.u
        plant.advance(d.u)
    assert not np.allclose(in_flight, 0.0)  # the torque in flight did act on the prediction
