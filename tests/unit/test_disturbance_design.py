"""The design stage of the [disturbance] table (issue 12): its validation, Procedure 1 on the
torque left for control, and the disturbance estimator with its certificate."""
from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from attitude_nmpc import api, cli
from attitude_nmpc.api import design, refusals
from attitude_nmpc.config import ConfigError, load_config
from attitude_nmpc.design.procedure import sampled_closed_loop_matrix
from attitude_nmpc.design.estimator import envelope_grid, error_matrices, rate_input_jacobian
from attitude_nmpc.problem.model import as_array, build_model

from helpers import crazyflie
from helpers.paths import CRAZYFLIE_TOML, PAPER_TOML


PAPER_TEXT = PAPER_TOML.read_text(encoding="utf-8")
INERTIA = np.array([1.4e-5, 1.4e-5, 2.2e-5])  # examples/paper.toml
TORQUE_MAX = np.array([43e-4, 43e-4, 17e-4])
ANGLE_MAX = math.radians(5.0)
DELTA = 0.01
QUARTER = np.array([10.75e-4, 10.75e-4, 4.25e-4])  # 25 % of TORQUE_MAX
# Leaves 1e-9 N m for control on every axis: eps_max (20) ~ 1e-9 / 22e-6 = 4.5e-5 rad, half
# of the 1e-3 angle_max = 8.7e-5 rad that a usable terminal set needs.
TOO_LARGE = "[42.99999e-4, 42.99999e-4, 16.99999e-4]"


def with_table(tmp_path, table: str, name="disturbed.toml"):
    path = tmp_path / name
    path.write_text(PAPER_TEXT + "\n[disturbance]\n" + table + "\n", encoding="utf-8")
    return path


def config_error(tmp_path, table: str) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_config(with_table(tmp_path, table))
    return info.value


@pytest.fixture(scope="module")
def quarter_config(tmp_path_factory):
    return load_config(with_table(tmp_path_factory.mktemp("quarter"),
                                  "torque_max = [10.75e-4, 10.75e-4, 4.25e-4]"))


@pytest.fixture(scope="module")
def quarter(quarter_config):
    return design(quarter_config)


@pytest.fixture(scope="module")
def nominal():
    return design(load_config(PAPER_TOML))


# ---------------------------------------------------------------------------------------
# Configuration
# ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("table, key, shown, reason", [
    ("torque_max = [1e-4, -1e-4, 1e-4]", "disturbance.torque_max[1]", "-0.0001",
     "must be >= 0"),
    ("torque_max = [1e-4, nan, 1e-4]", "disturbance.torque_max[1]", "nan",
     "expected a finite number"),
    ("torque_max = [inf, 1e-4, 1e-4]", "disturbance.torque_max[0]", "inf",
     "expected a finite number"),
    ("torque_max = [1e-4, 1e-4]", "disturbance.torque_max", "[0.0001, 0.0001]",
     "expected 3 numbers, got 2"),
    ("torque_max = [1e-4, 1e-4, 17e-4]", "disturbance.torque_max[2]", "0.0017",
     "must be below constraints.torque_max[2] = 0.0017"),
    ("torque_max = [50e-4, 1e-4, 1e-4]", "disturbance.torque_max[0]", "0.005",
     "must be below constraints.torque_max[0] = 0.0043"),
    ("torque_max = 1e-4", "disturbance.torque_max", "0.0001", "expected a list of 3 numbers"),
    ("estimator_bandwidth = 10.0", "disturbance.torque_max", "(missing)",
     "required key is missing"),
    ("torque_max = [1e-4, 1e-4, 1e-4]\nestimator_bandwidth = 0.0",
     "disturbance.estimator_bandwidth", "0.0", "must be in (0, pi / controller.sample_time]"),
    # pi / 0.01 s = 314.159 rad/s, the Nyquist frequency.
    ("torque_max = [1e-4, 1e-4, 1e-4]\nestimator_bandwidth = 315.0",
     "disturbance.estimator_bandwidth", "315.0", "= (0, 314.159] rad/s"),
    ("torque_max = [1e-4, 1e-4, 1e-4]\nbandwidth = 5.0", "disturbance.bandwidth", "5.0",
     "unknown key"),
])
def test_bad_disturbance_tables_are_config_errors(tmp_path, table, key, shown, reason):
    error = config_error(tmp_path, table)
    message = str(error)
    assert error.key == key
    assert f"{key} = {shown}: " in message and reason in message
    assert "\n" not in message


