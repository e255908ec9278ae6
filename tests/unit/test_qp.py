"""The numpy Goldfarb-Idnani QP (attitude_nmpc.reference.qp.solve_qp) against a reference solver, by
its KKT residuals, and on degenerate, infeasible and warm-started problems."""
from __future__ import annotations

import itertools

import casadi
import numpy as np
import pytest

from attitude_nmpc.reference import qp
from helpers.qp_problems import kkt_residuals, random_qp

HAS_QPOASES = casadi.has_conic("qpoases")

# Double precision, problems with cond(H) <= 1e2 and entries O(1..1e2): a backward stable
# solve leaves residuals of a few n eps relative (n = 15: ~1e-14); 1e-10 leaves room for the
# growth of the active-set updates and still fails on any wrong step or multiplier.
KKT_TOL = 1e-10


def reference_solution(problem: qp.QPProblem) -> np.ndarray:
    """qpOASES through CasADi when available, else brute-force active-set enumeration."""
    if HAS_QPOASES:
        H, A = casadi.DM(problem.H), casadi.DM(problem.A)
        solver = casadi.conic("reference", "qpoases", {"h": H.sparsity(), "a": A.sparsity()},
                              {"printLevel": "none", "terminationTolerance": 1e-14})
        out = solver(h=H, g=problem.g, a=A, lba=problem.lbA, uba=problem.ubA,
                     lbx=problem.lb, ubx=problem.ub)
        return np.array(out["x"]).ravel()
    return brute_force_solution(problem)


def brute_force_solution(problem: qp.QPProblem) -> np.ndarray:
    """Exact solution of a small QP: the best feasible KKT point over all sets of at most n
    active (constraint, side) pairs."""
    n = problem.H.shape[0]
    rows = np.vstack((problem.A, np.eye(n)))
    lower = np.concatenate((problem.lbA, problem.lb))
    upper = np.concatenate((problem.ubA, problem.ub))
    sides = [(c, b) for c in range(rows.shape[0]) for b in (lower[c], upper[c])
             if np.isfinite(b)]
    best, best_value = None, np.inf
    for size in range(n + 1):
        for chosen in itertools.combinations(sides, size):
            N = rows[[c for c, _ in chosen]]
            b = np.array([v for _, v in chosen])
            K = np.block([[problem.H, N.T], [N, np.zeros((size, size))]])
            try:
                sol = np.linalg.solve(K, np.concatenate((-problem.g, b)))
            except np.linalg.LinAlgError:
                continue
            z = sol[:n]
            values = rows @ z
            if np.all(values >= lower - 1e-9) and np.all(values <= upper + 1e-9):
                value = 0.5 * z @ problem.H @ z + problem.g @ z
                if value < best_value - 1e-12:
                    best, best_value = z, value
    return best


def assert_kkt(problem: qp.QPProblem, result: qp.QPResult, tol: float = KKT_TOL) -> None:
    residuals = kkt_residuals(problem, result.z, result.y_rows, result.y_bounds)
    for name, value in residuals.items():
        assert value <= tol, f"{name} residual {value:.3g} > {tol:g}"


@pytest.mark.parametrize("n,m", [(15, 20), (8, 30), (30, 10)])
def test_random_qps_match_the_reference_and_satisfy_kkt(n, m):
    rng = np.random.default_rng(100 + n)
    for _ in range(40 if HAS_QPOASES else 5):
        size = (n, m) if HAS_QPOASES else (4, 3)
        problem = random_qp(rng, *size)
        result = qp.solve_qp(problem)
        assert result.status == qp.SOLVED
        assert_kkt(problem, result)
        # The solution of a strictly convex QP is unique; qpOASES converges to its own
        # termination tolerance 1e-14, the two differ by rounding times cond(H) <= 1e2.
        np.testing.assert_allclose(result.z, reference_solution(problem), atol=1e-10)


