"""The closed-loop runner (closed_loop.py) and the metrics of a run (metrics.py), with the ctc
baseline and scripted controllers."""
import math
from dataclasses import replace

import numpy as np
import pytest

from attitude_nmpc import statuses
from attitude_nmpc.simulation.closed_loop import ClosedLoopError, run_closed_loop
from attitude_nmpc.controllers.base import InputRefused
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.base import StepResult
from attitude_nmpc.controllers.registry import make_controller
from attitude_nmpc.design.procedure import design, sampled_closed_loop_matrix
from attitude_nmpc.simulation.metrics import compute_metrics
from attitude_nmpc.problem.model import as_array, build_model
from attitude_nmpc.simulation.plant import PlantOptions
from attitude_nmpc.simulation.scenarios import Scenario, paper, steps

from helpers.paths import PAPER_TOML

CONFIG = load_config(PAPER_TOML)
U_MAX = np.array(CONFIG.constraints.torque_max)
DT = CONFIG.controller.sample_time


class Scripted:
    """A controller that returns torques from a function of the step index."""

    name = "scripted"

    def __init__(self, torque, details=lambda k: {}):
        self.torque, self.details, self.k, self.resets = torque, details, 0, 0

    def reset(self):
        self.k, self.resets = 0, self.resets + 1

    def step(self, x, eta_d):
        k, self.k = self.k, self.k + 1
        return StepResult(u=self.torque(k), status=statuses.CERTIFIED, eps=0.01,
                          solve_us=float(k), solves=k % 3, details=self.details(k))


def level_scenario(length=20):
    return Scenario("level", DT, np.array([0.0]), np.zeros((1, 3)), length)


@pytest.fixture(scope="module")
def ctc_paper():
    return run_closed_loop(CONFIG, make_controller("ctc", CONFIG), paper(CONFIG), 200,
                           progress=False)


def test_ctc_follows_the_sampled_computed_torque_loop():
    """Under (7)-(8) the vehicle is a double integrator per axis driven by mu = K (x - x_e)
    (the paper's linearization effect): with mu held, x+ - x_e = A_d (x - x_e). What this
    neglects is W(eta) and the bias of (6) changing within a sample: eta_ddot differs from the
    held mu by about |mu| |eta_dot| delta ~ 0.02 * 0.015 * 0.01 = 3e-6 rad/s^2, i.e. 3e-8 rad/s
    per sample, which the loop accumulates over its time constant (~200 samples) to at most
    ~1e-5. The trajectory itself is ~1.7e-2 (1 deg), so a wrong gain, sign or W would show.
    Roll and pitch of `paper` only: its 30 deg yaw makes the neglected terms larger."""
    s = paper(CONFIG)
    roll_pitch = Scenario("paper roll and pitch", DT, s.times, s.setpoints * [1, 1, 0],
                          s.length)
    tr = run_closed_loop(CONFIG, make_controller("ctc", CONFIG), roll_pitch, 200,
                         progress=False)
    A_d = sampled_closed_loop_matrix(design(CONFIG).K, DT)
    x, predicted = np.zeros(6), []
    for eta_d in tr.eta_d:
        predicted.append(x)
        x_e = np.r_[eta_d, np.zeros(3)]
        x = x_e + A_d @ (x - x_e)
    predicted = np.array(predicted)
    np.testing.assert_allclose(np.c_[tr.eta, tr.eta_dot], predicted, rtol=0, atol=1e-5)
    assert np.max(np.abs(predicted[:, :3])) > 0.015

    # The metrics of the run, against the same independent prediction (1e-5 rad = 6e-4 deg).
    m = compute_metrics(tr, CONFIG)
    err = np.degrees(np.sqrt(np.mean((predicted[:, :3] - tr.eta_d) ** 2, axis=0)))
    np.testing.assert_allclose(m["rms_angle_error_deg"], err, rtol=0, atol=1e-3)
    np.testing.assert_allclose(m["max_abs_angle_deg"],
                               np.degrees(np.max(np.abs(predicted[:, :2]), axis=0)), atol=1e-3)


