"""Certificates: they hold on the paper's vehicle and the Crazyflie, the continuous terminal
weight fails the sampled decrease (docs/method.md §7), and bad tunings are reported as failing."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from attitude_nmpc import api
from attitude_nmpc.design.certificates import certify, sample_terminal_set
from attitude_nmpc.config import load_config
from attitude_nmpc.design.procedure import design
from attitude_nmpc.problem.model import build_model

from helpers.paths import EXAMPLES

PAPER_TEXT = (EXAMPLES / "paper.toml").read_text(encoding="utf-8")

NAMES = ["gains_negative", "eps_max_positive", "C1_bound", "C1_sampled", "C2_bound",
         "C2_sampled", "C3_invariance_lmi", "C3_sampled", "C4_lyapunov", "C4_sampled",
         "sampled_invariance", "sampled_decrease"]


@pytest.fixture(scope="module")
def paper_config():
    return load_config(EXAMPLES / "paper.toml")


@pytest.fixture(scope="module")
def paper(paper_config):
    return api.certify(paper_config)


@pytest.fixture(scope="module")
def crazyflie():
    return api.certify(load_config(EXAMPLES / "crazyflie.toml"))


def failing(certification):
    return [c.name for c in certification.certificates if not c.holds]


def invariance_lmi_eigenvalue(K_p, K_d):
    """Largest eigenvalue of A' S + S A for one axis, A = [[0, 1], [K_p, K_d]],
    S = I + k' k with k = [K_p, K_d]: the per-axis form of docs/method.md §6 item 6, computed
    here apart from design.py's 6x6 matrices."""
    A = np.array([[0.0, 1.0], [K_p, K_d]])
    k = np.array([[K_p, K_d]])
    S = np.eye(2) + k.T @ k
    return float(np.max(np.linalg.eigvalsh(A.T @ S + S @ A)))


def test_every_certificate_holds_on_the_paper_vehicle(paper):
    assert [c.name for c in paper.certificates] == NAMES
    assert failing(paper) == []
    assert paper.all_hold
    for c in paper.certificates:
        assert c.margin >= 0 and c.description


def test_every_certificate_holds_on_the_crazyflie(crazyflie):
    assert failing(crazyflie) == []
    assert crazyflie.all_hold
    assert crazyflie["sampled_decrease"].margin == \
        crazyflie.sampled_decrease_by_weight["discrete"].margin


def test_a_terminal_weight_scale_keeps_the_sampled_decrease(paper_config, paper):
    """docs/method.md §7: with V = s ||x - x_e||_P^2, s >= 1, the left side of the decrease
    condition is s (dV + delta l) - (s - 1) delta l, at most that of s = 1 wherever that one
    holds: the discrete weight keeps holding, with a margin no smaller (the same points); the
    continuous one, which fails by 6e-5 ||x - x_e||^2 at s = 1, holds at s = 10."""
    scaled = api.certify(paper_config.with_changes(terminal_weight_scale=10.0))
    assert failing(scaled) == []
    for weight in ("discrete", "continuous"):
        assert scaled.sampled_decrease_by_weight[weight].holds
    assert scaled.sampled_decrease_by_weight["discrete"].margin >= \
        paper.sampled_decrease_by_weight["discrete"].margin
    assert not paper.sampled_decrease_by_weight["continuous"].holds
    # the other certificates do not see the terminal weight
    for name in NAMES[:-1]:
        assert scaled[name].margin == paper[name].margin


def test_sampled_decrease_continuous_fails_discrete_holds(paper):
    """docs/method.md §7, over 20 000 samples: the continuous P violates the sampled decrease by
    about 6e-5 ||x - x_e||^2, the discrete one holds with -8.5e-6 ||x - x_e||^2. The worst of
    a finite sample approaches the supremum from below, so these are orders of magnitude."""
    continuous = paper.sampled_decrease_by_weight["continuous"]
    discrete = paper.sampled_decrease_by_weight["discrete"]
    assert not continuous.holds and 3e-5 < -continuous.margin < 1e-4
    assert discrete.holds and 3e-6 < discrete.margin < 3e-5
    assert paper["sampled_decrease"].margin == discrete.margin  # discrete is the default


