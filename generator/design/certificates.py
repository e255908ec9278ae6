"""Certificates of the offline design: does the CTC terminal set make the NMPC stabilizing?

Two groups of named checks, each with `holds` and a `margin` (>= 0 holds; each check's
docstring says how its margin is normalized):

- continuous time, as the paper states them: the gains, the invariance matrix inequality
  (docs/method.md §6 item 6), and C1-C4 of Section 3, each both by its analytic bound and
  by sampling the terminal set (30) on the nonlinear model under the continuously updated
  CTC law (7)-(8);
- sampled data, what really runs: the RK4 model with u = u_CTC(x) held for one sample of
  delta, from points of the terminal set. This is where the continuous P of (37) fails the
  decrease condition and the discrete P of design.py holds (docs/method.md §7).

With a [disturbance] table the torque limits of these checks are the torque left for control,
torque_max - disturbance.torque_max (design.py says why), and three checks are added: the
reduced box still leaves a terminal set, and the two certificates of the disturbance
estimator (estimator.py).

The sample: a fixed seed, set points with |phi_d|, |theta_d| < angle_max and any psi_d,
eps = design.eps(eta_d) per (33), half of the points on the boundary of the ellipsoid
(x - x_e)' S (x - x_e) = eps^2 (where invariance and admissibility are tightest), half
uniformly inside it. All points are evaluated at once through CasADi's Function.map.

Equation numbers are the paper's; docs/method.md gives the method, §6 its corrections.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from attitude_nmpc.config import Config
from attitude_nmpc.design.procedure import Design

SAMPLES = 4000
SEED = 2024

# Two analytic checks are equalities by construction: (37) with (38) taken with equality,
# and (20) when eps_max is the binding term of (33). Their residuals are zero up to
# round-off: the relative error of an eigenvalue of a 6x6 matrix with O(1) entries after a
# Bartels-Stewart solve, or of the root of (20), about 1e-15. 1e-12 leaves three decades
# for stiffer tunings and still rejects anything that is a real violation.
ROUNDOFF = 1e-12

# The terminal set at the level set point must have a radius of at least this fraction of the
# angle limit: below it the torque (20) or rate (33) limits leave no usable terminal set, and
# no plan can be certified (the OCP (12c) is then infeasible at every step in practice).
MIN_TERMINAL_FRACTION = 1e-3


@dataclass(frozen=True)
class Certificate:
    """One named check: it holds when margin >= 0 (> 0 where stated)."""

    name: str
    holds: bool
    margin: float
    description: str


@dataclass(frozen=True)
class TerminalSetSample:
    """Points of the terminal sets X_f(x_e) = {(x - x_e)' S (x - x_e) <= eps(eta_d)^2}."""

    eta_d: np.ndarray  # n x 3 set points
    eps: np.ndarray  # n, radius (33) of each set point
    x: np.ndarray  # n x 6 states
    error: np.ndarray  # n x 6, x - x_e
    on_boundary: np.ndarray  # n, bool
    # with the lag: n x 9 x 9, D(eta_d) of each point (Design.terminal_map); None: D = I
    maps: np.ndarray | None = None

    def terminal(self, vectors: np.ndarray) -> np.ndarray:
        """D(eta_d) v for each row v of an n x nx array: the coordinates in which X_f and V
        are the ellipsoid S and the weight P (v itself without the lag)."""
        return vectors if self.maps is None else np.einsum("nij,nj->ni", self.maps, vectors)

    def __len__(self) -> int:
        return len(self.eps)

    @property
    def x_e(self) -> np.ndarray:
        """n x 6 equilibria [eta_d, 0] (10) (n x 9, [eta_d, 0, 0], with the lag)."""
        return np.column_stack([self.eta_d, np.zeros((len(self), self.x.shape[1] - 3))])


@dataclass(frozen=True)
class Certification:
    """All certificates of one configuration."""

    certificates: tuple[Certificate, ...]
    # The sampled decrease condition for both terminal weights ("continuous", "discrete"),
    # whichever is in use, so that a report can show why the discrete one is the default.
    sampled_decrease_by_weight: dict[str, Certificate]
    samples: int
    seed: int

    @property
    def all_hold(self) -> bool:
        return all(c.holds for c in self.certificates)

    def __getitem__(self, name: str) -> Certificate:
        for c in self.certificates:
            if c.name == name:
                return c
        raise KeyError(name)


def _certificate(name, margin, description, *, strict=False):
    margin = float(margin)
    holds = math.isfinite(margin) and (margin > 0 if strict else margin >= 0)
    return Certificate(name, holds, margin, description)


def _quadratic(vectors, matrix):
    """v' A v for each row v."""
    return np.einsum("ij,jk,ik->i", vectors, matrix, vectors)


def _largest_eigenvalue(matrix) -> float:
    return float(np.max(np.linalg.eigvalsh(0.5 * (matrix + matrix.T))))


def _definiteness(P) -> float:
    """lambda_min(P) / lambda_max(P): positive when V = e' P e is a Lyapunov candidate."""
    eigenvalues = np.linalg.eigvalsh(0.5 * (P + P.T))
    return float(eigenvalues[0] / eigenvalues[-1])


def _decrease_margin(P, lhs, error) -> float:
    """-max(lhs / ||e||^2) over the sample, or, when V = e' P e is not positive definite
    (an unstable loop still solves a Lyapunov equation), the negative lambda_min / lambda_max
    of P: a decrease of an indefinite V certifies nothing."""
    definiteness = _definiteness(P)
    if definiteness <= 0:
        return definiteness
    return float(-np.max(lhs / np.sum(error**2, axis=1)))


def _largest_terminal_radius(d: Design) -> float:
    """The eps (33) of the hover set point, the largest any admissible set point gets."""
    return d.eps((0.0, 0.0, 0.0))


# ---------------------------------------------------------------------------------------
# Continuous time, analytic
# ---------------------------------------------------------------------------------------

def gains_negative(d: Design) -> Certificate:
    """(8), (31): every CTC gain < 0. Margin: -(largest gain), in the gains' own units
    (1/s^2 for K_angle, 1/s for K_rate)."""
    gains = np.concatenate([np.diag(d.K[:, :3]), np.diag(d.K[:, 3:])])
    return _certificate("gains_negative", -np.max(gains),
                        "all CTC gains K_angle, K_rate < 0 (8)", strict=True)


def eps_max_positive(d: Design) -> Certificate:
    """eps_max of (20) and the rate term of (33) are positive and finite.

    Margin: min(eps_max, rate term) / angle_max, the torque and rate terms of (33) relative
    to the angle room of the hover set point. Above 1, the angle term binds at every set
    point (docs/method.md §6 item 9); below 1, the torque or rate limits shrink the terminal
    set; near 0 the limits are impossible for this vehicle and the terminal set is a point.
    """
    margin = min(d.eps_max, d.eps_rate_bound) / d.angle_max
    return _certificate("eps_max_positive", margin,
                        "eps_max (20) and omega_max/sqrt(1+sin^2 phi_max) (33) are > 0",
                        strict=True)


def invariance_lmi(d: Design) -> Certificate:
    """C3 (docs/method.md §6 item 6): A_K' S + S A_K <= 0 makes the ellipsoid (30) invariant
    under the CTC loop e_dot = A_K e. Margin: -(largest eigenvalue), i.e. the slowest decay rate of
    e' S e per unit ||e||^2 (1/s)."""
    lmi = d.A_K.T @ d.S + d.S @ d.A_K
    return _certificate("C3_invariance_lmi", -_largest_eigenvalue(lmi),
                        "C3: A_K' S + S A_K <= 0, X_f invariant under u_CTC "
                        "(docs/method.md §6 item 6)")


def c1_bound(d: Design, rate_max: float) -> Certificate:
    """C1 (14) by the argument of (33)-(36) and (A.5)-(A.6), with the exact extent of the
    ellipsoid (30): on it, |e_i| <= eps sqrt((S^-1)_ii) and ||eta_dot|| <= eps s_rate with
    s_rate^2 the largest eigenvalue of the rate block of S^-1 (both <= eps, as S >= I).

    Margin: the smaller of
    - the fraction of the angle room phi_max - max(|phi_d|, |theta_d|) left unused by the
      farthest point of X_f, at the worst admissible set point (where eps = the room);
    - 1 - |omega_x|max / omega_max, with (A.5) |omega_x| <= sqrt(1 + sin^2 phi_max) ||eta_dot||
      (which also bounds |omega_y|, (A.6)), at the largest eps of any set point.
    """
    S_inv = np.linalg.inv(d.S)
    angle_extent = math.sqrt(max(S_inv[0, 0], S_inv[1, 1]))
    # eps <= room for every set point, with equality as the set point nears the limit.
    angle_margin = 1.0 - angle_extent
    rate_extent = math.sqrt(_largest_eigenvalue(S_inv[3:6, 3:6]))
    rate_gain = math.sqrt(1.0 + math.sin(d.angle_max) ** 2)
    rate_margin = 1.0 - rate_gain * _largest_terminal_radius(d) * rate_extent / rate_max
    return _certificate("C1_bound", min(angle_margin, rate_margin),
                        "C1: X_f within the angle and rate limits (4) for every set point, "
                        "eps per (33), analytic bound")


def c2_bound(d: Design, torque_max) -> Certificate:
    """C2 (15) by Proposition 2: on X_f, |u_CTC,i| <= (C_i + M_i eps) eps (21)-(22), with
    torque_max the box of Procedure 1 (the torque left for control).

    Margin: min_i 1 - (C_i eps + M_i eps^2) / u_max,i at the largest eps of any set point.
    It is zero when eps_max binds (20); a round-off residual (|margin| <= ROUNDOFF) is
    reported as that zero.
    """
    eps = _largest_terminal_radius(d)
    usage = (d.C * eps + d.M * eps**2) / np.asarray(torque_max, dtype=float)
    margin = 1.0 - np.max(usage)
    return _certificate("C2_bound", 0.0 if abs(margin) <= ROUNDOFF else margin,
                        "C2: u_CTC within the torque limits (5) on X_f, bound (20)-(22)")


def c4_lyapunov(d: Design) -> Certificate:
    """C4 (16) with the continuous P by (39)-(41): the left-hand side of (16) is at most
    e'(A_K'P + P A_K + Q + max eig(R) L S) e, which (37) and (38) make zero, and V = e'P e
    must be positive definite (an unstable A_K still solves (37), with an indefinite P).

    Margin: when that matrix is zero up to round-off (its largest eigenvalue within
    ROUNDOFF of zero, relative to Q + R*), lambda_min(P) / lambda_max(P), how positive
    definite V is; otherwise minus the relative largest eigenvalue, the violation.
    """
    P = d.P_continuous
    R_bound = float(np.max(np.linalg.eigvalsh(d.R))) * d.L * d.S  # (38) with equality
    residual = (_largest_eigenvalue(d.A_K.T @ P + P @ d.A_K + d.Q + R_bound)
                / _largest_eigenvalue(d.Q + d.R_star))
    margin = _definiteness(P) if residual <= ROUNDOFF else -residual
    return _certificate("C4_lyapunov", margin,
                        "C4: (16) with the continuous P, Lyapunov identity (37)-(41)")


def lag_invariance_lmi(d: Design) -> Certificate:
    """C3 with the lag (lag_terminal.py): A_c' S + S A_c <= 0 for the closed loop of the
    backstepping law linearized at the level set point. Margin: -(largest eigenvalue of
    S^-1/2 (A_c' S + S A_c) S^-1/2), the slowest decay rate of (x - x_e)' S (x - x_e)
    relative to itself (1/s), in which the huge torque scale of S does not hide a zero."""
    root = np.linalg.cholesky(np.linalg.inv(d.S))
    lmi = root.T @ (d.A_K.T @ d.S + d.S @ d.A_K) @ root
    return _certificate("C3_invariance_lmi", -_largest_eigenvalue(lmi),
                        "C3: A_c' S + S A_c <= 0, X_f invariant under the backstepping law "
                        "(linearization, docs/method.md §12.2)", strict=True)


def lag_c2_bound(d: Design, torque_max) -> Certificate:
    """C2 with the lag, on the linearization: the law's command K_u (x - x_e) and the applied
    torque tau within the torque box on X_f at the largest eps of any set point. Margin:
    min_i 1 - eps sqrt(max(K_u,i S^-1 K_u,i', (S^-1)_tau_i)) / u_max,i (by construction at
    least 1 - LAG_TORQUE_SHARE; the nonlinear command: C2_sampled)."""
    S_inv = np.linalg.inv(d.S)
    K_u = d.lag.K_u
    command = np.sqrt(np.einsum("ij,jk,ik->i", K_u, S_inv, K_u))
    applied = np.sqrt(np.diag(S_inv)[6:])
    usage = _largest_terminal_radius(d) * np.maximum(command, applied) / np.asarray(
        torque_max, dtype=float)
    return _certificate("C2_bound", 1.0 - np.max(usage),
                        "C2: the backstepping law's command and the applied torque within "
                        "the torque limits on X_f (linearization)")


def lag_c4_lyapunov(d: Design) -> Certificate:
    """C4 with the lag, on the linearization: A_c' P + P A_c + Q + R* = -LAG_COST_INFLATION
    (Q + R*) <= 0 with the continuous P of lag_terminal.py, P > 0. Margin: lambda_min(P) /
    lambda_max(P) when the residual is within ROUNDOFF of (or below) zero, else minus the
    relative residual."""
    P = d.P_continuous
    weight = d.Q + d.R_star
    residual = (_largest_eigenvalue(d.A_K.T @ P + P @ d.A_K + weight)
                / _largest_eigenvalue(weight))
    margin = _definiteness(P) if residual <= ROUNDOFF else -residual
    return _certificate("C4_lyapunov", margin,
                        "C4: (16) with the continuous P on the linearized lag loop "
                        "(docs/method.md §12.2)")


def reduced_terminal_set(d: Design) -> Certificate:
    """With a [disturbance] table: the torque left for control still leaves a terminal set,
    a radius (33) at the level set point of at least MIN_TERMINAL_FRACTION of the angle
    limit (the check `generate` makes of every design). Margin: that radius / angle_max -
    MIN_TERMINAL_FRACTION."""
    margin = _largest_terminal_radius(d) / d.angle_max - MIN_TERMINAL_FRACTION
    return _certificate("reduced_terminal_set", margin,
                        "torque_max - disturbance.torque_max leaves a terminal set (33) of "
                        f"at least {MIN_TERMINAL_FRACTION:g} angle_max")


def estimator_spectral_radius(estimator) -> Certificate:
    """The estimation error of d_hat is stable on the linearization of the augmented model:
    spectral radius of I - K_o G < 1 over the envelope grid (estimator.py). Margin:
    1 - the largest spectral radius."""
    return _certificate("estimator_spectral_radius", 1.0 - estimator.spectral_radius.value,
                        "disturbance estimator: spectral radius of the error dynamics < 1 "
                        "at every grid point of the envelope", strict=True)


def estimator_contraction(estimator) -> Certificate:
    """The estimation error contracts in the 2-norm at every grid point of the envelope,
    which covers the nonlinear error and the clamp (estimator.py). Margin: 1 - the largest
    ||I - K_o G||_2."""
    return _certificate("estimator_contraction", 1.0 - estimator.contraction.value,
                        "disturbance estimator: ||I - K_o G||_2 < 1 at every grid point of "
                        "the envelope (nonlinear error, clamped)", strict=True)


# ---------------------------------------------------------------------------------------
# The sample of the terminal set, and the model evaluated on it
# ---------------------------------------------------------------------------------------

def sample_terminal_set(d: Design, count: int = SAMPLES, seed: int = SEED) -> TerminalSetSample:
    """Points of the terminal sets of random admissible set points, half on the boundary."""
    rng = np.random.default_rng(seed)
    a = d.angle_max
    eta_d = np.column_stack([rng.uniform(-a, a, (count, 2)),
                             rng.uniform(-math.pi, math.pi, count)])
    eps = np.array([d.eps(e) for e in eta_d])
    # Uniform directions z on the unit sphere; e = F^-T z with S = F F' has e' S e = 1.
    n = d.S.shape[0]  # 6, or 9 with the lag
    z = rng.standard_normal((count, n))
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    on_boundary = np.arange(count) < count // 2
    radius = np.where(on_boundary, 1.0, rng.uniform(0.0, 1.0, count) ** (1.0 / n))
    chol = np.linalg.cholesky(d.S)
    error = np.linalg.solve(chol.T, z.T).T * (eps * radius)[:, None]
    x_e = np.column_stack([eta_d, np.zeros((count, n - 3))])
    if d.lag is None:
        return TerminalSetSample(eta_d, eps, x_e + error, error, on_boundary)
    # With the lag the ellipsoid is in y = D (x - x_e): x - x_e = D^-1 y.
    maps = np.array([d.terminal_map(e) for e in eta_d])
    error = np.linalg.solve(maps, error[:, :, None])[:, :, 0]
    return TerminalSetSample(eta_d, eps, x_e + error, error, on_boundary, maps)


@dataclass(frozen=True)
class _Evaluation:
    u: np.ndarray  # n x 3, u_CTC(x)
    x_dot: np.ndarray  # n x 6, f(x, u_CTC(x)) (9)
    x_next: np.ndarray  # n x 6, RK4 over one sample with u held
    omega: np.ndarray  # n x 3, body rates W(eta) eta_dot


def _evaluate(model, sample: TerminalSetSample) -> _Evaluation:
    n = len(sample)
    x, eta_d = sample.x.T, sample.eta_d.T
    u = model.ctc.map(n)(x, eta_d)
    return _Evaluation(
        u=np.array(u).T,
        x_dot=np.array(model.dynamics.map(n)(x, u)).T,
        x_next=np.array(model.rk4.map(n)(x, u)).T,
        omega=np.array(model.body_rates.map(n)(x)).T,
    )


# ---------------------------------------------------------------------------------------
# Continuous time, sampled
# ---------------------------------------------------------------------------------------

def c1_sampled(sample: TerminalSetSample, ev: _Evaluation, angle_max: float,
               rate_max: float) -> Certificate:
    """C1 on the sample, omega = W(eta) eta_dot. Margin: the smaller of the fraction of the
    angle room phi_max - max(|phi_d|, |theta_d|) left by max(|phi|, |theta|), and
    1 - max(|omega_x|, |omega_y|) / omega_max, worst point."""
    room = angle_max - np.max(np.abs(sample.eta_d[:, :2]), axis=1)
    angle = np.max(np.abs(sample.x[:, :2]), axis=1)
    rates = np.max(np.abs(ev.omega[:, :2]), axis=1)
    margin = min(np.min((angle_max - angle) / room), 1.0 - np.max(rates) / rate_max)
    return _certificate("C1_sampled", margin,
                        "C1: sampled X_f points within the angle and rate limits (4)")


def c2_sampled(ev: _Evaluation, torque_max) -> Certificate:
    """C2 on the sample; u_CTC(x) is also the torque the sampled controller holds (less
    d_hat with a disturbance), so this is its input admissibility in the box of Procedure 1.
    Margin: 1 - max_i |u_i| / u_max,i, worst point."""
    usage = np.abs(ev.u) / np.asarray(torque_max, dtype=float)
    return _certificate("C2_sampled", 1.0 - np.max(usage),
                        "C2: u_CTC(x) within the torque limits (5) at sampled X_f points")


def applied_torque_sampled(sample: TerminalSetSample, torque_max) -> Certificate:
    """With the lag: the applied torque tau (the state's last three) within the torque limits
    at the sampled X_f points. Margin: 1 - max_i |tau_i| / u_max,i, worst point."""
    usage = np.abs(sample.x[:, 6:]) / np.asarray(torque_max, dtype=float)
    return _certificate("C2_applied_sampled", 1.0 - np.max(usage),
                        "C2: the applied torque tau within the torque limits at sampled X_f "
                        "points")


def c3_sampled(d: Design, sample: TerminalSetSample, ev: _Evaluation) -> Certificate:
    """C3 on the nonlinear model (9) under u_CTC: d/dt (e' S e) = 2 e' S f(x, u) <= 0.
    Margin: -max of it / ||e||^2 (1/s), worst point."""
    rate = 2.0 * np.einsum("ij,jk,ik->i", sample.terminal(sample.error), d.S,
                           sample.terminal(ev.x_dot))
    margin = -np.max(rate / np.sum(sample.error**2, axis=1))
    return _certificate("C3_sampled", margin,
                        "C3: d/dt (x-x_e)'S(x-x_e) <= 0 at sampled X_f points, model (9)")


def c4_sampled(d: Design, sample: TerminalSetSample, ev: _Evaluation) -> Certificate:
    """C4 (16) on the nonlinear model (9) under u_CTC, with the continuous P:
    d/dt ||e||_P^2 + ||e||_Q^2 + ||u||_R^2 <= 0. Margin: -max of it / ||e||^2 (1/s), worst
    point; negative lambda_min(P) / lambda_max(P) if P is not positive definite."""
    e = sample.error
    lhs = (2.0 * np.einsum("ij,jk,ik->i", sample.terminal(e), d.P_continuous,
                           sample.terminal(ev.x_dot))
           + _quadratic(e, d.Q) + _quadratic(ev.u, d.R))
    return _certificate("C4_sampled", _decrease_margin(d.P_continuous, lhs, e),
                        "C4: (16) with the continuous P at sampled X_f points, model (9)")


# ---------------------------------------------------------------------------------------
# Sampled data: RK4, u held for one sample
# ---------------------------------------------------------------------------------------

def sampled_invariance(d: Design, sample: TerminalSetSample, ev: _Evaluation) -> Certificate:
    """One held sample keeps x+ in X_f. Margin: 1 - max (x+ - x_e)' S (x+ - x_e) / eps^2."""
    e_next = sample.terminal(ev.x_next - sample.x_e)
    ratio = _quadratic(e_next, d.S) / sample.eps**2
    return _certificate("sampled_invariance", 1.0 - np.max(ratio),
                        "x+ = RK4(x, u_CTC(x)) stays in X_f over one held sample")


def sampled_decrease(d: Design, sample: TerminalSetSample, ev: _Evaluation,
                     weight: str) -> Certificate:
    """V(x+) - V(x) + delta l(x, u) <= 0 with V = ||x - x_e||_P^2 (P of the terminal weight
    "continuous" (37) or "discrete" (docs/method.md §7), times terminal_weight_scale) and
    l = ||x - x_e||_Q^2 + ||u||_R^2, u = u_CTC(x) held. Margin: -max of it / ||x - x_e||^2,
    worst point; negative lambda_min(P) / lambda_max(P) if P is not positive definite."""
    P = d.terminal_weight_scale * d.unscaled_P(weight)
    e = sample.error
    e_next = sample.terminal(ev.x_next - sample.x_e)
    stage = _quadratic(e, d.Q) + _quadratic(ev.u, d.R)
    lhs = _quadratic(e_next, P) - _quadratic(sample.terminal(e), P) + d.sample_time * stage
    return _certificate("sampled_decrease", _decrease_margin(P, lhs, e),
                        "V(x+) - V(x) + delta l(x,u) <= 0 over one held sample, "
                        f"{weight} P" + (f" x {d.terminal_weight_scale:g}"
                                         if d.terminal_weight_scale != 1 else ""))


# ---------------------------------------------------------------------------------------

def certify(config: Config, d: Design, model, samples: int = SAMPLES,
            seed: int = SEED) -> Certification:
    """Every certificate of a configuration (continuous time and sampled data). `model` is
    the CasADi model that the sampled checks run (problem.model.build_model(config, d)): the
    design stage certifies the dynamics it is given and does not build them."""
    m = model
    cons = config.constraints
    sample = sample_terminal_set(d, samples, seed)
    ev = _evaluate(m, sample)

    by_weight = {w: sampled_decrease(d, sample, ev, w) for w in ("continuous", "discrete")}
    # With the lag in the state, the analytic C2, C3 and C4 are those of the linearization at
    # the level set point (C1's extents are exact: the rigid-body block of S^-1 is that of
    # (30)), and the applied torque is sampled too; the sampled ones use the nonlinear model
    # with the exact lag.
    lag = d.lag is not None
    certificates = (
        gains_negative(d),
        eps_max_positive(d),
        c1_bound(d, cons.rate_max),
        c1_sampled(sample, ev, cons.angle_max, cons.rate_max),
        (lag_c2_bound if lag else c2_bound)(d, d.control_torque_max),
        c2_sampled(ev, d.control_torque_max),
        *((applied_torque_sampled(sample, d.control_torque_max),) if lag else ()),
        (lag_invariance_lmi if lag else invariance_lmi)(d),
        c3_sampled(d, sample, ev),
        (lag_c4_lyapunov if lag else c4_lyapunov)(d),
        c4_sampled(d, sample, ev),
        sampled_invariance(d, sample, ev),
        by_weight[d.terminal_weight],
    )
    if d.estimator is not None:
        certificates += (reduced_terminal_set(d), estimator_spectral_radius(d.estimator),
                         estimator_contraction(d.estimator))
    return Certification(certificates, by_weight, samples, seed)
