"""The numpy QCQP (attitude_nmpc.reference.qp.solve_qcqp: QP plus one exact ellipsoid by a search on
its multiplier) against scipy, by its KKT conditions, and on inactive, infeasible and
limited problems."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from attitude_nmpc.reference import qp
from helpers.qp_problems import attitude_qcqp, kkt_residuals, random_qcqp

TOLERANCE = 1e-9  # acceptance band of the tests: h in [-1e-9 r2, 0]


def scipy_qcqp(problem, Lq, cq, r2, z0):
    """SLSQP on the same QCQP (box as bounds, rows and ellipsoid as inequalities); where it
    stops short of feasibility, trust-constr from its point."""
    out = _slsqp(problem, Lq, cq, r2, z0)
    if _violation(problem, Lq, cq, r2, out.x) > 1e-9:
        out = _trust_constr(problem, Lq, cq, r2, out.x)
    return out


def _violation(problem, Lq, cq, r2, z):
    A = problem.A
    return max(np.max(problem.lbA - A @ z), np.max(A @ z - problem.ubA),
               np.max(problem.lb - z), np.max(z - problem.ub),
               (np.sum((Lq @ z + cq) ** 2) - r2) / r2, 0.0)


def _trust_constr(problem, Lq, cq, r2, z0):
    from scipy.optimize import Bounds, LinearConstraint, NonlinearConstraint

    ellipsoid = NonlinearConstraint(lambda z: np.sum((Lq @ z + cq) ** 2), -np.inf, r2,
                                    jac=lambda z: 2.0 * (Lq.T @ (Lq @ z + cq))[None, :],
                                    hess=lambda z, v: 2.0 * v[0] * Lq.T @ Lq)
    return minimize(lambda z: 0.5 * z @ problem.H @ z + problem.g @ z, z0,
                    jac=lambda z: problem.H @ z + problem.g, hess=lambda z: problem.H,
                    method="trust-constr", bounds=Bounds(problem.lb, problem.ub),
                    constraints=[LinearConstraint(problem.A, problem.lbA, problem.ubA),
                                 ellipsoid],
                    options={"gtol": 1e-12, "xtol": 1e-14, "maxiter": 3000})


def _slsqp(problem, Lq, cq, r2, z0):
    A = problem.A
    constraints = [
        {"type": "ineq", "fun": lambda z: A @ z - problem.lbA, "jac": lambda z: A},
        {"type": "ineq", "fun": lambda z: problem.ubA - A @ z, "jac": lambda z: -A},
        {"type": "ineq", "fun": lambda z: r2 - np.sum((Lq @ z + cq) ** 2),
         "jac": lambda z: -2.0 * Lq.T @ (Lq @ z + cq)},
    ]
    out = minimize(lambda z: 0.5 * z @ problem.H @ z + problem.g @ z, z0,
                   jac=lambda z: problem.H @ z + problem.g, method="SLSQP",
                   bounds=list(zip(problem.lb, problem.ub)), constraints=constraints,
                   options={"ftol": 1e-12, "maxiter": 500})
    return out


def objective(problem, z):
    return 0.5 * z @ problem.H @ z + problem.g @ z


def assert_qcqp_kkt(problem, Lq, cq, r2, result, tol=1e-9, band=TOLERANCE):
    residual = Lq @ result.z + cq
    extra = 2.0 * result.lam * (Lq.T @ residual)
    residuals = kkt_residuals(problem, result.z, result.qp.y_rows, result.qp.y_bounds, extra)
    for name, value in residuals.items():
        assert value <= tol, f"{name} residual {value:.3g} > {tol:g}"
    h = float(residual @ residual) - r2
    # result.h was summed in another order: equal to rounding of the squares' scale
    scale = r2 + float(cq @ cq) + float(np.sum((Lq @ result.z) ** 2))
    assert h == pytest.approx(result.h, rel=1e-12, abs=1e-13 * scale)
    assert h <= 0.0  # feasible
    assert result.lam >= 0.0
    if result.lam > 0.0:
        assert h >= -band * r2  # active within the band: complementarity


@pytest.mark.parametrize("generator", [pytest.param("attitude", marks=pytest.mark.slow), "random"])
def test_qcqp_matches_scipy_and_satisfies_kkt(generator):
    rng = np.random.default_rng(31 if generator == "attitude" else 37)
    active = inactive = 0
    for _ in range(30):
        if generator == "attitude":
            problem, Lq, cq, r2 = attitude_qcqp(rng)
        else:
            problem, Lq, cq, r2 = random_qcqp(rng, 15, 20)
        result = qp.solve_qcqp(problem, Lq, cq, r2, tolerance=TOLERANCE)
        if result.status == qp.INFEASIBLE:
            continue
        assert result.status == qp.SOLVED
        assert_qcqp_kkt(problem, Lq, cq, r2, result)
        active += result.lam > 0.0
        inactive += result.lam == 0.0
        reference = scipy_qcqp(problem, Lq, cq, r2, result.z + 1e-3)
        z_ref = reference.x
        # SLSQP's point, feasible to its own accuracy (it may stop on a line-search failure
        # next to the optimum, hence no check of reference.success):
        violation = _violation(problem, Lq, cq, r2, z_ref)
        assert violation <= 1e-7
        # Optimality, without trusting SLSQP's accuracy: for the optimum z* of a convex
        # problem and any feasible z, f(z) - f(z*) >= 1/2 |z - z*|_H^2. Our z is optimal up
        # to the band (f(z) - f* <= lam tolerance r2) and SLSQP's point is feasible up to
        # `violation` (worth at most the multipliers times it), so:
        #   f(ours) <= f(ref) + slack   and   1/2 |ref - ours|_H^2 <= f(ref) - f(ours) + slack
        # which fails for any other KKT point or a wrong active set. The conditioning of the
        # attitude problems (cond H ~ 1e5) makes SLSQP's z differ from ours by ~1e-5 even
        # though its objective is within 1e-10: hence the H-norm, not a plain distance.
        f_ours, f_ref = objective(problem, result.z), objective(problem, z_ref)
        y_max = max(np.max(np.abs(result.qp.y_rows), initial=0.0),
                    np.max(np.abs(result.qp.y_bounds)), result.lam * r2)
        slack = (result.lam * TOLERANCE * r2 + (1.0 + y_max) * violation * 10.0
                 + 1e-12 * (1.0 + abs(f_ref)))
        assert f_ours <= f_ref + slack
        d = z_ref - result.z
        assert 0.5 * d @ problem.H @ d <= f_ref - f_ours + slack
    assert active >= 8 and inactive >= 5  # both cases were exercised


def test_inactive_ellipsoid_gives_the_qp_solution():
    rng = np.random.default_rng(41)
    problem, Lq, cq, _ = attitude_qcqp(rng)
    plain = qp.solve_qp(problem)
    r2 = 2.0 * float(np.sum((Lq @ plain.z + cq) ** 2))
    result = qp.solve_qcqp(problem, Lq, cq, r2)
    assert result.status == qp.SOLVED and result.lam == 0.0 and result.multiplier_steps == 0
    np.testing.assert_array_equal(result.z, plain.z)
    # starting from a positive lam, the search comes back to lam = 0
    result = qp.solve_qcqp(problem, Lq, cq, r2, lam_start=1.0)
    assert result.status == qp.SOLVED and result.lam == 0.0
    np.testing.assert_allclose(result.z, plain.z, atol=1e-12)


def test_warm_start_from_the_previous_lam_and_active_set():
    rng = np.random.default_rng(43)
    problem, Lq, cq, r2 = attitude_qcqp(rng, ellipsoid_scale=0.5)
    cold = qp.solve_qcqp(problem, Lq, cq, r2, tolerance=TOLERANCE)
    assert cold.status == qp.SOLVED and cold.lam > 0.0 and cold.multiplier_steps >= 1
    warm = qp.solve_qcqp(problem, Lq, cq, r2, warm_start=cold.qp.active, lam_start=cold.lam,
                         tolerance=TOLERANCE)
    assert warm.status == qp.SOLVED
    assert warm.multiplier_steps == 0 and warm.iterations == 0
    np.testing.assert_allclose(warm.z, cold.z, atol=1e-12)


def test_infeasible_ellipsoid_is_detected_by_the_dual_certificate():
    rng = np.random.default_rng(47)
    problem, Lq, cq, _ = attitude_qcqp(rng)
    # the ellipsoid's center is far outside what |z| <= 1 reaches: min ||Lq z + cq||^2 over
    # the box is large, r2 = 1 is out of reach
    z_far = 10.0 * np.ones(problem.H.shape[0])
    cq_far = -Lq @ z_far
    reachable = qp.solve_qp(qp.QPProblem(**{**problem.__dict__, "H": 2 * Lq.T @ Lq
                                            + 1e-9 * np.eye(15), "g": 2 * Lq.T @ cq_far}))
    closest = float(np.sum((Lq @ reachable.z + cq_far) ** 2))
    assert closest > 10.0  # far from r2 = 1: the problem is infeasible
    result = qp.solve_qcqp(problem, Lq, cq_far, 1.0, max_multiplier_steps=50)
    assert result.status == qp.INFEASIBLE
    assert result.multiplier_steps < 20  # detected, not run into the limit
    assert result.h > 0.0


def test_infeasible_linear_constraints():
    rng = np.random.default_rng(53)
    problem, Lq, cq, r2 = random_qcqp(rng, 6, 4)
    lbA, ubA = problem.lbA.copy(), problem.ubA.copy()
    lbA[0], ubA[0] = 1.0, 0.0
    result = qp.solve_qcqp(qp.QPProblem(**{**problem.__dict__, "lbA": lbA, "ubA": ubA}),
                           Lq, cq, r2)
    assert result.status == qp.INFEASIBLE and result.multiplier_steps == 0


def test_limits_return_the_best_feasible_iterate():
    rng = np.random.default_rng(59)
    for _ in range(20):
        problem, Lq, cq, r2 = random_qcqp(rng, 15, 20)
        full = qp.solve_qcqp(problem, Lq, cq, r2, tolerance=TOLERANCE)
        if full.status == qp.SOLVED and full.multiplier_steps >= 3:
            break
    else:
        pytest.fail("no problem needing three multiplier steps")
    limited = qp.solve_qcqp(problem, Lq, cq, r2, tolerance=TOLERANCE,
                            max_multiplier_steps=full.multiplier_steps - 1)
    assert limited.status in (qp.INEXACT, qp.MAX_ITERATIONS)
    if limited.status == qp.INEXACT:
        assert limited.h <= 0.0 and limited.lam >= full.lam
        assert float(np.sum((Lq @ limited.z + cq) ** 2)) <= r2
    none = qp.solve_qcqp(problem, Lq, cq, r2, max_iterations=0)
    assert none.status in (qp.MAX_ITERATIONS, qp.INEXACT, qp.SOLVED)
    assert none.iterations == 0


def test_a_hard_search_stops_where_its_budget_cannot_reach_the_models_root(monkeypatch):
    """Before a feasible lam is known each multiplier step grows lam at most GROWTH times,
    so k steps reach at most GROWTH^k max(lam, lam_scale). A hard search whose residual model
    puts the root beyond that, with the model's working set still dual feasible there,
    stops after its QP (MAX_ITERATIONS, no step taken for it). Every such stop, on
    ellipsoids within reach and far out of it (the set point jumped), is a search that
    would not have found a feasible lam with its budget either."""
    rng = np.random.default_rng(107)
    stops = 0
    for k in range(150):
        problem, Lq, cq, r2 = attitude_qcqp(rng) if k % 2 == 0 else random_qcqp(rng, 15, 20)
        for scale in (1.0, 30.0):
            result = qp.solve_qcqp(problem, Lq, scale * cq, r2, tolerance=TOLERANCE,
                                   max_multiplier_steps=3)
            if not (result.status == qp.MAX_ITERATIONS and result.multiplier_steps < 3):
                continue
            stops += 1
            with monkeypatch.context() as patch:  # the same search without the stop
                patch.setattr(qp, "_reach", lambda base, steps: np.inf)
                plain = qp.solve_qcqp(problem, Lq, scale * cq, r2, tolerance=TOLERANCE,
                                      max_multiplier_steps=3)
            assert plain.status not in (qp.SOLVED, qp.INEXACT)
            assert plain.multiplier_steps > result.multiplier_steps
    assert stops >= 25  # measured: 48 of 300
    # A soft search is never stopped that way: it ends at its cap.
    soft = qp.solve_qcqp(problem, Lq, 30.0 * cq, r2, tolerance=TOLERANCE, lam_max=1e3,
                         max_multiplier_steps=3)
    assert soft.status in (qp.PENALIZED, qp.INEXACT, qp.SOLVED)


def test_bad_input_is_refused():
    problem, Lq, cq, r2 = random_qcqp(np.random.default_rng(2), 4, 2)
    with pytest.raises(qp.QPInputError):
        qp.solve_qcqp(problem, Lq, cq, -1.0)
    with pytest.raises(qp.QPInputError):
        qp.solve_qcqp(problem, Lq, cq[:2], r2)
    with pytest.raises(qp.QPInputError):
        qp.solve_qcqp(problem, Lq, cq, r2, tolerance=0.0)
    with pytest.raises(qp.QPInputError):
        qp.solve_qcqp(problem, Lq, cq, r2, lam_start=-1.0)


def test_soft_ellipsoid_is_the_exact_penalty_solution():
    """lam_max caps the multiplier: below the cap the hard solution, above it z(lam_max)."""
    generator = np.random.default_rng(59)
    penalized = 0
    for _ in range(40):
        problem, Lq, cq, r2 = attitude_qcqp(generator)
        hard = qp.solve_qcqp(problem, Lq, cq, r2, tolerance=TOLERANCE)
        if hard.status != qp.SOLVED or hard.lam == 0.0:
            continue
        # A cap above lam*: the same (hard) solution, to the band of the search.
        above = qp.solve_qcqp(problem, Lq, cq, r2, lam_max=2.0 * hard.lam, tolerance=TOLERANCE)
        assert above.status == qp.SOLVED
        assert above.lam == pytest.approx(hard.lam, rel=1e-6)
        np.testing.assert_allclose(above.z, hard.z, atol=1e-6)
        # A cap below lam*: the QP at lam = lam_max, still violating the ellipsoid.
        cap = 0.5 * hard.lam
        soft = qp.solve_qcqp(problem, Lq, cq, r2, lam_max=cap, tolerance=TOLERANCE)
        assert soft.status == qp.PENALIZED and soft.lam == cap and soft.h > 0.0
        fixed = qp.solve_qp(qp.QPProblem(problem.H + 2 * cap * Lq.T @ Lq,
                                         problem.g + 2 * cap * Lq.T @ cq, problem.A,
                                         problem.lbA, problem.ubA, problem.lb, problem.ub))
        np.testing.assert_allclose(soft.z, fixed.z, atol=1e-12)
        penalized += 1
    assert penalized >= 10


def test_soft_ellipsoid_out_of_reach_gives_the_penalty_solution():
    # The same problem as the dual-certificate test: hard, it is infeasible; soft, the
    # minimizer of f + lam_max h over the box.
    problem = qp.QPProblem(H=np.eye(2), g=np.zeros(2), A=np.zeros((0, 2)), lbA=np.zeros(0),
                           ubA=np.zeros(0), lb=-np.ones(2), ub=np.ones(2))
    Lq, cq, r2 = np.eye(2), np.array([-3.0, 0.0]), 1.0
    assert qp.solve_qcqp(problem, Lq, cq, r2).status == qp.INFEASIBLE
    soft = qp.solve_qcqp(problem, Lq, cq, r2, lam_max=100.0)
    assert soft.status == qp.PENALIZED and soft.lam == 100.0
    np.testing.assert_allclose(soft.z, [1.0, 0.0], atol=1e-12)  # as close as the box allows
    assert soft.h == pytest.approx(3.0)  # ||(1, 0) - (3, 0)||^2 - 1


def test_working_set_changes_by_the_model_save_qps(monkeypatch):
    """Where the residual model's solution is cut by a constraint entering the working set,
    or needs an active one to leave it (its multiplier turns negative), the model holds
    (qp._hold) or releases (qp._release) it in the factorization it has and predicts again
    instead of solving a new QP: the result still satisfies the KKT conditions, has the
    multiplier of the search without changes (to the band), and took no more QPs, fewer in
    most cases."""
    counts = {"qps": 0, "holds": 0, "releases": 0}
    solve_qp, hold, release = qp._solve_qp, qp._hold, qp._release

    def counted(key, function):
        def call(*args):
            counts[key] += 1
            return function(*args)
        return call

    monkeypatch.setattr(qp, "_solve_qp", counted("qps", solve_qp))
    monkeypatch.setattr(qp, "_hold", counted("holds", hold))
    monkeypatch.setattr(qp, "_release", counted("releases", release))

    band = 1e-6  # the RTI's band in double (subproblem.QCQP_TOLERANCE)
    changes_per_step = qp.MODEL_CHANGES_PER_STEP

    def solve(problem, Lq, cq, r2, changes_per_step):
        monkeypatch.setattr(qp, "MODEL_CHANGES_PER_STEP", changes_per_step)
        for key in counts:
            counts[key] = 0
        result = qp.solve_qcqp(problem, Lq, cq, r2, tolerance=band)
        return result, dict(counts)

    rng = np.random.default_rng(103)
    changed = held = released = fewer = 0
    for k in range(150):
        problem, Lq, cq, r2 = attitude_qcqp(rng) if k % 2 == 0 else random_qcqp(rng, 15, 20)
        result, used = solve(problem, Lq, cq, r2, changes_per_step)
        if used["holds"] + used["releases"] == 0 or result.status != qp.SOLVED:
            continue
        changed += 1
        held += used["holds"] > 0
        released += used["releases"] > 0
        assert_qcqp_kkt(problem, Lq, cq, r2, result, band=band)
        plain, plain_used = solve(problem, Lq, cq, r2, 0)
        assert plain.status == qp.SOLVED and plain_used["holds"] + plain_used["releases"] == 0
        assert used["qps"] <= plain_used["qps"]
        fewer += used["qps"] < plain_used["qps"]
        # both in the band h in [-band r2, 0]: the multipliers agree to about the band
        assert result.lam == pytest.approx(plain.lam, rel=1e-4)
    assert held >= 10 and released >= 10 and fewer >= changed // 2


def test_a_non_finite_solution_is_no_solution():
    """A QCQP whose QP solution is not finite (a NaN in g, as a rounding breakdown leaves it)
    reports NOT_POSITIVE_DEFINITE, never a status with a plan (C: qcqp.c finish): without
    this the soft search called it PENALIZED."""
    n = 4
    problem = qp.QPProblem(H=np.eye(n), g=np.array([np.nan, 0.0, 0.0, 0.0]),
                           A=np.zeros((0, n)), lbA=np.zeros(0), ubA=np.zeros(0),
                           lb=-np.ones(n), ub=np.ones(n))
    result = qp.solve_qcqp(problem, np.eye(n), np.zeros(n), 1.0, lam_start=0.1, lam_max=0.1)
    assert result.status == qp.NOT_POSITIVE_DEFINITE
    assert not np.all(np.isfinite(result.z))
