"""CasADi functions shaped for code generation: the stage computations of the generated
controller (c_runtime/rti/, through the calls of templates/rti/model_calls.h.j2), each a
straight-line C function of fixed size that the controller calls in its loops over the
horizon (never unrolled over it).

`rk4_jacobians(model, u_max)`: one RK4 step with its Jacobians by forward sensitivities
(problem/rk4_sensitivities.py, where the lag's python-rti model takes it from too).

`rk4_with_angles(model, u_max)`: the same split in two (hoist_trigonometry): the sines and
cosines first, then the rest from them, which calls no libm function.

`condensing_kernels(data)`: the fixed-size products of the condensing (problem/subproblem.py's
H, rows and terminal factor), evaluated by the backward and forward recursions described in
the controller template, with the weights and bounds of the design baked in:
    cost_to_go(Lambda_next, A)      Lambda = Q + A' Lambda_next A   (lower triangle read,
                                    the lower triangle computed and mirrored)
    input_gain(Lambda_next, Bu)     LB = Lambda_next Bu
    advance(A_k, V, LB, Omega_k)    A_k V, 2 LB'V, and the four rows of stage k: V's phi,
                                    theta rows over angle_max, Omega_k V over rate_max
    terminal(V, LB, Omega_N)        S_factor_T V, 2 LB'V, and the rows of stage N (with the
                                    lag: also M and lead inputs; the angle rows are then
                                    the stopping points', subproblem.stop_row)
(the rows of 2 LB'V, of the stage's rows and of S_factor_T V each a separate output)
with V = G_{k,j} (block j of d x_k / d z). With the lag there is no cost_to_go nor
input_gain, and advance(A_k, V, Omega_k) and terminal(V, Omega_N, M, lead) form no H block:
the QP reads the Hessian in the applied torques only (_basis_kernels; c_runtime/qp/qp.h,
"A change of variables"). Those of the gradient (feedback_qp.c):
    affine_step(A_k, Bu_k, d, w)    A_k d - Bu_k w                  (d_{k+1})
    gradient_step(A_k, rho_next, t) Q t + A_k' rho_next             (rho_k)
    input_gradient(Bu_k, rho_next)  2 Bu_k' rho_next                (g_k)
    terminal_gradient(e)            (P/delta) e                     (rho_N),
and the stage cost of (11) (certificate.c's plan cost):
    stage_cost(e, u)                e'Q e + u'R u;
`terminal_kernels(P, S)`: certificate.c's terminal cost e'P e and the terminal set's
measure e'S e (30). The kernels know the entries of A, Bu and Omega
that are the same constant for every state and torque (known_entries: e.g. A's yaw column
e_psi, since psi appears nowhere in the dynamics, and Omega's zeros and its one), and skip
the products with them (the same sums, without the terms that are exactly zero).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from attitude_nmpc.problem.model import NU, NX, Model
from attitude_nmpc.problem.rk4_sensitivities import rk4_jacobians
from attitude_nmpc.problem.subproblem import SubproblemData


def rk4_step(model: Model, u_max) -> ca.Function:
    """(x, u) -> x_next: rk4_jacobians' RK4 step alone, that of the body-rate form (model.rk4
    up to rounding, in 243 instead of 352 operations on the paper's vehicle)."""
    x = ca.SX.sym("x", model.nx)
    u = ca.SX.sym("u", NU)
    return ca.Function("rk4", [x, u], [rk4_jacobians(model, u_max)(x, u)[0]], ["x", "u"],
                       ["x_next"])


_TRIGONOMETRIC = (ca.OP_SIN, ca.OP_COS)


