"""The C runtime's QP/QCQP (c_runtime/, built with cc and loaded through cffi) against its
numpy mirror: in double the same statuses, active sets and iteration counts and the same
numbers; in float, the numbers within what single precision allows. Also the symbol rules
(prefix, no malloc/stdio/exit) and the runtime's own CTest suite."""
from __future__ import annotations

import shutil
import subprocess
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from attitude_nmpc.problem import lag_basis
from attitude_nmpc.reference import qp
from attitude_nmpc.resources import c_runtime_dir
from helpers.lag_subproblems import crazyflie_lag, subproblems
from helpers.qp_problems import attitude_qcqp, random_qcqp, random_qp
from helpers.qp_runtime import WARNINGS, build_runtime

pytestmark = pytest.mark.slow  # C builds, whole closed loops or envelope grids: seconds each

MACHINE_EPS_FLOAT = float(np.finfo(np.float32).eps)
# Double lockstep: same operations in the same order, so the results agree to the last
# bits; 1e-12 relative (the lead's lockstep requirement) leaves room for a compiler that
# orders a sum differently.
LOCKSTEP_RTOL = 1e-12


@pytest.fixture(scope="module")
def c_double(tmp_path_factory):
    return build_runtime(tmp_path_factory.mktemp("qp_double"), "double", nmax=15, mmax=20)


@pytest.fixture(scope="module")
def c_float(tmp_path_factory):
    return build_runtime(tmp_path_factory.mktemp("qp_float"), "float", nmax=15, mmax=20)


def close(a, b, scale=1.0):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.max(np.abs(a - b), initial=0.0) <= LOCKSTEP_RTOL * max(
        scale, np.max(np.abs(a), initial=0.0))


def problems(seed: int, count: int):
    """Problems shaped like the subproblem (n = 15, m = 20): half from the attitude model,
    half random (with more active rows)."""
    rng = np.random.default_rng(seed)
    for k in range(count):
        yield attitude_qcqp(rng) if k % 2 == 0 else random_qcqp(rng, 15, 20)


def assert_same_qp(py: qp.QPResult, c: qp.QPResult) -> None:
    assert (c.status, c.iterations, c.active) == (py.status, py.iterations, py.active)
    assert close(c.z, py.z)
    scale = max(1.0, np.max(np.abs(py.y_rows), initial=0.0), np.max(np.abs(py.y_bounds)))
    assert close(c.y_rows, py.y_rows, scale) and close(c.y_bounds, py.y_bounds, scale)


def assert_same_qcqp(py: qp.QCQPResult, c: qp.QCQPResult) -> None:
    """The same search in C as in Python: status, steps, iterations, QP iterate and lam."""
    assert (c.status, c.multiplier_steps, c.iterations) == (
        py.status, py.multiplier_steps, py.iterations)
    assert_same_qp(py.qp, c.qp)
    assert close(c.lam, py.lam, scale=0.0)


def test_double_qp_lockstep(c_double):
    statuses = Counter()
    for problem, _, _, _ in problems(101, 200):
        py, c = qp.solve_qp(problem), c_double.solve_qp(problem)
        assert_same_qp(py, c)
        statuses[py.status] += 1
        # warm start from a neighbouring problem's active set
        nearby = qp.QPProblem(**{**problem.__dict__, "g": problem.g * 1.05})
        warm = qp.solve_qp(nearby).active
        assert_same_qp(qp.solve_qp(problem, warm), c_double.solve_qp(problem, warm))
    assert statuses[qp.SOLVED] >= 180


def test_double_qcqp_lockstep(c_double):
    statuses, active = Counter(), 0
    for problem, Lq, cq, r2 in problems(103, 300):
        py = qp.solve_qcqp(problem, Lq, cq, r2, tolerance=1e-6)
        c = c_double.solve_qcqp(problem, Lq, cq, r2, tolerance=1e-6)
        assert_same_qcqp(py, c)
        assert close(c.h, py.h, scale=r2)
        statuses[py.status] += 1
        active += py.lam > 0.0
        # warm start from the previous lam and active set of a neighbouring problem
        nearby = qp.solve_qcqp(problem, Lq, cq * 1.02, r2, tolerance=1e-6)
        py = qp.solve_qcqp(problem, Lq, cq, r2, warm_start=nearby.qp.active,
                           lam_start=nearby.lam, tolerance=1e-6)
        c = c_double.solve_qcqp(problem, Lq, cq, r2, warm_start=nearby.qp.active,
                                lam_start=nearby.lam, tolerance=1e-6)
        assert (c.status, c.multiplier_steps, c.iterations) == (
            py.status, py.multiplier_steps, py.iterations)
        assert_same_qp(py.qp, c.qp)
    assert statuses[qp.SOLVED] >= 270
    assert 90 <= active <= 210  # the ellipsoid is active about half of the time