def test_brute_force_reference_agrees_with_the_solver_on_small_qps():
    rng = np.random.default_rng(7)
    for _ in range(10):
        problem = random_qp(rng, 4, 3)
        np.testing.assert_allclose(qp.solve_qp(problem).z, brute_force_solution(problem),
                                   atol=1e-9)


def test_multiplier_signs_follow_the_active_side():
    rng = np.random.default_rng(3)
    problem = random_qp(rng, 15, 20)
    result = qp.solve_qp(problem)
    m = problem.A.shape[0]
    assert len(result.active.constraints) >= 3  # the test needs active constraints
    for c, side in zip(result.active.constraints, result.active.sides):
        y = result.y_rows[c] if c < m else result.y_bounds[c - m]
        assert y * side <= 0.0  # lower side: y >= 0, upper side: y <= 0
    inactive = set(range(m + 15)) - set(result.active.constraints)
    y_all = np.concatenate((result.y_rows, result.y_bounds))
    assert np.all(y_all[sorted(inactive)] == 0.0)


def test_warm_start_gives_the_same_solution_with_fewer_iterations():
    rng = np.random.default_rng(11)
    for _ in range(20):
        problem = random_qp(rng, 15, 20)
        cold = qp.solve_qp(problem)
        assert cold.iterations > 0
        warm = qp.solve_qp(problem, warm_start=cold.active)
        assert warm.status == qp.SOLVED and warm.iterations == 0
        np.testing.assert_allclose(warm.z, cold.z, atol=1e-12)
        # a perturbed problem from the old active set: same answer as its cold solve
        perturbed = qp.QPProblem(**{**problem.__dict__,
                                    "g": problem.g + 0.05 * rng.standard_normal(15)})
        warm = qp.solve_qp(perturbed, warm_start=cold.active)
        cold_perturbed = qp.solve_qp(perturbed)
        np.testing.assert_allclose(warm.z, cold_perturbed.z, atol=1e-10)
        assert warm.iterations <= cold_perturbed.iterations


def test_warm_start_drops_constraints_with_negative_multipliers():
    # min 1/2 ||z||^2 - z_0 - z_1 (solution z = (1, 1) inside the box [-2, 2]^2); a warm
    # start with both lower bounds active has negative multipliers: both are dropped.
    problem = qp.QPProblem(H=np.eye(2), g=np.array([-1.0, -1.0]), A=np.zeros((0, 2)),
                           lbA=np.zeros(0), ubA=np.zeros(0), lb=-2 * np.ones(2),
                           ub=2 * np.ones(2))
    warm = qp.WorkingSet(constraints=(0, 1), sides=(qp.LOWER, qp.LOWER))
    result = qp.solve_qp(problem, warm_start=warm)
    assert result.status == qp.SOLVED
    np.testing.assert_allclose(result.z, [1.0, 1.0], atol=1e-15)
    assert result.iterations == 2 and result.active.constraints == ()


def test_degenerate_duplicate_and_redundant_rows():
    rng = np.random.default_rng(5)
    base = random_qp(rng, 10, 8)
    result = qp.solve_qp(base)
    assert result.status == qp.SOLVED
    m = base.A.shape[0]
    active_rows = [c for c in result.active.constraints if c < m]
    assert active_rows, "the base problem must have an active row"
    # duplicate every row (same bounds), add redundant rows (2x a row with doubled bounds,
    # and a row with bounds far away): same solution
    A = np.vstack((base.A, base.A, 2 * base.A[:3], base.A[3:5]))
    lbA = np.concatenate((base.lbA, base.lbA, 2 * base.lbA[:3], base.lbA[3:5] - 100))
    ubA = np.concatenate((base.ubA, base.ubA, 2 * base.ubA[:3], base.ubA[3:5] + 100))
    problem = qp.QPProblem(H=base.H, g=base.g, A=A, lbA=lbA, ubA=ubA, lb=base.lb, ub=base.ub)
    degenerate = qp.solve_qp(problem)
    assert degenerate.status == qp.SOLVED
    np.testing.assert_allclose(degenerate.z, result.z, atol=1e-10)
    assert_kkt(problem, degenerate)
    # each copy of a row carries part of the multiplier: their sum is the original one
    y = degenerate.y_rows
    combined = y[:m] + y[m:2 * m]
    combined[:3] += 2 * y[2 * m:2 * m + 3]
    np.testing.assert_allclose(combined, result.y_rows, atol=1e-9)