def hoist_trigonometry(f: ca.Function) -> tuple[ca.Function, ca.Function]:
    """f split into (angles, rest): angles(inputs) -> t, the sines and cosines f evaluates,
    and rest(inputs, t) -> f's outputs, with t in place of those calls. rest calls no libm
    function, so that the controller calls the trigonometry from a small frame and the
    large straight-line rest is a leaf: a lower bound on the deepest stack (libm's sinf
    and cosf reduce huge arguments in a large frame of their own). The same operations on
    the same values: the results are bit-identical to f's.

    Both are built by replaying f's SX algorithm instruction by instruction."""
    inputs = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    plain = [None] * f.sz_w()  # f's own expressions
    hoisted = [None] * f.sz_w()  # the same with a symbol for each sine and cosine
    outputs = [[None] * f.nnz_out(i) for i in range(f.n_out())]
    angles, symbols, seen = [], [], {}
    alive = []  # every replayed node: their addresses (element_hash) must stay unique
    for k in range(f.n_instructions()):
        op, args, res = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_INPUT:
            plain[res[0]] = hoisted[res[0]] = inputs[args[0]].nz[args[1]]
        elif op == ca.OP_OUTPUT:
            outputs[res[0]][res[1]] = hoisted[args[0]]
        elif op == ca.OP_CONST:
            plain[res[0]] = hoisted[res[0]] = ca.SX(f.instruction_constant(k))
        elif op in _TRIGONOMETRIC:
            alive.append(hoisted[args[0]])
            key = (op, hoisted[args[0]].element_hash())
            if key not in seen:
                seen[key] = ca.SX.sym(f"t{len(symbols)}")
                symbols.append(seen[key])
                angles.append(ca.SX.unary(op, plain[args[0]]))
            plain[res[0]] = ca.SX.unary(op, plain[args[0]])
            hoisted[res[0]] = seen[key]
        elif len(args) == 1:
            plain[res[0]] = ca.SX.unary(op, plain[args[0]])
            hoisted[res[0]] = ca.SX.unary(op, hoisted[args[0]])
        elif len(args) == 2:
            plain[res[0]] = ca.SX.binary(op, plain[args[0]], plain[args[1]])
            hoisted[res[0]] = ca.SX.binary(op, hoisted[args[0]], hoisted[args[1]])
        else:
            raise ValueError(f"hoist_trigonometry: {f.name()} has an operation with "
                             f"{len(args)} operands (code {op}), which it cannot replay")
    t = ca.SX.sym("t", len(symbols))
    rest_outputs = [ca.substitute(ca.SX(f.sparsity_out(i), ca.vertcat(*outputs[i])),
                                  ca.vertcat(*symbols), t) for i in range(f.n_out())]
    names_in = [f.name_in(i) for i in range(f.n_in())]
    angles_fn = ca.Function(f.name() + "_angles", inputs, [ca.vertcat(*angles)], names_in,
                            ["t"])
    rest_fn = ca.Function(f.name(), inputs + [t], rest_outputs, names_in + ["t"],
                          [f.name_out(i) for i in range(f.n_out())])
    return angles_fn, rest_fn


# The sines and cosines of the RK4 step: phi and theta at each of its four stages.
RK4_ANGLES = 4 * 2 * 2


def rk4_with_angles(model: Model, u_max) -> tuple[ca.Function, ca.Function]:
    """rk4_jacobians split by hoist_trigonometry: rk4_angles(x, u) -> t (RK4_ANGLES values)
    and rk4_jacobians(x, u, t) -> (x_next, A, Bu, omega_xy, Omega)."""
    angles, jacobians = hoist_trigonometry(rk4_jacobians(model, u_max))
    if angles.nnz_out(0) != RK4_ANGLES:
        raise ValueError(f"the RK4 step evaluates {angles.nnz_out(0)} sines and cosines, "
                         f"not {RK4_ANGLES} (phi and theta at four stages): update RK4_ANGLES")
    return ca.Function("rk4_angles", angles.sx_in(), angles.call(angles.sx_in()),
                       [angles.name_in(i) for i in range(angles.n_in())], ["t"]), jacobians


def _symmetric_from_lower(name: str, n: int = NX) -> tuple[ca.SX, ca.SX]:
    """A 6 x 6 (n x n) input whose lower triangle defines the symmetric matrix used (the upper
    triangle of the argument is never read)."""
    M = ca.SX.sym(name, n, n)
    return M, _lower_mirrored(M)