def test_a_bad_table_is_exit_2_in_design_and_generate(tmp_path, capsys):
    path = with_table(tmp_path, "torque_max = [1e-4, -1e-4, 1e-4]")
    assert cli.main(["design", str(path)]) == 2
    assert cli.main(["generate", str(path), "-o", str(tmp_path / "out"), "--force"]) == 2
    assert "disturbance.torque_max[1] = -0.0001: must be >= 0" in capsys.readouterr().err


def test_the_table_loads_with_its_default_bandwidth(quarter_config):
    assert quarter_config.disturbance.torque_max == tuple(QUARTER)
    assert quarter_config.disturbance.estimator_bandwidth == 10.0


def test_with_changes_keeps_the_bandwidth_below_nyquist(quarter_config):
    # 10 rad/s is above pi / 0.5 s = 6.28 rad/s.
    with pytest.raises(ConfigError) as info:
        quarter_config.with_changes(sample_time=0.5)
    assert info.value.key == "disturbance.estimator_bandwidth"


# ---------------------------------------------------------------------------------------
# Without the table: today's design
# ---------------------------------------------------------------------------------------

def test_without_the_table_the_design_is_todays(nominal):
    assert load_config(PAPER_TOML).disturbance is None
    assert nominal.estimator is None
    np.testing.assert_array_equal(nominal.control_torque_max, TORQUE_MAX)
    # The bits of eps_max (20) and L (23) of the design before the table existed (commit
    # 4fc73b9): plain IEEE arithmetic, no LAPACK, so they are the same on every platform.
    assert nominal.eps_max.hex() == "0x1.09c0187324215p+3"
    assert nominal.L.hex() == "0x1.ad1dabb765012p-24"


@pytest.mark.slow  # a design of its own, or a code generation: seconds
def test_a_zero_bound_gives_the_nominal_procedure_1_bit_for_bit(tmp_path, nominal):
    zero = design(load_config(with_table(tmp_path, "torque_max = [0.0, 0.0, 0.0]")))
    for name in ("C", "M", "eps_max", "L", "K", "A_K", "S", "Q", "R", "R_star",
                 "P_continuous", "P_discrete", "eps_rate_bound", "control_torque_max"):
        assert np.asarray(getattr(zero, name)).tobytes() == \
            np.asarray(getattr(nominal, name)).tobytes(), name
    assert zero.estimator is not None


def test_without_the_table_the_json_has_no_disturbance_entry(capsys):
    assert cli.main(["design", str(PAPER_TOML), "--json"]) == 0
    assert "disturbance" not in json.loads(capsys.readouterr().out)


# ---------------------------------------------------------------------------------------
# Procedure 1 on the torque left for control
# ---------------------------------------------------------------------------------------

def constants_by_hand():
    """C (18) and M (19) of the paper's vehicle, from the inertia, apart from design.py."""
    jx, jy, jz = INERTIA
    root = math.sqrt(1 + math.sin(ANGLE_MAX) ** 2)
    C = np.array([jx * root, jy, jz])
    M = 0.5 * np.array([jx + 2 * abs(jz - jy), 2 * jy + 2 * root * abs(jz - jx),
                        2 * jz + 2 * root * abs(jx - jy)])
    return C, M


def test_eps_max_and_L_with_the_reduced_box(quarter):
    np.testing.assert_array_equal(quarter.control_torque_max, TORQUE_MAX - QUARTER)
    C, M = constants_by_hand()
    # Yaw binds (20): J_z = 22e-6 is both C_z and M_z, so eps^2 + eps = 12.75e-4 / 22e-6.
    ratio = (17e-4 - 4.25e-4) / 22e-6
    eps_yaw = (-1 + math.sqrt(1 + 4 * ratio)) / 2
    assert C[2] == M[2] == 22e-6
    roots = [(-c + math.sqrt(c * c + 4 * m * u)) / (2 * m)
             for c, m, u in zip(C, M, TORQUE_MAX - QUARTER)]
    assert min(roots) == roots[2]
    # Two evaluations of the same root of (20): round-off of a sqrt and a division, ~1e-16.
    assert quarter.eps_max == pytest.approx(eps_yaw, rel=1e-14)
    assert quarter.eps_max == pytest.approx(7.12919, abs=5e-6)  # the printed figure
    L = sum((c + m * eps_yaw) ** 2 for c, m in zip(C, M))  # (23)
    assert quarter.L == pytest.approx(L, rel=1e-13)
    assert quarter.L == pytest.approx(7.5884e-8, rel=1e-4)