def test_double_qcqp_lockstep_with_a_small_multiplier_budget(c_double):
    """With 3 multiplier steps, hard searches toward a far terminal set stop where the budget
    cannot reach the residual model's root and its working set stays dual feasible (qcqp.c
    reach, model_dual_feasible): in C as in Python."""
    stops = 0
    for problem, Lq, cq, r2 in problems(107, 200):
        py = qp.solve_qcqp(problem, Lq, 30.0 * cq, r2, tolerance=1e-6, max_multiplier_steps=3)
        c = c_double.solve_qcqp(problem, Lq, 30.0 * cq, r2, tolerance=1e-6,
                                max_multiplier_steps=3)
        assert_same_qcqp(py, c)
        stops += py.status == qp.MAX_ITERATIONS and py.multiplier_steps < 3
    assert stops >= 40  # measured: 65 of 200


def test_double_special_cases_lockstep(c_double):
    rng = np.random.default_rng(5)
    base = random_qp(rng, 10, 8)
    cases = [base]
    # duplicate and zero-width rows
    A = np.vstack((base.A, base.A[:3]))
    lbA, ubA = np.concatenate((base.lbA, base.lbA[:3])), np.concatenate((base.ubA, base.ubA[:3]))
    cases.append(qp.QPProblem(**{**base.__dict__, "A": A, "lbA": lbA, "ubA": ubA}))
    z_f = 0.5 * qp.solve_qp(base).z
    values = base.A @ z_f
    lo, hi = np.minimum(base.lbA, values), np.maximum(base.ubA, values)
    lo[:3] = hi[:3] = values[:3]
    cases.append(qp.QPProblem(**{**base.__dict__, "lbA": lo, "ubA": hi}))
    # infeasible: crossed row, contradicting rows
    crossed = base.lbA.copy()
    crossed[0] = base.ubA[0] + 1.0
    cases.append(qp.QPProblem(**{**base.__dict__, "lbA": crossed}))
    cases.append(qp.QPProblem(**{**base.__dict__, "A": np.vstack((base.A, base.A[0], -base.A[0])),
                                 "lbA": np.concatenate((base.lbA, [1.0, 1.0])),
                                 "ubA": np.concatenate((base.ubA, [np.inf, np.inf]))}))
    # not positive definite, absent bounds
    cases.append(qp.QPProblem(**{**base.__dict__, "H": base.H - 2 * np.linalg.eigvalsh(base.H)[0]
                                 * np.eye(10)}))
    cases.append(qp.QPProblem(**{**base.__dict__, "lb": np.full(10, -np.inf),
                                 "ubA": np.full(8, 1e30)}))
    seen = set()
    for problem in cases:
        py, c = qp.solve_qp(problem), c_double.solve_qp(problem)
        assert_same_qp(py, c)
        for limit in (0, 1, 2):
            assert_same_qp(qp.solve_qp(problem, max_iterations=limit),
                           c_double.solve_qp(problem, max_iterations=limit))
        seen.add(py.status)
    assert {qp.SOLVED, qp.INFEASIBLE, qp.NOT_POSITIVE_DEFINITE} <= seen


def test_invalid_input_in_c(c_double):
    problem = random_qp(np.random.default_rng(1), 4, 2)
    bad = c_double.solve_qp(problem, warm_start=qp.WorkingSet((99,), (qp.LOWER,)))
    assert bad.status == qp.INVALID_INPUT
    assert c_double.status_message(qp.INVALID_INPUT) == "invalid input"
    assert c_double.status_message(qp.INEXACT).startswith("multiplier search")
    Lq, cq = np.ones((1, 4)), np.zeros(1)
    assert c_double.solve_qcqp(problem, Lq, cq, -1.0).status == qp.INVALID_INPUT
    assert c_double.solve_qcqp(problem, Lq, cq, 1.0, tolerance=2.0).status == qp.INVALID_INPUT