def known_entries(name: str, template: ca.SX) -> tuple[ca.SX, ca.SX]:
    """An input of template's shape, and the matrix the kernel uses: the template's entries
    that are constant (for every state and torque) in place of the argument's, which are
    never read; the others are the argument's."""
    M = ca.SX.sym(name, template.size1(), template.size2())
    used = ca.SX(M)
    for i in range(template.size1()):
        for j in range(template.size2()):
            if template[i, j].is_constant():
                used[i, j] = template[i, j]
    return M, used


def _lower_mirrored(M: ca.SX) -> ca.SX:
    """A symmetric M from its lower triangle: the upper one is not evaluated."""
    return ca.tril(M) + ca.tril(M, False).T


def condensing_kernels(model: Model, data: SubproblemData) -> dict[str, ca.Function]:
    """The condensing products (see the module docstring), by name, for the A and Bu of
    rk4_jacobians and the Omega of model.rate_constraint."""
    NX = data.nx  # the prediction state's size (9 with the lag)
    Q = ca.DM(data.Q)
    T = ca.DM(data.S_factor_T)
    x = ca.SX.sym("x", NX)
    _, A_of_x, Bu_of_x, _, _ = rk4_jacobians(model, data.u_max)(x, ca.SX.sym("u", NU))
    A_arg, A = known_entries("A", A_of_x)
    Bu_arg, Bu = known_entries("Bu", Bu_of_x)
    V = ca.SX.sym("V", NX, NU)
    LB = ca.SX.sym("LB", NX, NU)
    Omega_arg, Omega = known_entries("Omega", model.rate_constraint(x)[1])
    d, t, e, rho_next = (ca.SX.sym(name, NX) for name in ("d", "t", "e", "rho_next"))
    w = ca.SX.sym("w", NU)
    Lambda_arg, Lambda = _symmetric_from_lower("Lambda_next", NX)

    def rows(V_k):
        return ca.vertcat(V_k[0:2, :] / data.angle_max, ca.mtimes(Omega, V_k) / data.rate_max)

    # One output per row of the H block, of the stage's rows and of S_factor_T V: the C
    # passes the place of each in qp_H, qp_A and Lq (no copy from a scratch block).
    coupling = 2.0 * ca.mtimes(LB.T, V)
    H_rows = [coupling[a, :] for a in range(NU)]
    stage_rows = [rows(V)[a, :] for a in range(4)]
    # With the lag the terminal set is in D (x_N - x_e), D = blkdiag(I, M) with M = M(eta_d)
    # an input (lag_terminal_map): TV = S_factor_T D V, and the terminal weight D'(P/delta) D.
    M = ca.SX.sym("M", NU, NU) if data.terminal_map is not None else None
    TV = ca.mtimes(T, V if M is None else _terminal_map(M, V))
    # With the lag the QP reads H_w only (condense_in_basis): advance and terminal then form
    # no H block and take no LB, and there is no Lambda recursion.
    with_H = M is None
    H_in, H_in_names, H_out, H_out_names = (([LB], ["LB"], H_rows, [f"H_block_{a}" for a in
                                               range(NU)]) if with_H else ([], [], [], []))
    terminal_in, terminal_names = ([V, *H_in, Omega_arg], ["V", *H_in_names, "Omega"])
    terminal_rows = stage_rows
    if M is not None:
        terminal_in, terminal_names = terminal_in + [M], terminal_names + ["M"]
    if data.stop_lag is not None:
        # The roll and pitch rows of stage N: their stopping points through the lag
        # (subproblem.stop_row), with the lead T + |v_bar| / A of each an input.
        lead = ca.SX.sym("lead", 2)
        terminal_in, terminal_names = terminal_in + [lead], terminal_names + ["lead"]
        terminal_rows = [(V[i, :] + lead[i] * V[3 + i, :]) / data.angle_max for i in range(2)]
        terminal_rows += stage_rows[2:]
    row_names = [f"rows_{a}" for a in range(4)]
    kernels = {
        "cost_to_go": ca.Function("cost_to_go", [Lambda_arg, A_arg],
                                  [_lower_mirrored(Q + ca.mtimes(A.T, ca.mtimes(Lambda, A)))],
                                  ["Lambda_next", "A"], ["Lambda"]),
        "input_gain": ca.Function("input_gain", [Lambda_arg, Bu_arg], [ca.mtimes(Lambda, Bu)],
                                  ["Lambda_next", "Bu"], ["LB"]),
    } if with_H else {
        "terminal_weight": ca.Function(
            "terminal_weight", [M], [_lower_mirrored(_terminal_weight(M, data.P_over_delta))],
            ["M"], ["Lambda"]),
        **_basis_kernels(A_arg, A, Bu_arg, Bu, Lambda_arg, Lambda, Q, TV, V, M, NX)}
    return kernels | {
        "advance": ca.Function("advance", [A_arg, V, *H_in, Omega_arg],
                               [ca.mtimes(A, V), *H_out, *stage_rows],
                               ["A", "V", *H_in_names, "Omega"],
                               ["V_next", *H_out_names, *row_names]),
        "terminal": ca.Function("terminal", terminal_in,
                                [*(TV[a, :] for a in range(NX)), *H_out, *terminal_rows],
                                terminal_names,
                                [*(f"TV_{a}" for a in range(NX)), *H_out_names, *row_names]),
        "affine_step": ca.Function("affine_step", [A_arg, Bu_arg, d, w],
                                   [ca.mtimes(A, d) - ca.mtimes(Bu, w)],
                                   ["A", "Bu", "d", "w"], ["d_next"]),
        "gradient_step": ca.Function("gradient_step", [A_arg, rho_next, t],
                                     [ca.mtimes(Q, t) + ca.mtimes(A.T, rho_next)],
                                     ["A", "rho_next", "t"], ["rho"]),
        "input_gradient": ca.Function("input_gradient", [Bu_arg, rho_next],
                                      [2.0 * ca.mtimes(Bu.T, rho_next)],
                                      ["Bu", "rho_next"], ["g"]),
        "terminal_gradient": (
            ca.Function("terminal_gradient", [e], [ca.mtimes(ca.DM(data.P_over_delta), e)],
                        ["e"], ["rho"]) if M is None else
            ca.Function("terminal_gradient", [e, M],
                        [_terminal_map(M, ca.mtimes(ca.DM(data.P_over_delta),
                                                    _terminal_map(M, e)), transpose=True)],
                        ["e", "M"], ["rho"])),
        "stage_cost": ca.Function("stage_cost", [e, w],
                                  [ca.bilin(Q, e, e) + ca.bilin(ca.DM(data.R), w, w)],
                                  ["e", "u"], ["cost"]),
    }