def test_R_star_and_P_with_the_reduced_box(quarter, nominal):
    # (38) with equality: R* = max eig(R) L S, smaller than today's by L / L_nominal.
    np.testing.assert_allclose(quarter.R_star, 0.01 * quarter.L * quarter.S, rtol=1e-14)
    A_K, A_d = quarter.A_K, sampled_closed_loop_matrix(quarter.K, DELTA)
    stage = quarter.Q + quarter.R_star
    P_c, P_d = quarter.P_continuous, quarter.P_discrete
    # The Lyapunov equations (37) and docs/method.md §7 hold to the round-off of a 6x6 solve with
    # O(1) entries, ~1e-15.
    assert np.max(np.abs(A_K.T @ P_c + P_c @ A_K + stage)) < 1e-12
    assert np.max(np.abs(A_d.T @ P_d @ A_d - P_d + 1.01 * DELTA * stage)) < 1e-12
    # Both P are monotone in the stage weight: the smaller R* gives a smaller P. R* is ~1e-9
    # of Q, so P moves by about that much, far above the round-off of the solve.
    for reduced, today in ((P_c, nominal.P_continuous), (P_d, nominal.P_discrete)):
        gap = np.linalg.eigvalsh(today - reduced)
        assert gap[0] > -1e-14 and gap[-1] > 1e-10


def test_the_certificates_use_the_reduced_box(quarter_config, quarter):
    certification = api.certify(quarter_config, quarter)
    assert certification.all_hold
    # C2 (20)-(22) at the hover set point, whose eps is the angle room 5 deg (33).
    C, M = constants_by_hand()
    usage = (C * ANGLE_MAX + M * ANGLE_MAX**2) / (TORQUE_MAX - QUARTER)
    assert certification["C2_bound"].margin == pytest.approx(1 - np.max(usage), rel=1e-12)
    names = [c.name for c in certification.certificates]
    assert names[-3:] == ["reduced_terminal_set", "estimator_spectral_radius",
                          "estimator_contraction"]


# ---------------------------------------------------------------------------------------
# The disturbance estimator and its certificate
# ---------------------------------------------------------------------------------------

def test_the_gain_inverts_the_hover_prediction(quarter):
    # At the level hover the held torque moves the rates by delta J^-1 v (the Coriolis terms
    # are quadratic in the rates), so K_o = (1 - p) J / delta with p = exp(-10 * 0.01).
    e = quarter.estimator
    pole = math.exp(-0.1)
    assert e.pole == pytest.approx(pole, rel=1e-15)
    np.testing.assert_allclose(e.gain, np.diag((1 - pole) * INERTIA / DELTA), rtol=1e-12,
                               atol=1e-18)
    np.testing.assert_array_equal(e.bound, QUARTER)


def set_point_radius_by_hand(angle_max, pole):
    """The worst spectral radius at the set points of the 7 x 7 grid of angles, apart from
    estimator.py. At a set point (x = [eta_d, 0], net torque 0) the rate Jacobian of RK4 is
    delta W^-1(eta) J^-1 (3), so the error matrix is I - (1 - p) J W^-1 J^-1."""
    J = np.diag(INERTIA)
    s, c, t = math.sin, math.cos, math.tan
    worst = 0.0
    for phi in np.linspace(-angle_max, angle_max, 7):
        for theta in np.linspace(-angle_max, angle_max, 7):
            W_inv = np.array([[1, s(phi) * t(theta), c(phi) * t(theta)],
                              [0, c(phi), -s(phi)],
                              [0, s(phi) / c(theta), c(phi) / c(theta)]])
            E = np.eye(3) - (1 - pole) * J @ W_inv @ np.linalg.inv(J)
            worst = max(worst, np.max(np.abs(np.linalg.eigvals(E))))
    return worst