def test_vertex_solution_with_more_active_constraints_than_variables():
    # minimize ||z - (3, 2)||^2 over z <= 1 (bounds) and z_0 + z_1 <= 2, z_0 - z_1 <= 0:
    # the solution (1, 1) is a vertex where four constraints meet.
    problem = qp.QPProblem(H=2 * np.eye(2), g=np.array([-6.0, -4.0]),
                           A=np.array([[1.0, 1.0], [1.0, -1.0]]),
                           lbA=np.array([-np.inf, -np.inf]), ubA=np.array([2.0, 0.0]),
                           lb=-np.ones(2) * np.inf, ub=np.ones(2))
    result = qp.solve_qp(problem)
    assert result.status == qp.SOLVED
    np.testing.assert_allclose(result.z, [1.0, 1.0], atol=1e-14)
    assert len(result.active.constraints) == 2  # a basis of the vertex, not all four
    assert_kkt(problem, result)


def test_zero_width_rows_are_equalities():
    rng = np.random.default_rng(9)
    base = random_qp(rng, 12, 10)
    # a point z_f inside the box; the rows' bounds are widened to contain A z_f, the first
    # four rows are fixed at A z_f and z_0 at 0.25: z_f is feasible
    z_f = 0.5 * qp.solve_qp(base).z
    z_f[0] = 0.25
    values = base.A @ z_f
    lbA, ubA = np.minimum(base.lbA, values), np.maximum(base.ubA, values)
    target = values[:4]
    lbA[:4] = ubA[:4] = target
    lb, ub = base.lb.copy(), base.ub.copy()
    lb[0] = ub[0] = 0.25
    problem = qp.QPProblem(H=base.H, g=base.g, A=base.A, lbA=lbA, ubA=ubA, lb=lb, ub=ub)
    result = qp.solve_qp(problem)
    assert result.status == qp.SOLVED
    np.testing.assert_allclose(base.A[:4] @ result.z, target, atol=1e-12)
    assert result.z[0] == pytest.approx(0.25, abs=1e-14)
    assert {0, 1, 2, 3, 10} <= set(result.active.constraints)
    assert_kkt(problem, result)
    np.testing.assert_allclose(result.z, reference_solution(problem), atol=1e-9)


@pytest.mark.parametrize("case", ["crossed_row", "contradicting_rows", "rows_against_box",
                                  "crossed_bound"])
def test_infeasible_qps_are_detected(case):
    rng = np.random.default_rng(13)
    base = random_qp(rng, 6, 4)
    A, lbA, ubA = base.A.copy(), base.lbA.copy(), base.ubA.copy()
    lb, ub = base.lb.copy(), base.ub.copy()
    if case == "crossed_row":
        lbA[1], ubA[1] = 1.0, 0.5
    elif case == "contradicting_rows":
        # a'z >= 1 and (-a)'z >= 1
        A = np.vstack((A, A[0], -A[0]))
        lbA = np.concatenate((lbA, [1.0, 1.0]))
        ubA = np.concatenate((ubA, [np.inf, np.inf]))
    elif case == "rows_against_box":
        # sum z >= 7 with |z| <= 1 (n = 6)
        A = np.vstack((A, np.ones(6)))
        lbA = np.concatenate((lbA, [7.0]))
        ubA = np.concatenate((ubA, [np.inf]))
    else:
        lb[2], ub[2] = 0.5, 0.4
    problem = qp.QPProblem(H=base.H, g=base.g, A=A, lbA=lbA, ubA=ubA, lb=lb, ub=ub)
    result = qp.solve_qp(problem, max_iterations=1000)
    assert result.status == qp.INFEASIBLE
    assert result.iterations < 50  # detected, not run into the limit