# The kernels of _basis_kernels, in the generated C with the lag.
BASIS_KERNELS = ("basis_start", "basis_second", "propagate", "stage_gram", "weigh",
                 "terminal_gram", "terminal_factor")


def _basis_kernels(A_arg, A, Bu_arg, Bu, Lambda_arg, Lambda, Q, TV, V, M, NX):
    """With the lag, the products of the Hessian in the basis of the applied torques
    (problem/lag_basis.py; condensing.c condense_in_basis), with V = G^w_{k,m}, the block m
    of d x_k / d w, and t a column of the basis (T_mm or T_{m+1,m}, per axis):
        basis_start(Bu, t)          Bu diag(t)            (G^w_{m+1,m})
        basis_second(A, V, Bu, t)   A V + Bu diag(t)      (G^w_{m+2,m})
        propagate(A, V)             A V                   (the later stages)
        stage_gram(Vi, V)           2 Vi'Q V              (a block of H_w, k < N)
        weigh(Lambda, V)            Lambda V              (Lambda = D'(P/delta) D)
        terminal_gram(Vi, WV)       2 Vi' WV
        terminal_factor(V, M)       S_factor_T D V        (Lq_w, one output per row)"""
    t = ca.SX.sym("t", NU)
    Vi, WV = ca.SX.sym("Vi", NX, NU), ca.SX.sym("WV", NX, NU)
    injected = ca.mtimes(Bu, ca.diag(t))
    return {
        "basis_start": ca.Function("basis_start", [Bu_arg, t], [injected], ["Bu", "t"],
                                   ["V"]),
        "basis_second": ca.Function("basis_second", [A_arg, V, Bu_arg, t],
                                    [ca.mtimes(A, V) + injected], ["A", "V", "Bu", "t"],
                                    ["V_next"]),
        "propagate": ca.Function("propagate", [A_arg, V], [ca.mtimes(A, V)], ["A", "V"],
                                 ["V_next"]),
        "stage_gram": ca.Function("stage_gram", [Vi, V], [2.0 * ca.mtimes(Vi.T, ca.mtimes(Q, V))],
                                  ["Vi", "V"], ["H_block"]),
        "weigh": ca.Function("weigh", [Lambda_arg, V], [ca.mtimes(Lambda, V)],
                             ["Lambda", "V"], ["WV"]),
        "terminal_gram": ca.Function("terminal_gram", [Vi, WV], [2.0 * ca.mtimes(Vi.T, WV)],
                                     ["Vi", "WV"], ["H_block"]),
        "terminal_factor": ca.Function("terminal_factor", [V, M],
                                       [TV[a, :] for a in range(NX)], ["V", "M"],
                                       [f"TV_{a}" for a in range(NX)]),
    }