def test_sampled_invariance_is_tight(paper):
    # docs/method.md §7: worst (x+ - x_e)' S (x+ - x_e) / eps^2 = 0.996, a margin of about 0.004.
    assert 0 < paper["sampled_invariance"].margin < 0.01


def test_analytic_margins(paper):
    # docs/method.md §6 item 6
    assert paper["C3_invariance_lmi"].margin == pytest.approx(0.3916, abs=1e-4)
    assert paper["C3_invariance_lmi"].margin == pytest.approx(
        -invariance_lmi_eigenvalue(-0.5, -0.8), rel=1e-12)
    # (37)-(38) hold, so C4's margin is how positive definite P is: eigenvalues of
    # [[1.45625, 1], [1, 1.3125]] are 0.381795 and 2.386955 (R* moves them by ~1e-9).
    assert paper["C4_lyapunov"].margin == pytest.approx(0.381795 / 2.386955, rel=1e-5)
    # gains: the one nearest zero is -0.5. eps terms: min(8.3047, 1.9924) / 5 deg.
    assert paper["gains_negative"].margin == 0.5
    assert paper["eps_max_positive"].margin == pytest.approx(1.99245 / np.radians(5),
                                                             rel=1e-5)


def test_sampled_margins_are_within_the_analytic_bounds(paper, paper_config):
    """The analytic checks bound the worst case over the whole terminal set, the sampled
    ones see a finite sample of it: the sampled margins can only be larger."""
    for name in ("C1", "C2"):
        assert paper[f"{name}_sampled"].margin >= paper[f"{name}_bound"].margin
    # Feedback linearization is exact, so d/dt e'Se = e'(A_K'S + SA_K)e <= lambda_max ||e||^2.
    assert paper["C3_sampled"].margin >= paper["C3_invariance_lmi"].margin - 1e-12
    # C4 on the model: d/dt V + l = -e'R*e + ||u||_R^2, between -lambda_max(R*) ||e||^2 and
    # 0 by (40), so the margin lies in [0, lambda_max(R*)] = [0, 1.9e-9].
    r_star_max = np.max(np.linalg.eigvalsh(design(paper_config).R_star))
    assert 0 < paper["C4_sampled"].margin <= r_star_max


def test_vectorized_sampling_matches_point_by_point(paper_config):
    """The mapped CasADi evaluation gives the same worst margins as a loop over points."""
    d = design(paper_config)
    model = build_model(paper_config, d)
    count, seed = 60, 7
    mapped = certify(paper_config, d, model, samples=count, seed=seed)
    sample = sample_terminal_set(d, count, seed)
    invariance, decrease, usage = [], [], []
    for x, x_e, e, eps in zip(sample.x, sample.x_e, sample.error, sample.eps):
        u = np.array(model.ctc(x, x_e[:3])).ravel()
        e_next = np.array(model.rk4(x, u)).ravel() - x_e
        invariance.append(e_next @ d.S @ e_next / eps**2)
        stage = e @ d.Q @ e + u @ d.R @ u
        decrease.append((e_next @ d.P @ e_next - e @ d.P @ e + 0.01 * stage) / (e @ e))
        usage.append(np.max(np.abs(u) / np.array(paper_config.constraints.torque_max)))
    # Same arithmetic in a different order: agreement to round-off of O(1) quantities.
    assert mapped["sampled_invariance"].margin == pytest.approx(1 - max(invariance), abs=1e-12)
    assert mapped["sampled_decrease"].margin == pytest.approx(-max(decrease), abs=1e-12)
    assert mapped["C2_sampled"].margin == pytest.approx(1 - max(usage), abs=1e-12)