def float_bound(H: np.ndarray, z: np.ndarray) -> float:
    """What single precision allows: a backward stable solve (Cholesky, orthogonal updates)
    has a backward error of a few n eps, so the forward error is below n cond(H) eps
    relative (the textbook bound, not fitted to these runs)."""
    n = H.shape[0]
    return n * np.linalg.cond(H) * MACHINE_EPS_FLOAT * max(1.0, np.max(np.abs(z)))


def test_float_qp_against_double(c_float):
    statuses = Counter()
    for problem, _, _, _ in problems(107, 200):
        py, c = qp.solve_qp(problem), c_float.solve_qp(problem)
        statuses[(py.status, c.status)] += 1
        if py.status == qp.SOLVED and c.status == qp.SOLVED:
            assert np.max(np.abs(c.z - py.z)) <= float_bound(problem.H, py.z)
    # the same statuses, but for a few borderline problems in 200
    assert sum(v for (a, b), v in statuses.items() if a == b) >= 195, statuses


def test_float_qcqp_against_double(c_float):
    tolerance = 1e-3  # the recommended float band: h is computed with ~cond(H) eps noise
    statuses = Counter()
    for problem, Lq, cq, r2 in problems(109, 200):
        py = qp.solve_qcqp(problem, Lq, cq, r2, tolerance=tolerance)
        c = c_float.solve_qcqp(problem, Lq, cq, r2, tolerance=tolerance)
        statuses[(py.status, c.status)] += 1
        if py.status == qp.INFEASIBLE:
            # far from feasible: certified, or H + 2 lam Lq'Lq lost definiteness in float
            assert c.status in (qp.INFEASIBLE, qp.NOT_POSITIVE_DEFINITE)
            continue
        assert py.status == qp.SOLVED
        assert c.status in (qp.SOLVED, qp.INEXACT)
        # the float z is the QP solution at its own lam, to float accuracy ...
        G = Lq.T @ Lq
        at_lam = qp.QPProblem(**{**problem.__dict__, "H": problem.H + 2 * c.lam * G,
                                 "g": problem.g + 2 * c.lam * Lq.T @ cq})
        reference = qp.solve_qp(at_lam)
        bound = float_bound(at_lam.H, reference.z)
        assert np.max(np.abs(c.z - reference.z)) <= bound
        # ... and that lam puts h in the band, up to the effect of that error on h
        residual = Lq @ c.z + cq
        h = float(residual @ residual) - r2
        h_error = 2.0 * np.linalg.norm(Lq, 2) * np.linalg.norm(residual) * bound * np.sqrt(15)
        if c.lam > 0.0:
            assert -tolerance * r2 - h_error <= h <= h_error
        else:
            assert h <= h_error
    # INEXACT only where float rounding keeps h from the band
    assert statuses[(qp.SOLVED, qp.INEXACT)] <= 10, statuses


def test_runtime_symbols_are_prefixed_and_free_of_forbidden_calls(tmp_path):
    runtime = c_runtime_dir() / "qp"
    (tmp_path / "nmpc_rt_config.h").write_text(
        "#define NMPC_RT_PREFIX sym_test_\n#define NMPC_RT_SINGLE_PRECISION 1\n"
        "#define NMPC_RT_QP_NMAX 15\n#define NMPC_RT_QP_MMAX 20\n")
    forbidden = {"malloc", "calloc", "realloc", "free", "printf", "fprintf", "puts", "putchar",
                 "fputs", "fwrite", "exit", "abort", "_exit", "stdout", "stderr"}
    for source in sorted(runtime.glob("*.c")):
        obj = tmp_path / (source.stem + ".o")
        subprocess.run(["cc", *WARNINGS, "-O2", "-I", str(tmp_path), "-I", str(runtime), "-c",
                        str(source), "-o", str(obj)], check=True)
        symbols = subprocess.run(["nm", str(obj)], check=True, capture_output=True,
                                 text=True).stdout.split("\n")
        for line in symbols:
            parts = line.split()
            if len(parts) == 3 and parts[1] in "TDBR":
                assert parts[2].startswith("sym_test_"), f"{source.name}: {parts[2]}"
            if len(parts) == 2 and parts[0] == "U":
                assert parts[1] not in forbidden, f"{source.name} uses {parts[1]}"
                # float build: no double maths (sqrt/fabs instead of sqrtf/fabsf)
                assert parts[1] not in ("sqrt", "fabs"), f"{source.name} uses {parts[1]}"