def test_iteration_limit_and_zero_iterations():
    rng = np.random.default_rng(17)
    problem = random_qp(rng, 15, 20)
    full = qp.solve_qp(problem)
    assert full.iterations >= 3
    limited = qp.solve_qp(problem, max_iterations=full.iterations - 1)
    assert limited.status == qp.MAX_ITERATIONS
    assert limited.iterations == full.iterations - 1
    exact = qp.solve_qp(problem, max_iterations=full.iterations)
    assert exact.status == qp.SOLVED and exact.iterations == full.iterations


def test_not_positive_definite():
    H = np.diag([1.0, 0.0, 1.0])
    problem = qp.QPProblem(H=H, g=np.ones(3), A=np.zeros((0, 3)), lbA=np.zeros(0),
                           ubA=np.zeros(0), lb=-np.ones(3), ub=np.ones(3))
    result = qp.solve_qp(problem)
    assert result.status == qp.NOT_POSITIVE_DEFINITE
    assert np.all(result.z == 0.0)
    indefinite = qp.QPProblem(**{**problem.__dict__, "H": np.diag([1.0, -1.0, 1.0])})
    assert qp.solve_qp(indefinite).status == qp.NOT_POSITIVE_DEFINITE


def test_absent_bounds_as_infinity_and_big_values():
    rng = np.random.default_rng(19)
    base = random_qp(rng, 8, 6)
    lbA = base.lbA.copy()
    lbA[:3] = -np.inf
    ubA = base.ubA.copy()
    ubA[3:] = 1e25  # beyond qp.INF: absent
    problem = qp.QPProblem(H=base.H, g=base.g, A=base.A, lbA=lbA, ubA=ubA,
                           lb=np.full(8, -np.inf), ub=np.full(8, np.inf))
    result = qp.solve_qp(problem)
    assert result.status == qp.SOLVED
    assert_kkt(qp.QPProblem(**{**problem.__dict__, "ubA": np.where(ubA > 1e20, np.inf, ubA)}),
               result)
    # without constraints the solution is the unconstrained minimizer
    free = qp.QPProblem(H=base.H, g=base.g, A=np.zeros((0, 8)), lbA=np.zeros(0),
                        ubA=np.zeros(0), lb=np.full(8, -np.inf), ub=np.full(8, np.inf))
    np.testing.assert_allclose(qp.solve_qp(free).z, np.linalg.solve(base.H, -base.g),
                               rtol=1e-12, atol=1e-12)


def test_bad_input_is_refused():
    problem = random_qp(np.random.default_rng(1), 4, 2)
    with pytest.raises(qp.QPInputError, match="g must have 4"):
        qp.solve_qp(qp.QPProblem(**{**problem.__dict__, "g": np.ones(3)}))
    with pytest.raises(qp.QPInputError, match="warm start"):
        qp.solve_qp(problem, warm_start=qp.WorkingSet((9,), (qp.LOWER,)))
    with pytest.raises(qp.QPInputError, match="warm start"):
        qp.solve_qp(problem, warm_start=qp.WorkingSet((0,), (0,)))
    with pytest.raises(qp.QPInputError, match="max_iterations"):
        qp.solve_qp(problem, max_iterations=-1)


def test_the_givens_norm_survives_underflowing_and_overflowing_squares():
    """qp._givens_norm (C: nmpc_rt_givens_norm) is sqrt(a^2 + b^2) as written where that is
    exact to rounding, and the same number scaled by max(|a|, |b|) where the squares
    underflow or overflow (then the plain formula gives 0 or inf, and the rotation 0 / 0)."""
    tiny = qp.GIVENS_SAFE_MIN * 1e-10
    huge = float(np.sqrt(qp.GIVENS_SAFE_MAX))
    assert tiny * tiny == 0.0 and (3 * huge) * (3 * huge) == np.inf
    assert qp._givens_norm(3.0, 4.0) == 5.0
    assert qp._givens_norm(0.0, tiny) == tiny
    assert abs(qp._givens_norm(3 * tiny, -4 * tiny) / (5 * tiny) - 1) <= 2 * qp.MACHINE_EPS
    assert abs(qp._givens_norm(-3 * huge, 4 * huge) / (5 * huge) - 1) <= 2 * qp.MACHINE_EPS