def test_the_set_point_certificate_by_hand(quarter):
    e = quarter.estimator
    # RK4 with the torque held reproduces delta W^-1 J^-1 up to round-off at an
    # equilibrium; eigenvalues of a 3x3 to ~1e-15.
    assert e.set_point_spectral_radius.value == \
        pytest.approx(set_point_radius_by_hand(ANGLE_MAX, e.pole), abs=1e-12)
    assert e.set_point_spectral_radius.value > e.pole  # the tilt couples the axes


@pytest.mark.slow  # a design of its own, or a code generation: seconds
def test_a_near_deadbeat_gain_fails_at_steep_tilts(tmp_path, capsys):
    # 300 rad/s (p = 0.05) inverts the hover prediction almost in one sample; at 60 deg the
    # tilt makes J W^-1 J^-1 far from I, and the error grows: rho = 1.175 at the set points.
    path = tmp_path / "steep.toml"
    path.write_text(PAPER_TEXT.replace("angle_max_deg = 5.0", "angle_max_deg = 60.0")
                    + "\n[disturbance]\ntorque_max = [1e-4, 1e-4, 1e-4]\n"
                    "estimator_bandwidth = 300.0\n", encoding="utf-8")
    config = load_config(path)
    d = design(config)
    e = d.estimator
    assert e.set_point_spectral_radius.value == \
        pytest.approx(set_point_radius_by_hand(math.radians(60), e.pole), abs=1e-12)
    assert e.set_point_spectral_radius.value > 1.17
    certification = api.certify(config, d)
    assert not certification["estimator_spectral_radius"].holds
    assert not certification["estimator_contraction"].holds
    assert certification["estimator_spectral_radius"].margin == \
        pytest.approx(1 - e.spectral_radius.value, rel=1e-15)


@pytest.mark.slow  # a design of its own, or a code generation: seconds
def test_the_estimator_is_certified_on_the_crazyflie(tmp_path):
    # 25 % of the Crazyflie's torque_max; its 20 deg angle limit couples the axes more.
    quarter = [0.25 * u for u in load_config(CRAZYFLIE_TOML).constraints.torque_max]
    text = (crazyflie.lag_free_text()  # the rigid body's design, its own table below
            + f"\n[disturbance]\ntorque_max = [{', '.join(map(repr, quarter))}]\n")
    path = tmp_path / "crazyflie.toml"
    path.write_text(text, encoding="utf-8")
    config = load_config(path)
    d = design(config)
    certification = api.certify(config, d)
    assert certification.all_hold
    # Measured: rho 0.91261, ||.||_2 0.93701 (`attitude-nmpc design`).
    assert d.estimator.spectral_radius.value == pytest.approx(0.91261, abs=1e-5)
    assert d.estimator.contraction.value == pytest.approx(0.93701, abs=1e-5)


def test_the_envelope_certificate(quarter):
    e = quarter.estimator
    assert e.grid_points == 7 * 7 * 5**3 * 3**3
    # Measured on examples/paper.toml with the 25 % table (printed by `design`).
    assert e.spectral_radius.value == pytest.approx(0.909815, abs=1e-6)
    assert 1 - e.spectral_radius.value > 0.09  # the margin
    assert e.contraction.value == pytest.approx(0.912925, abs=1e-6)
    # The set points are part of the envelope, and rho <= ||.||_2 at every point.
    assert e.set_point_spectral_radius.value <= e.spectral_radius.value <= e.contraction.value
    # The worst point is on the edge of the envelope: a 5 deg tilt, fast rates, full torque.
    at = e.spectral_radius.at
    assert abs(at.x[1]) == pytest.approx(ANGLE_MAX, rel=1e-15)
    np.testing.assert_allclose(np.abs(at.net_torque), TORQUE_MAX + QUARTER, rtol=1e-15)


def test_psi_does_not_enter_the_error_dynamics(quarter_config, quarter):
    model = build_model(quarter_config, quarter)
    G = rate_input_jacobian(model)
    x, v = envelope_grid(model, quarter_config)
    picked = np.random.default_rng(3).choice(len(x), 200, replace=False)
    x, v = x[picked], v[picked]
    turned = x.copy()
    turned[:, 2] = np.random.default_rng(4).uniform(-math.pi, math.pi, len(x))
    np.testing.assert_array_equal(error_matrices(G, quarter.estimator.gain, turned, v),
                                  error_matrices(G, quarter.estimator.gain, x, v))