@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake is not installed")
def test_ctest_suite(tmp_path):
    source = Path(__file__).resolve().parent / "runtime"
    build = tmp_path / "build"
    for command in (["cmake", "-S", str(source), "-B", str(build)],
                    ["cmake", "--build", str(build)],
                    ["ctest", "--test-dir", str(build), "--output-on-failure"]):
        done = subprocess.run(command, capture_output=True, text=True)
        assert done.returncode == 0, done.stdout + done.stderr
    assert "100% tests passed" in done.stdout


def test_double_soft_qcqp_lockstep(c_double):
    """The capped multiplier (exact-penalty ellipsoid) in C equals the numpy mirror."""
    statuses = Counter()
    for problem, Lq, cq, r2 in problems(211, 100):
        hard = qp.solve_qcqp(problem, Lq, cq, r2, tolerance=1e-6)
        lam_max = 0.5 * hard.lam if hard.lam > 0.0 else 1.0
        py = qp.solve_qcqp(problem, Lq, cq, r2, lam_max=lam_max, tolerance=1e-6)
        c = c_double.solve_qcqp(problem, Lq, cq, r2, lam_max=lam_max, tolerance=1e-6)
        assert_same_qcqp(py, c)
        assert close(c.h, py.h, scale=r2)
        statuses[py.status] += 1
    assert statuses[qp.PENALIZED] >= 20  # every problem whose ellipsoid was active


@pytest.mark.parametrize("precision", ["double", "float"])
def test_relaxed_search_after_a_hard_one_reuses_its_first_qp(precision, c_double, c_float):
    """qcqp_relaxed_after_hard writes, bit for bit, what qcqp_solve computes for the relaxed
    search with no multiplier step left after a hard search of the same problem, from the
    same warm start and lam_start (its only QP is the hard search's first one), and declines
    exactly when that does not hold."""
    c = c_double if precision == "double" else c_float
    tolerance = 1e-6 if precision == "double" else 1e-3
    reused = Counter()
    for k, (problem, Lq, cq, r2) in enumerate(problems(307, 60)):
        # far from the ellipsoid half of the time (cq scaled), so that hard searches fail
        cq = cq * (1.0 if k % 4 < 2 else 30.0)
        nearby = qp.solve_qcqp(problem, Lq, cq * 1.02, r2, tolerance=1e-6)
        for hard_steps, budget in ((0, 60), (1, 60), (3, 60), (3, 4)):
            warm, lam_start = nearby.qp.active, nearby.lam
            hard = c.solve_qcqp(problem, Lq, cq, r2, warm_start=warm, lam_start=lam_start,
                                max_iterations=budget, max_multiplier_steps=hard_steps,
                                tolerance=tolerance)
            # the cap below, at (PENALIZED when h > 0 there) and above lam_start
            lam_max = (0.5 * lam_start + 0.1, lam_start if lam_start > 0.0 else 0.1,
                       2.0 * lam_start + 0.1)[k % 3]
            left = budget - hard.iterations
            fast = c.relaxed_after_hard(problem, Lq, cq, r2, lam_max, left, 0, tolerance)
            slow = c.solve_qcqp(problem, Lq, cq, r2, warm_start=warm, lam_start=lam_start,
                                lam_max=lam_max, max_iterations=left, max_multiplier_steps=0,
                                tolerance=tolerance)
            if fast is None:
                # declined for a documented reason only: the hard search may have ended at
                # its first QP (no multiplier step), the relaxed one starts at lam_max, or
                # the QP needs more iterations than are left
                assert (hard.multiplier_steps == 0 or lam_start > lam_max
                        or slow.qp.status == qp.MAX_ITERATIONS)
                continue
            reused[slow.status] += 1
            assert (fast.status, fast.multiplier_steps, fast.iterations, fast.qp.active) == (
                slow.status, slow.multiplier_steps, slow.iterations, slow.qp.active)
            for a, b in ((fast.z, slow.z), (fast.qp.y_rows, slow.qp.y_rows),
                         (fast.qp.y_bounds, slow.qp.y_bounds), ([fast.lam, fast.h],
                                                                [slow.lam, slow.h])):
                assert np.array_equal(np.asarray(a), np.asarray(b))
        # a relaxed search with a multiplier step left is not answered from the hard one
        hard = c.solve_qcqp(problem, Lq, cq, r2, warm_start=nearby.qp.active,
                            lam_start=nearby.lam, max_multiplier_steps=0, tolerance=tolerance)
        assert c.relaxed_after_hard(problem, Lq, cq, r2, 1e3, 60, 1, tolerance) is None
        if hard.status not in (qp.SOLVED, qp.INFEASIBLE):  # it kept its first QP
            assert c.relaxed_after_hard(problem, Lq, cq, r2, 1e3, 60, 0, tolerance) is not None
    assert reused[qp.PENALIZED] >= 5 and reused[qp.INEXACT] >= 20


