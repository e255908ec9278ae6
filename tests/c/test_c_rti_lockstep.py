"""The generated C controller in closed loop: lockstep with python-rti on the whole `paper`
scenario in double, the float closed loop against double, and the CLI entry points (verify,
simulate --controller c-rti)."""
import numpy as np
import pytest

from attitude_nmpc import backends, cli, statuses
from attitude_nmpc.verify import lockstep_rti as lockstep
from attitude_nmpc.simulation.closed_loop import run_closed_loop
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.registry import make_controller
from attitude_nmpc.simulation.scenarios import jumps, paper, steps

from helpers.backends import unavailable
from helpers.paths import PAPER_TOML
from helpers.rti_steps import ObservedPair, hessian_condition

pytestmark = pytest.mark.slow  # C builds, whole closed loops or envelope grids: seconds each


@pytest.fixture(scope="module")
def config():
    return load_config(PAPER_TOML)


def test_double_lockstep_on_the_whole_paper_scenario(config, build_root):
    # 1500 steps take about 7 s (python-rti's numpy QP dominates): the full scenario.
    report = lockstep.double_lockstep(config, build_root=build_root, progress=False)
    assert report.steps == 1500
    assert report.passed, report.summary()
    assert report.max_du_ratio <= lockstep.DOUBLE_TOLERANCE
    assert report.status_mismatches == 0
    assert report.qp_solves_c == report.qp_solves_python
    # Like python-rti, at least 98 % of the steps are certified (issue 4).
    assert report.certified_c >= 0.98 * report.steps
    assert "PASSED" in report.summary()


def test_double_lockstep_through_infeasible_jumps(config, build_root):
    """The `steps` scenario exercises the soft subproblem and every fallback rung."""
    report = lockstep.double_lockstep(config, build_root=build_root, scenario=steps(config),
                                      progress=False)
    assert report.steps == 1500
    assert report.status_mismatches == 0
    assert report.first_iterate_difference is None  # same statuses, iterations, multipliers
    statuses_seen = {c.c_status for c in report.comparisons}
    assert {statuses.CERTIFIED, statuses.FALLBACK_UNCERTIFIED} <= statuses_seen
    # The relaxed subproblems are the hard QP with the ellipsoid multiplier capped (the state
    # rows need no slack here): plans on the limits amplify the rounding differences of the
    # paper scenario (2e-12) over the closed loop. Measured: 3.1e-11 u_max.
    assert report.max_du_ratio <= lockstep.DOUBLE_TOLERANCE


def test_double_lockstep_through_the_jump_profile(config, build_root):
    """`jumps` (issue 11): nearly every OCP infeasible, the terminal set relaxed before the
    state limits; identical iterates, no fallback law. The plans ride the limits with the
    ellipsoid multiplier at its cap, where the QP's Hessian H + 2 lam Lq'Lq reaches a
    condition number of 2.6e7: C and Python form it by different sums (recursions against
    G_k products, §8.3), equal to rounding, and a backward-stable solve passes that on as a
    relative error of about cond * eps. So each step's torques agree within
    max(DOUBLE_TOLERANCE, cond * eps) of u_max, cond that of the step's last QP Hessian
    (measured: at most 0.25 of cond * eps, max 1.4e-9 u_max)."""
    pair = lockstep.LockstepPair(config, build_root)
    conditions = []
    observed = ObservedPair(pair, lambda p: conditions.append(
        max(hessian_condition(s) for s in p.python.last_trace.subproblems)))
    run_closed_loop(config, observed, jumps(config), None, progress=False)
    report = pair.report()
    assert report.steps == 1500
    assert report.status_mismatches == 0
    assert report.first_iterate_difference is None
    # One relinearization allowed per step (docs/method.md §8.11), rarely used here.
    assert report.qp_solves_c == report.qp_solves_python
    assert report.steps <= report.qp_solves_python < 1.01 * report.steps
    assert statuses.FALLBACK_LAW not in {c.c_status for c in report.comparisons}
    bounds = np.maximum(lockstep.DOUBLE_TOLERANCE, np.array(conditions) * np.finfo(float).eps)
    du = np.array([c.du_ratio for c in report.comparisons])
    assert np.all(du <= bounds), (int(np.argmax(du / bounds)), float(np.max(du / bounds)))



def test_lockstep_reports_the_first_mismatching_step(config, build_root):
    """A C controller that receives a slightly different state from step 20 on (a stand-in
    for a wrong formula) fails there, and the report names that step."""
    pair = lockstep.LockstepPair(config, build_root)
    c_step = pair.c.step

    def perturbed(x, eta_d):
        if len(pair.comparisons) >= 20:
            x = np.asarray(x) + np.array([1e-6, 0.0, 0.0, 0.0, 0.0, 0.0])
        return c_step(x, eta_d)

    pair.c.step = perturbed
    run_closed_loop(config, pair, paper(config), 30, progress=False)
    report = pair.report()
    assert not report.passed
    assert report.first_failure.step == 20
    assert report.first_failure.du_ratio > lockstep.DOUBLE_TOLERANCE
    assert "first failing step 20" in report.summary()


def test_float_closed_loop_within_two_percent_of_double(config, build_root):
    report = lockstep.float_against_double(config, build_root=build_root, progress=False)
    assert report.steps == 1500
    assert report.passed, report.summary()
    assert all(r <= lockstep.FLOAT_RMS_TOLERANCE for r in report.rms_ratio)
    assert report.violations_float == report.violations_double
    assert report.max_torque_ratio_float <= 1.0  # no tolerance: the float bound is rounded down
    assert report.certified_float >= 0.98 * report.steps


def test_c_rti_from_the_registry_in_float(config):
    controller = make_controller("c-rti", config, precision="float")
    result = controller.step(np.zeros(6), np.array([0.02, 0.0, 0.1]))
    assert result.status == 0 and result.solves >= 1
    assert np.all(np.abs(result.u) <= np.array(config.constraints.torque_max))
    assert np.isfinite(result.details["cost"]) and result.details["qp_iterations"] >= 0


def test_verify_cli_passes_on_a_short_run(capsys):
    assert cli.main(["verify", str(PAPER_TOML), "--samples", "150"]) == 0
    out = capsys.readouterr().out
    assert "double lockstep on 150 steps: PASSED" in out
    assert "float closed loop against double on 150 steps: PASSED" in out


def test_verify_cli_ipopt_backend_unavailable_is_a_clear_error(monkeypatch, capsys):
    monkeypatch.setitem(backends.BACKENDS, "ipopt",
                        unavailable(backends.BACKENDS["ipopt"], "verify"))
    assert cli.main(["verify", str(PAPER_TOML), "--backend", "ipopt"]) == 2
    assert "the 'ipopt' backend is not available" in capsys.readouterr().err


def test_simulate_cli_with_the_c_controller(tmp_path, capsys):
    code = cli.main(["simulate", str(PAPER_TOML), "--controller", "c-rti", "--precision",
                     "float", "--samples", "100", "--out", str(tmp_path)])
    assert code == 0
    assert (tmp_path / "trajectory.csv").is_file() and (tmp_path / "metrics.json").is_file()