def test_the_augmented_observer_has_the_same_spectrum(quarter_config, quarter):
    # The filtered observer of z = (x, d) with gain M_o = [I; K_o Pi]: its 9x9 error
    # matrix A_aug (I - M_o C) has the eigenvalues of I - K_o G and six zeros (estimator.py).
    model = build_model(quarter_config, quarter)
    e = quarter.estimator
    G = rate_input_jacobian(model)
    M = np.vstack([np.eye(6), np.hstack([np.zeros((3, 3)), e.gain])])
    C = np.hstack([np.eye(6), np.zeros((6, 3))])
    for worst in (e.set_point_spectral_radius, e.spectral_radius, e.contraction):
        x, v = worst.at.x, worst.at.net_torque
        _, A, B = (np.array(m) for m in model.rk4_jacobians(x, v))
        A_aug = np.block([[A, B], [np.zeros((3, 6)), np.eye(3)]])
        augmented = np.sort(np.abs(np.linalg.eigvals(A_aug @ (np.eye(9) - M @ C))))
        reduced = np.sort(np.abs(np.linalg.eigvals(error_matrices(G, e.gain, x[None],
                                                                  v[None])[0])))
        # Eigenvalues of 9x9 and 3x3 matrices of norm ~1 (B ~ 700 times K_o ~ 1e-4):
        # round-off ~1e-16, measured 2e-16 for the zeros.
        np.testing.assert_allclose(augmented[6:], reduced, atol=1e-12)
        np.testing.assert_allclose(augmented[:6], 0.0, atol=1e-12)
    at = e.spectral_radius.at
    assert np.max(np.abs(np.linalg.eigvals(error_matrices(
        G, e.gain, at.x[None], at.net_torque[None])[0]))) == e.spectral_radius.value


def test_the_observer_contracts_on_the_nonlinear_model(quarter_config, quarter):
    # The law of estimator.py on the RK4 model with a constant torque of 20 % of torque_max,
    # under a stiff PD loop (2500 / s^2, 100 / s, with -d_hat) that keeps the state in the
    # envelope of the certificate: each step shrinks ||d - d_hat|| by at most the certified
    # worst ||I - K_o G||_2.
    model = build_model(quarter_config, quarter)
    e = quarter.estimator
    d = 0.2 * TORQUE_MAX * np.array([1.0, -1.0, 1.0])
    eta_d = np.array([0.02, -0.03, 0.05])
    x, d_hat, ratios, omegas = np.zeros(6), np.zeros(3), [], []
    for _ in range(300):
        u = np.clip(-d_hat + INERTIA * (-2500 * (x[:3] - eta_d) - 100 * x[3:]), -TORQUE_MAX,
                    TORQUE_MAX)
        x_next = as_array(model.rk4(x, u + d))  # the plant
        predicted = as_array(model.rk4(x, u + d_hat))
        d_next = np.clip(d_hat + e.gain @ (x_next[3:] - predicted[3:]), -e.bound, e.bound)
        ratios.append(np.linalg.norm(d - d_next) / np.linalg.norm(d - d_hat))
        x, d_hat = x_next, d_next
        omegas.append(as_array(model.body_rates(x)))
        assert np.max(np.abs(x[:2])) <= ANGLE_MAX
    assert np.max(np.abs(omegas)) <= 2.0  # rate_max, on all three axes
    assert e.pole - 1e-3 < np.max(ratios) <= e.contraction.value  # measured 0.9061
    # 300 steps at 0.905 per step: 1e-13 of the initial error, near the double round-off of
    # the rate prediction error (~1e-16 rad/s against the 70 rad/s^2 d / J).
    assert np.linalg.norm(d - d_hat) <= 1e-12 * np.linalg.norm(d)


@pytest.mark.slow  # a design of its own, or a code generation: seconds
def test_a_slower_estimator_has_a_pole_nearer_one(tmp_path):
    slow = design(load_config(with_table(
        tmp_path, "torque_max = [1e-4, 1e-4, 1e-4]\nestimator_bandwidth = 2.0"))).estimator
    assert slow.pole == pytest.approx(math.exp(-0.02), rel=1e-15)
    assert slow.pole < slow.spectral_radius.value < 1