def test_the_work_charges_equal_the_mirror(c_double, c_float):
    """qcqp_work_charges in 32-bit integer arithmetic gives the mirror's charges at every size
    up to n = 1000 (the horizon's limit of 200 gives 601) and up to 12 ellipsoid rows."""
    sizes = [(n, p) for n in (*range(1, 80), 99, 150, 301, 450, 601, 800, 1000)
             for p in (1, 3, 6, 9, 12)]
    for n, p in sizes:
        expected = qp.work_charges(n, p)
        assert c_double.work_charges(n, p) == expected, (n, p)
        assert c_float.work_charges(n, p) == expected, (n, p)


@pytest.fixture(scope="module")
def c_double_30(tmp_path_factory):
    return build_runtime(tmp_path_factory.mktemp("qp_double_30"), "double", nmax=30, mmax=40)


def test_double_work_budget_at_a_larger_size_lockstep(c_double_30):
    """At n = 30 (the QP of N = 10) the C search charges the scaled charges as the mirror
    does: the same statuses, iterations and work under budgets that stop it."""
    rng = np.random.default_rng(331)
    charges = qp.work_charges(30, 6)
    assert charges.qp > qp.WORK_QP and charges.iteration > qp.WORK_ITERATION
    stopped = 0
    for k in range(40):
        problem, Lq, cq, r2 = random_qcqp(rng, 30, 40)
        lam_max = (np.inf, 1e3)[k % 2]
        for max_work in (charges.qp - 1, charges.qp + 2 * charges.iteration, 200, 400):
            py = qp.solve_qcqp(problem, Lq, cq, r2, lam_max=lam_max, tolerance=1e-6,
                               max_multiplier_steps=3, max_work=max_work)
            c = c_double_30.solve_qcqp(problem, Lq, cq, r2, lam_max=lam_max,
                                       tolerance=1e-6, max_multiplier_steps=3,
                                       max_work=max_work)
            assert (c.status, c.multiplier_steps, c.iterations, c.work, c.resumable) == (
                py.status, py.multiplier_steps, py.iterations, py.work, py.resumable)
            assert c.work <= max_work
            stopped += py.status == qp.MAX_ITERATIONS
    assert stopped >= 40  # at least the budgets below one QP's setup