def test_terminal_set_sample(paper_config):
    d = design(paper_config)
    sample = sample_terminal_set(d, 1000, seed=3)
    again = sample_terminal_set(d, 1000, seed=3)
    np.testing.assert_array_equal(sample.x, again.x)  # deterministic
    assert np.all(np.abs(sample.eta_d[:, :2]) < d.angle_max)
    np.testing.assert_array_equal(sample.eps, [d.eps(e) for e in sample.eta_d])
    ratio = np.einsum("ij,jk,ik->i", sample.error, d.S, sample.error) / sample.eps**2
    assert np.sum(sample.on_boundary) == 500
    np.testing.assert_allclose(ratio[sample.on_boundary], 1.0, rtol=1e-12)
    assert np.all(ratio[~sample.on_boundary] < 1.0)
    np.testing.assert_array_equal(sample.x_e,
                                  np.column_stack([sample.eta_d, np.zeros((1000, 3))]))
    np.testing.assert_allclose(sample.x - sample.x_e, sample.error, rtol=0, atol=1e-15)


def test_continuous_terminal_weight_fails_only_the_sampled_decrease(tmp_path):
    path = tmp_path / "continuous.toml"
    path.write_text(PAPER_TEXT.replace("[controller]\n",
                                       '[controller]\nterminal_weight = "continuous"\n'),
                    encoding="utf-8")
    certification = api.certify(load_config(path))
    assert failing(certification) == ["sampled_decrease"]
    assert not certification.all_hold
    # Orders of magnitude as in test_sampled_decrease_continuous_fails_discrete_holds.
    margin = certification["sampled_decrease"].margin
    assert margin == certification.sampled_decrease_by_weight["continuous"].margin
    assert 3e-5 < -margin < 1e-4
    discrete = certification.sampled_decrease_by_weight["discrete"]
    assert discrete.holds and 3e-6 < discrete.margin < 3e-5


def test_gains_that_break_the_invariance_lmi_fail(tmp_path):
    """A large K_angle with a small K_rate: negative gains (the loader accepts them) with
    an underdamped loop. Per axis, A' S + S A has largest eigenvalue +5.756 for (-4, -0.8)
    against -0.392 for Table 1's (-0.5, -0.8); over one held sample, points of the boundary
    leave the ellipsoid (margin -0.024)."""
    text = PAPER_TEXT.replace("K_angle = [-0.5, -0.5, -0.5]", "K_angle = [-4.0, -4.0, -4.0]")
    path = tmp_path / "underdamped.toml"
    path.write_text(text, encoding="utf-8")
    certification = api.certify(load_config(path))
    eigenvalue = invariance_lmi_eigenvalue(-4.0, -0.8)
    assert eigenvalue == pytest.approx(5.756, abs=1e-3)
    lmi = certification["C3_invariance_lmi"]
    assert not lmi.holds and lmi.margin == pytest.approx(-eigenvalue, rel=1e-12)
    assert not certification["C3_sampled"].holds
    assert not certification["sampled_invariance"].holds
    assert certification["gains_negative"].holds
    assert not certification.all_hold


def test_positive_gain_fails(paper_config):
    # The loader refuses a positive gain (test_config); build one past it.
    unstable = replace(paper_config,
                       controller=replace(paper_config.controller, K_angle=(0.5, -0.5, -0.5)))
    certification = api.certify(unstable)
    gains = certification["gains_negative"]
    assert not gains.holds and gains.margin == -0.5
    # A_K is unstable: (37) still has a solution, but an indefinite one, and the invariance
    # matrix inequality fails (+0.916 for the roll axis).
    assert not certification["C4_lyapunov"].holds
    assert not certification["sampled_decrease"].holds
    assert certification["C3_invariance_lmi"].margin == pytest.approx(
        -invariance_lmi_eigenvalue(0.5, -0.8), rel=1e-12)
    assert not certification["C3_invariance_lmi"].holds
    assert not certification.all_hold


def test_tiny_torque_limits_are_reported(paper_config):
    # 1e-9 N m: eps_max ~ 1e-9 / 22e-6 = 4.5e-5 rad, so the terminal set is a point: the
    # check still holds (eps_max > 0) but its margin, eps_max / angle_max, says so.
    weak = replace(paper_config, constraints=replace(paper_config.constraints,
                                                     torque_max=(1e-9, 1e-9, 1e-9)))
    certification = api.certify(weak)
    margin = certification["eps_max_positive"].margin
    assert certification["eps_max_positive"].holds
    assert margin == pytest.approx(design(weak).eps_max / np.radians(5), rel=1e-12)
    assert 1e-4 < margin < 1e-3