# ---------------------------------------------------------------------------------------
# The commands
# ---------------------------------------------------------------------------------------

@pytest.mark.slow  # a design of its own, or a code generation: seconds
def test_design_prints_the_reduced_figures_and_the_estimator(tmp_path, capsys, quarter):
    path = with_table(tmp_path, "torque_max = [10.75e-4, 10.75e-4, 4.25e-4]")
    assert cli.main(["design", str(path)]) == 0
    out = capsys.readouterr().out
    for text in ("torque_max - d_max = [0.003225 0.003225 0.001275] N m",
                 "eps_max (20)  7.1292", "L (23)        7.5884e-08",
                 "error eigenvalue at the level hover exp(-bandwidth delta) = 0.90484",
                 "over the envelope    0.90982 (margin 9.018e-02) at phi = -1.67 deg, "
                 "theta = -5.00 deg",
                 "PASS  estimator_spectral_radius", "PASS  estimator_contraction",
                 "PASS  reduced_terminal_set", "all certificates hold"):
        assert text in out, text

    assert cli.main(["design", str(path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["eps_max"] == quarter.eps_max and report["L"] == quarter.L
    np.testing.assert_array_equal(report["P"], quarter.P_discrete)
    entry = report["disturbance"]
    np.testing.assert_array_equal(entry["torque_max"], QUARTER)
    np.testing.assert_array_equal(entry["control_torque_max"], TORQUE_MAX - QUARTER)
    estimator = entry["estimator"]
    np.testing.assert_array_equal(estimator["gain"], quarter.estimator.gain)
    assert estimator["spectral_radius"]["value"] == quarter.estimator.spectral_radius.value
    np.testing.assert_array_equal(estimator["spectral_radius"]["x"],
                                  quarter.estimator.spectral_radius.at.x)
    assert report["certificates"]["estimator_spectral_radius"]["margin"] == \
        pytest.approx(1 - quarter.estimator.spectral_radius.value, rel=1e-15)


@pytest.mark.slow  # a design of its own, or a code generation: seconds
def test_a_bound_that_leaves_no_terminal_set_fails_design_and_generate(tmp_path, capsys):
    path = with_table(tmp_path, f"torque_max = {TOO_LARGE}")
    config = load_config(path)
    d = design(config)
    certification = api.certify(config, d)
    assert [c.name for c in certification.certificates if not c.holds] == \
        ["reduced_terminal_set"]
    # eps_max (20) on 1e-9 N m: yaw binds, 22e-6 (eps + eps^2) = 1e-9.
    assert d.eps_max == pytest.approx(4.545e-5, rel=1e-3)
    assert certification["reduced_terminal_set"].margin == \
        pytest.approx(d.eps_max / ANGLE_MAX - 1e-3, rel=1e-12)

    assert cli.main(["design", str(path)]) == 1
    assert "FAILED: reduced_terminal_set" in capsys.readouterr().out
    out = tmp_path / "out"
    assert cli.main(["generate", str(path), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "refused" in err and "torque_max - disturbance.torque_max" in err
    assert "certificate reduced_terminal_set fails" in err
    assert "impossible limits" in err
    assert not out.exists()


@pytest.mark.slow  # a design of its own, or a code generation: seconds
def test_the_quarter_bound_is_not_refused(quarter_config):
    assert refusals(quarter_config) == []


@pytest.mark.slow  # a design of its own, or a code generation: seconds
def test_a_refused_bound_is_generated_with_force(tmp_path, capsys):
    path = with_table(tmp_path, f"torque_max = {TOO_LARGE}")
    out = tmp_path / "out"
    assert cli.main(["generate", str(path), "-o", str(out), "--force"]) == 0
    assert "warning" in capsys.readouterr().err
    header = (out / "paper_quad_internal.h").read_text()
    # The generated terminal radius is that of the reduced box (the C has no estimator yet).
    literal = re.search(r"#define PAPER_QUAD_EPS_MAX\s+\(?([0-9.e+-]+)", header)
    assert float(literal.group(1)) == pytest.approx(design(load_config(path)).eps_max,
                                                    rel=1e-15)