def test_double_work_budget_and_resume_lockstep(c_double):
    """The work budget (qcqp.h NMPC_RT_QCQP_WORK_*) and the resumed QP in C equal the numpy
    mirror: the same statuses, iterations, work and resumability, the same numbers; a QP
    stopped on its iteration limit and resumed on the next problem (new g, bounds and cq on
    the same H, A and Lq: qcqp_solve with resume = 1) ends where the mirror's does."""
    stopped_by_work = resumed = 0
    for k, (problem, Lq, cq, r2) in enumerate(problems(313, 120)):
        lam_max = (np.inf, 1e3)[k % 2]
        for max_work in (20, 45, 70, 100):
            py = qp.solve_qcqp(problem, Lq, cq, r2, lam_max=lam_max, tolerance=1e-6,
                               max_multiplier_steps=3, max_work=max_work)
            c = c_double.solve_qcqp(problem, Lq, cq, r2, lam_max=lam_max, tolerance=1e-6,
                                    max_multiplier_steps=3, max_work=max_work)
            assert (c.status, c.multiplier_steps, c.iterations, c.work, c.resumable) == (
                py.status, py.multiplier_steps, py.iterations, py.work, py.resumable)
            assert c.work <= max_work
            assert_same_qp(py.qp, c.qp)
            stopped_by_work += py.status == qp.MAX_ITERATIONS
        py = qp.solve_qcqp(problem, Lq, cq, r2, lam_max=lam_max, tolerance=1e-6,
                           max_iterations=2, max_multiplier_steps=3)
        c = c_double.solve_qcqp(problem, Lq, cq, r2, lam_max=lam_max, tolerance=1e-6,
                                max_iterations=2, max_multiplier_steps=3)
        assert (c.status, c.resumable) == (py.status, py.resumable)
        if not py.resumable:
            continue
        shift = 0.05 * np.abs(problem.ubA - problem.lbA)
        moved = qp.QPProblem(**{**problem.__dict__, "g": 1.02 * problem.g,
                                "lbA": problem.lbA + shift, "ubA": problem.ubA + shift})
        py_next = qp.solve_qcqp(moved, Lq, 0.98 * cq, r2, lam_start=py.lam, lam_max=lam_max,
                                tolerance=1e-6, max_multiplier_steps=3, resume=py)
        c_next = c_double.resume_qcqp(moved, Lq, 0.98 * cq, r2, lam=c.lam, lam_max=lam_max,
                                      tolerance=1e-6, max_multiplier_steps=3)
        assert (c_next.status, c_next.multiplier_steps, c_next.iterations, c_next.work) == (
            py_next.status, py_next.multiplier_steps, py_next.iterations, py_next.work)
        assert_same_qp(py_next.qp, c_next.qp)
        resumed += 1
    # measured: 306 of the 480 budgeted searches stopped, 62 of the 120 stopped QPs resumed
    assert stopped_by_work >= 200 and resumed >= 40


def test_strided_storage_gives_the_same_results(c_double):
    """H, A and Lq read with row strides (ldh, lda, ldl: a problem stored inside the arrays
    of a larger one, padded here with NaN) give bit for bit the results of contiguous
    storage: the same entries in the same operations."""
    for problem, Lq, cq, r2 in problems(307, 40):
        dense = c_double.solve_qcqp(problem, Lq, cq, r2, tolerance=1e-6)
        strided = c_double.solve_qcqp(problem, Lq, cq, r2, tolerance=1e-6, padding=3)
        assert (strided.status, strided.multiplier_steps, strided.iterations, strided.lam) == (
            dense.status, dense.multiplier_steps, dense.iterations, dense.lam)
        np.testing.assert_array_equal(strided.z, dense.z)
        np.testing.assert_array_equal(strided.qp.y_rows, dense.qp.y_rows)
        qp_dense = c_double.solve_qp(problem)
        qp_strided = c_double.solve_qp(problem, padding=1)
        assert qp_strided.active == qp_dense.active
        np.testing.assert_array_equal(qp_strided.z, qp_dense.z)


def test_strides_below_the_row_length_are_invalid(c_double):
    problem = random_qp(np.random.default_rng(2), 4, 2)
    keep: list = []
    c_problem = c_double._problem(problem, keep)
    c_problem.lda = 3  # rows of 4 entries cannot be 3 apart
    result = c_double.ffi.new("qp_result *")
    status = c_double._fn["qp_solve"](c_double.workspace, c_problem, c_double.ffi.NULL, 100,
                                      result)
    assert status == qp.INVALID_INPUT