def test_ctc_run_metrics(ctc_paper):
    tr = ctc_paper
    m = compute_metrics(tr, CONFIG)
    assert m["steps"] == 200 and m["controller"] == "ctc" and m["config"] == "paper_quad"
    assert m["scenario"] == "paper"
    ctc = statuses.FALLBACK_LAW
    assert m["status_counts"][str(ctc)] == {"count": 200, "message": statuses.status_message(ctc)}
    assert m["status_counts"]["0"]["count"] == 0 and m["certified_steps"] == 0
    assert m["solves_per_step"] == {"mean": 0.0, "max": 0}
    assert all(n == 0 for n in m["constraint_violations"].values())
    # eps (33) of every step, from the set point: the angle term binds (docs/method.md §6 item 9).
    angle_room = CONFIG.constraints.angle_max - np.max(np.abs(tr.eta_d[:, :2]), axis=1)
    np.testing.assert_array_equal(tr.eps, np.minimum(angle_room, design(CONFIG).eps_max))
    # The slow gains keep the CTC torques far from saturation: on yaw, J_z (|K_psi| |e_psi| +
    # |K_dpsi| |dpsi|) < 2.2e-5 (0.5 * 0.5 + 0.8 * 0.2) = 1e-5 N m, 0.6 % of u_max. So the
    # applied torque is the law's own output, kept in the details.
    np.testing.assert_array_equal(tr.details["u_ctc"], tr.u)
    assert 0 < max(m["max_torque_ratio"]) < 1e-2
    np.testing.assert_allclose(m["max_torque_ratio"], np.max(np.abs(tr.u), axis=0) / U_MAX,
                               rtol=1e-15)
    # The rates are the true body rates omega = W(eta) eta_dot (model.py's W, written apart).
    model = build_model(CONFIG, design(CONFIG))
    omega = np.array([as_array(model.body_rates(x)) for x in np.c_[tr.eta, tr.eta_dot]])
    np.testing.assert_allclose(tr.omega, omega, rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(m["max_abs_rate"], np.max(np.abs(omega[:, :2]), axis=0),
                               rtol=1e-12)
    assert m["solve_us"]["min"] <= m["solve_us"]["median"] <= m["solve_us"]["max"]
    np.testing.assert_allclose(m["solve_us"]["mean"], np.mean(tr.solve_us), rtol=1e-12)


def test_saturated_ctc_meets_the_torque_bound_exactly():
    """With torque limits of 1e-8 N m, 30 times below what the first set-point jump asks for
    (J_x |K_phi| 2.5 deg = 3e-7 N m), the law saturates: the applied torque sits on the
    bound, which is no violation."""
    weak = replace(CONFIG, constraints=replace(CONFIG.constraints,
                                               torque_max=(1e-8, 1e-8, 1e-8)))
    tr = run_closed_loop(weak, make_controller("ctc", weak), steps(weak), 400, progress=False)
    m = compute_metrics(tr, weak)
    assert m["max_torque_ratio"] == [1.0, 1.0, 1.0]
    assert m["constraint_violations"]["u_phi"] == 0
    assert np.max(np.abs(tr.details["u_ctc"][:, 0])) > 20 * 1e-8


def test_violations_are_counted_beyond_the_relative_tolerance():
    """u_phi at (1 + 2e-6) u_max for one sample, then (1 + 5e-7) u_max back: only the first is
    beyond the 1e-6 tolerance. The rate then reaches u t / J = 3.07 rad/s > 2 rad/s, at one
    sample instant."""
    ratios = {0: 1 + 2e-6, 1: -(1 + 5e-7)}
    controller = Scripted(lambda k: np.array([ratios.get(k, 0.0) * U_MAX[0], 0.0, 0.0]))
    tr = run_closed_loop(CONFIG, controller, level_scenario(), progress=False)
    m = compute_metrics(tr, CONFIG)
    assert m["constraint_violations"]["u_phi"] == 1
    assert m["constraint_violations"]["omega_x"] == 1
    omega_x = (1 + 2e-6) * U_MAX[0] * DT / CONFIG.vehicle.inertia[0]
    np.testing.assert_allclose(tr.omega[1, 0], omega_x, rtol=1e-12)
    assert m["max_constraint_ratio"]["u_phi"] == pytest.approx(1 + 2e-6, rel=1e-15)
    assert m["constraint_violations"]["phi"] == 0
    assert compute_metrics(tr, CONFIG, tolerance=1e-7)["constraint_violations"]["u_phi"] == 2


def test_details_are_kept_without_knowing_them():
    def details(k):
        d = {"iterations": k, "message": "ok" if k % 4 else "restart",
             "multipliers": np.array([k, -k])}
        if k % 2 == 0:
            d["sometimes"] = 0.5 * k
        return d

    controller = Scripted(lambda k: np.zeros(3), details)
    tr = run_closed_loop(CONFIG, controller, level_scenario(8), progress=False)
    np.testing.assert_array_equal(tr.details["iterations"], np.arange(8))
    assert tr.details["multipliers"].shape == (8, 2)
    np.testing.assert_array_equal(tr.details["multipliers"][:, 1], -np.arange(8))
    np.testing.assert_array_equal(tr.details["sometimes"],
                                  [0, np.nan, 1, np.nan, 2, np.nan, 3, np.nan])
    assert tr.details["message"].dtype == object
    assert list(tr.details["message"][:5]) == ["restart", "ok", "ok", "ok", "restart"]
    np.testing.assert_array_equal(tr.solves, np.arange(8) % 3)
    np.testing.assert_array_equal(tr.solve_us, np.arange(8))


def test_controller_is_reset_and_sees_the_measurement():
    seen = []

    class Recording(Scripted):
        def step(self, x, eta_d):
            seen.append((x.copy(), eta_d.copy()))
            return super().step(x, eta_d)

    controller = Recording(lambda k: np.array([1e-5, 0.0, 0.0]))
    options = PlantOptions(angle_noise=1e-3, gyro_noise=1e-2, seed=9)
    tr = run_closed_loop(CONFIG, controller, paper(CONFIG), 30, options, progress=False)
    assert controller.resets == 1
    np.testing.assert_array_equal([x for x, _ in seen], tr.x_measured)
    np.testing.assert_array_equal([e for _, e in seen], tr.eta_d)
    noise = tr.x_measured[:, :3] - tr.eta
    assert 0 < np.std(noise) < 3e-3
    again = run_closed_loop(CONFIG, Recording(lambda k: np.array([1e-5, 0.0, 0.0])),
                            paper(CONFIG), 30, options, progress=False)
    np.testing.assert_array_equal(again.x_measured, tr.x_measured)  # seeded


def test_input_delay_in_the_loop():
    tr = run_closed_loop(CONFIG, make_controller("ctc", CONFIG), steps(CONFIG), 150,
                         PlantOptions(input_delay=True), progress=False)
    np.testing.assert_array_equal(tr.u[0], np.zeros(3))
    np.testing.assert_array_equal(tr.u[1:], tr.u_command[:-1])
    assert np.any(tr.u_command[100] != 0)


def test_default_length_and_final_state():
    controller = Scripted(lambda k: np.array([1e-5, 0.0, 0.0]))
    tr = run_closed_loop(CONFIG, controller, level_scenario(12), progress=False)
    assert tr.steps == 12
    np.testing.assert_allclose(tr.t, DT * np.arange(12), rtol=1e-15)
    # From rest under a constant torque: omega_x(t) = u t / J at the end of the run.
    np.testing.assert_allclose(tr.final_state[3], 1e-5 * 12 * DT / CONFIG.vehicle.inertia[0],
                               rtol=1e-12)


def test_a_non_finite_torque_stops_the_run_with_the_completed_steps():
    controller = Scripted(lambda k: np.array([0.0, math.nan if k == 5 else 0.0, 0.0]))
    with pytest.raises(ClosedLoopError, match=r"step 5 \(t = 0.05 s\).*non-finite") as info:
        run_closed_loop(CONFIG, controller, level_scenario(), progress=False)
    assert info.value.trajectory.steps == 5


def test_a_refused_input_stops_the_run_with_the_completed_steps():
    class Refusing(Scripted):
        def step(self, x, eta_d):
            if self.k == 7:
                raise InputRefused("c_step refused its input: an absurd rate (status -6)")
            return super().step(x, eta_d)

    with pytest.raises(ClosedLoopError, match=r"step 7 .*refused its input") as info:
        run_closed_loop(CONFIG, Refusing(lambda k: np.zeros(3)), level_scenario(),
                        progress=False)
    assert info.value.trajectory.steps == 7


def test_a_torque_of_the_wrong_shape_stops_the_run():
    with pytest.raises(ClosedLoopError, match="shape"):
        run_closed_loop(CONFIG, Scripted(lambda k: np.zeros(2)), level_scenario(),
                        progress=False)


def test_gimbal_lock_stops_the_run():
    controller = Scripted(lambda k: np.array([0.0, U_MAX[1], 0.0]))
    with pytest.raises(ClosedLoopError, match="90 deg") as info:
        run_closed_loop(CONFIG, controller, level_scenario(100), progress=False)
    assert 0 < info.value.trajectory.steps < 100


def test_scenario_and_controller_sample_times_must_match():
    other = Scenario("coarse", 0.02, np.array([0.0]), np.zeros((1, 3)), 10)
    with pytest.raises(ValueError, match="sampled every 0.02 s"):
        run_closed_loop(CONFIG, Scripted(lambda k: np.zeros(3)), other, progress=False)
