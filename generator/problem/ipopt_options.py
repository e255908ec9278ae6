"""How Ipopt solves the OCP (11)-(12): its options and the return statuses that count as
solved. Shared by python-ipopt and the generated Ipopt backend, so that both solve the same
problem the same way."""
from __future__ import annotations

from attitude_nmpc.config import Config

CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
NOT_SOLVED = "Not_Solved"  # details["ipopt_status"] when eps <= 0: no terminal set, no solve

# Ipopt's warm start: the given multipliers are used, mu starts small, and the initial point
# is pushed only slightly away from the bounds it touches. Used on every solve (with zero
# multipliers when there is no previous solution): measured on the `steps` scenario, a
# separate cold-start option set certifies the same steps and saves no time.
WARM_START_OPTIONS = {
    "warm_start_init_point": "yes",
    "mu_init": 1e-6,
    "warm_start_bound_push": 1e-6,
    "warm_start_mult_bound_push": 1e-6,
}
# The KKT systems (86 rows, scaled variables) are small and well conditioned: MUMPS's own
# scaling and Ipopt's minimum of one iterative refinement cost more than they give. Measured
# with the generated C on 150 steps of `paper` (user CPU per step): 2.60 ms with Ipopt's
# defaults, 2.20 ms without the refinement, 2.53 ms without MUMPS's scaling, 1.67 ms with
# both and mu_init 1e-6 (instead of 1e-4); the same closed loop and the same certified steps
# on `paper` (1500/1500) and `steps` (700/1500).
LINEAR_SOLVER_OPTIONS = {
    "min_refinement_steps": 0,
    "mumps_permuting_scaling": 0,
    "mumps_scaling": 0,
}


def ipopt_options(config: Config) -> dict:
    """The Ipopt options of the controller (shared by the generated Ipopt backend)."""
    return {
        "tol": config.ipopt.tol,
        "max_iter": config.ipopt.max_iter,
        "print_level": config.ipopt.print_level,
        "sb": "yes",
        # An "ipopt.opt" file in the working directory would otherwise change the options.
        "option_file_name": "",
        **WARM_START_OPTIONS,
        **LINEAR_SOLVER_OPTIONS,
    }