def with_change_of_variables(problem: qp.QPProblem, Lq, rng):
    """The problem with a change of variables z = T w like the lag's (problem/lag_basis.py:
    block lower bidiagonal, lag factor 0.87, a random Jacobi-like scale), H_w = T'HT, and
    Lq T."""
    n = problem.H.shape[0]
    T = lag_basis.command_map(np.full(3, 0.87), n // 3) * rng.uniform(0.05, 0.2, n)[None, :]
    H_w = T.T @ problem.H @ T
    return qp.QPProblem(**{**problem.__dict__, "T": T, "H_w": (H_w + H_w.T) / 2}), Lq @ T


def same_in_c_and_without_the_change(c_double, problem: qp.QPProblem,
                                     changed: qp.QPProblem) -> int:
    """The QP with a change of variables: C and Python in lockstep, and the problem's own
    solution (the same status and z as without T, up to the conditioning of the two
    factorizations: cond(H) about 1e3 here, so 1e-9 of z is a thousand times the rounding).
    Returns the status."""
    py, c = qp.solve_qp(changed), c_double.solve_qp(changed)
    assert_same_qp(py, c)
    plain = qp.solve_qp(problem)
    assert py.status == plain.status
    if py.status == qp.SOLVED:
        assert np.max(np.abs(py.z - plain.z)) <= 1e-9 * max(1.0, np.max(np.abs(plain.z)))
    return py.status


def test_double_change_of_variables_lockstep(c_double):
    """With a change of variables (qp.h) C and Python agree as without one, and the solution
    is the problem's own (same_in_c_and_without_the_change); the QCQP in lockstep too."""
    rng = np.random.default_rng(211)
    statuses = Counter()
    for problem, Lq, cq, r2 in problems(113, 60):
        changed, Lq_w = with_change_of_variables(problem, Lq, rng)
        statuses[same_in_c_and_without_the_change(c_double, problem, changed)] += 1
        py = qp.solve_qcqp(changed, Lq, cq, r2, tolerance=1e-6, Lq_w=Lq_w)
        c = c_double.solve_qcqp(changed, Lq, cq, r2, tolerance=1e-6, Lq_w=Lq_w)
        assert_same_qcqp(py, c)
    assert statuses[qp.SOLVED] >= 50


def test_a_change_of_variables_needs_its_parts(c_double):
    """T without H_w is invalid input, in C and in Python; a QCQP with T needs Lq_w."""
    problem, Lq, cq, r2 = next(problems(117, 1))
    changed, Lq_w = with_change_of_variables(problem, Lq, np.random.default_rng(3))
    broken = qp.QPProblem(**{**changed.__dict__, "H_w": None})
    assert c_double.solve_qp(broken).status == qp.INVALID_INPUT
    with pytest.raises(qp.QPInputError):
        qp.solve_qp(broken)
    with pytest.raises(qp.QPInputError):
        qp.solve_qcqp(changed, Lq, cq, r2)
    assert c_double.solve_qcqp(changed, Lq, cq, r2).status == qp.INVALID_INPUT


def test_double_change_of_variables_lower_triangular_lockstep(c_double):
    """A change of variables with a full lower triangular T (more than two nonzeros per row:
    change_variables' other branch, qp.c) in lockstep too, and the problem's own solution."""
    rng = np.random.default_rng(223)
    solved = 0
    for problem, _, _, _ in problems(127, 20):
        n = problem.H.shape[0]
        T = np.eye(n) + np.tril(rng.uniform(-0.3, 0.3, (n, n)), -1)
        H_w = T.T @ problem.H @ T
        changed = qp.QPProblem(**{**problem.__dict__, "T": T, "H_w": (H_w + H_w.T) / 2})
        solved += same_in_c_and_without_the_change(c_double, problem, changed) == qp.SOLVED
    assert solved >= 15


def test_float_penalized_qcqp_of_the_lag(tmp_path):
    """The lag's penalized QPs (docs/method.md §12.4; crazyflie.toml's subproblems at lam_max =
    its terminal_penalty, 1): 2 lam Lq'Lq exceeds H's small eigenvalues by 1e7 and more.
    Formed as a sum in float (no change of variables) the factorization fails on many of them
    (measured 23 of 60); with the change of variables the search updates H_w's factor with
    Lq_w's rows (qp_solve_updated): none fails, and z is double's within 2e-3 u_max (measured
    at most 5.9e-4; a wrong active set or factor is off by 0.1 to 2)."""
    runtime = build_runtime(tmp_path, "float", nmax=15, mmax=20, pmax=9)
    config, design, model, data = crazyflie_lag()
    failed_as_a_sum = 0
    for sub in subproblems(design, model, data, 60):
        plain = qp.QPProblem(sub.H, sub.g, sub.A, sub.lbA, sub.ubA, sub.lb, sub.ub)
        changed = replace(plain, T=sub.T, H_w=sub.H_w)
        options = dict(lam_max=config.rti.terminal_penalty, tolerance=1e-3)
        reference = qp.solve_qcqp(changed, sub.Lq, sub.cq, 1.0, Lq_w=sub.Lq_w, **options)
        c = runtime.solve_qcqp(changed, sub.Lq, sub.cq, 1.0, Lq_w=sub.Lq_w, **options)
        assert c.status == reference.status == qp.PENALIZED
        assert np.max(np.abs(c.z - reference.z)) <= 2e-3
        failed_as_a_sum += runtime.solve_qcqp(plain, sub.Lq, sub.cq, 1.0, **options).status \
            == qp.NOT_POSITIVE_DEFINITE
    assert failed_as_a_sum >= 10


_UPDATE_CDEF = """
void {prefix}cholesky_update(int n, {real} *L, int ldl, {real} *x);
void {prefix}cholesky_update_pair(int n, {real} *L, int ldl, {real} *x, {real} *y);
"""


@pytest.mark.parametrize("precision", ["double", "float"])
def test_the_paired_rank_one_updates_are_two_updates(tmp_path, precision):
    """linalg.c cholesky_update_pair (qp.c's multiplier Hessians, two rows of Lq_w per pass
    over the factor) gives the numbers of cholesky_update by x and then by y, to the last
    bit, with zeros in x, in y and in both (the rotations they skip)."""
    runtime = build_runtime(tmp_path, precision, nmax=15, mmax=20, extra_cdef=_UPDATE_CDEF)
    update = getattr(runtime.lib, runtime.prefix + "cholesky_update")
    pair = getattr(runtime.lib, runtime.prefix + "cholesky_update_pair")
    ffi, dtype = runtime.ffi, runtime.dtype
    rng = np.random.default_rng(11)
    n, ld = 12, 15
    B = rng.normal(size=(n, n))
    L0 = np.zeros((n, ld))
    L0[:, :n] = np.linalg.cholesky(B @ B.T / n + 0.1 * np.eye(n))
    for scale in (1.0, 1e3):
        x0, y0 = scale * rng.normal(size=n), scale * rng.normal(size=n)
        x0[[0, 5]] = 0.0  # x skips column 0, y column 3, both column 5
        y0[[3, 5]] = 0.0
        buffers = [np.array(v, dtype=dtype) for v in (L0, x0, y0, L0, x0, y0)]
        ptr = [ffi.cast(f"{precision} *", ffi.from_buffer(b)) for b in buffers]
        update(n, ptr[0], ld, ptr[1])
        update(n, ptr[0], ld, ptr[2])
        pair(n, ptr[3], ld, ptr[4], ptr[5])
        for one, other in zip(buffers[:3], buffers[3:]):
            assert np.array_equal(one, other)
        assert not np.array_equal(buffers[0], np.array(L0, dtype=dtype))


def test_with_a_change_of_variables_H_is_not_read(c_double):
    """With a change of variables the QCQP's estimates take H_w (qp.h, qcqp.c: the objective
    through T w = z, lam's scale, the objective's bound in w): C and Python in lockstep with
    H full of NaN, and an ellipsoid out of the box's reach certified INFEASIBLE by the dual
    bound in w (sound: every z of the box has |w_i| <= sigma_i)."""
    rng = np.random.default_rng(229)
    statuses = Counter()
    for problem, Lq, cq, r2 in problems(131, 20):
        changed, Lq_w = with_change_of_variables(problem, Lq, rng)
        blind = qp.QPProblem(**{**changed.__dict__, "H": np.full_like(problem.H, np.nan)})
        far = Lq @ np.full(problem.H.shape[0], 30.0)  # the ellipsoid's centre at z = -30
        for centre in (cq, far):
            py = qp.solve_qcqp(blind, Lq, centre, r2, tolerance=1e-6, Lq_w=Lq_w)
            c = c_double.solve_qcqp(blind, Lq, centre, r2, tolerance=1e-6, Lq_w=Lq_w)
            assert_same_qcqp(py, c)
            statuses[centre is far, py.status] += 1
    assert statuses[False, qp.SOLVED] >= 15
    assert statuses[True, qp.INFEASIBLE] >= 15