@pytest.mark.parametrize("structure", ["lag", "lower"])
def test_the_change_of_variables_is_the_inverse_factor_times_T(structure):
    """qp._change_variables (C: change_variables) forms U_w^-1 T' from the reversed factor
    L = P U_w P by forward substitution, column by column: to rounding the product with the
    inverse, exactly upper triangular (the zeros before each column's first row stay
    exact), for the lag's T (two nonzeros per row) and a full lower triangle."""
    from attitude_nmpc.problem import lag_basis

    rng = np.random.default_rng(17)
    n = 15
    B = rng.normal(size=(n, n))
    L = np.linalg.cholesky(B @ B.T / n + 0.5 * np.eye(n))
    if structure == "lag":
        T = lag_basis.command_map(np.array([0.87, 0.9, 0.8]), n // 3) * rng.uniform(
            0.05, 0.2, n)[None, :]
    else:
        T = np.tril(rng.normal(size=(n, n))) + 3 * np.eye(n)
    U = L[::-1, ::-1]
    expected = np.linalg.solve(U, T.T)
    Jt = qp._change_variables(L, T)
    assert np.array_equal(np.tril(Jt, -1), np.zeros((n, n)))
    assert np.max(np.abs(Jt - expected)) <= 1e-12 * np.max(np.abs(expected))


def test_the_change_of_variables_leaves_an_upper_triangular_factor():
    """With a change of variables the factor of H_w is taken in reversed order, so that J'
    (Jt) is upper triangular, the structure qp.c's rotations and products skip, and still
    J J' = H^-1 with H = T^-T H_w T^-1."""
    from attitude_nmpc.problem import lag_basis

    rng = np.random.default_rng(3)
    n = 15
    T = lag_basis.command_map(np.array([0.87, 0.9, 0.8]), n // 3) * rng.uniform(
        0.05, 0.2, n)[None, :]
    B = rng.normal(size=(n, n))
    H_w = B @ B.T / n + 0.5 * np.eye(n)
    T_inverse = np.linalg.inv(T)
    H = T_inverse.T @ H_w @ T_inverse
    problem = qp.QPProblem(H=(H + H.T) / 2, g=rng.normal(size=n), A=np.zeros((0, n)),
                           lbA=np.zeros(0), ubA=np.zeros(0), lb=-np.ones(n), ub=np.ones(n),
                           T=T, H_w=H_w)
    ws = qp._Workspace(qp._check_problem(problem))
    z0 = qp._factor_hessian(ws, qp.WorkingSet())
    assert np.array_equal(np.tril(ws.Jt, -1), np.zeros((n, n)))
    J = ws.Jt.T
    H_inverse = T @ np.linalg.inv(H_w) @ T.T
    assert np.max(np.abs(J @ J.T - H_inverse)) <= 1e-12 * np.max(np.abs(H_inverse))
    assert np.max(np.abs(z0 + H_inverse @ problem.g)) <= 1e-12 * np.max(np.abs(z0))


def test_the_cholesky_update_is_the_factor_of_the_sum():
    """cholesky_update (qp.c's rank-one updates of a factor): L L' + x x' to rounding, and a
    valid factor (lower, positive diagonal) even where x x' is 1e8 times L L'."""
    rng = np.random.default_rng(5)
    for scale in (1.0, 1e4):
        B = rng.normal(size=(8, 8))
        L = np.linalg.cholesky(B @ B.T / 8 + 0.1 * np.eye(8))
        x = scale * rng.normal(size=8)
        expected = L @ L.T + np.outer(x, x)
        qp._cholesky_update(L, x.copy())
        assert np.allclose(np.triu(L, 1), 0.0) and np.all(np.diag(L) > 0)
        assert np.max(np.abs(L @ L.T - expected)) <= 1e-13 * np.max(np.abs(expected))