def _terminal_map(M: ca.SX, V, transpose: bool = False):
    """D V with D = blkdiag(I, M) (D' V with transpose): V's torque rows mixed by M."""
    return ca.vertcat(V[:NX, :], ca.mtimes(M.T if transpose else M, V[NX:, :]))


def _terminal_weight(M: ca.SX, P_over_delta) -> ca.SX:
    """D' (P/delta) D, D = blkdiag(I, M)."""
    D = ca.diagcat(ca.SX.eye(NX), M)
    return ca.mtimes(D.T, ca.mtimes(ca.DM(P_over_delta), D))


def terminal_map_function(inertia) -> ca.Function:
    """eta_d -> M = J W(eta_d)^-1 J^-1 (3 x 3), the torque block of D(eta_d)
    (lag_terminal.terminal_map)."""
    from attitude_nmpc.problem.model import W_inverse
    eta_d = ca.SX.sym("eta_d", 3)
    J = ca.DM(list(inertia))
    M = ca.mtimes(ca.mtimes(ca.diag(J), W_inverse(eta_d)), ca.diag(1.0 / J))
    return ca.Function("terminal_map", [eta_d], [M], ["eta_d"], ["M"])


def terminal_kernels(P, S, lag: bool = False) -> dict[str, ca.Function]:
    """terminal_cost(e) = e'P e and terminal_measure(e) = e'S e, with P and S baked in
    (with the lag, of D e: their second input is M, D = blkdiag(I, M))."""
    if lag:
        n = np.asarray(P).shape[0]
        e, M = ca.SX.sym("e", n), ca.SX.sym("M", NU, NU)
        y = _terminal_map(M, e)
        return {"terminal_cost": ca.Function("terminal_cost", [e, M],
                                             [ca.bilin(ca.DM(P), y, y)], ["e", "M"], ["cost"]),
                "terminal_measure": ca.Function("terminal_measure", [e, M],
                                                [ca.bilin(ca.DM(S), y, y)], ["e", "M"],
                                                ["measure"])}
    e = ca.SX.sym("e", NX)
    return {"terminal_cost": ca.Function("terminal_cost", [e], [ca.bilin(ca.DM(P), e, e)],
                                         ["e"], ["cost"]),
            "terminal_measure": ca.Function("terminal_measure", [e],
                                            [ca.bilin(ca.DM(S), e, e)], ["e"], ["measure"])}
