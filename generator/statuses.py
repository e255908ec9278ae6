"""Controller status codes, shared by the Python controllers and the generated C.

0: the applied plan is certified (its nonlinear rollout satisfies (12b)-(12c));
> 0: a documented fallback was applied; < 0: bad input (C API only).

The fallback ladder of the RTI controllers (docs/method.md §9), the codes in its order: a
certified plan (0); else the previous certified plan, shifted, while the set point is
unchanged (1); else the subproblem's plan, uncertified: the least-violation plan of the
exact-penalty subproblem when the OCP is infeasible (2); else, when no subproblem could be
solved, the fallback law (3): in the RTI controllers the CTC law that keeps the angle and
rate limits (reference/fallback_law.py), in the Ipopt backend the saturated CTC law.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Status:
    code: int
    c_name: str  # suffix of the C enum constant <NAME>_STATUS_<c_name>
    message: str


STATUSES = (
    Status(0, "CERTIFIED", "certified plan applied"),
    Status(1, "FALLBACK_SHIFTED", "fallback: previous certified plan, shifted, applied"),
    Status(2, "FALLBACK_UNCERTIFIED",
           "fallback: uncertified plan applied (failed check, infeasible OCP or budget exit)"),
    Status(3, "FALLBACK_LAW", "fallback: fallback law applied (no usable plan)"),
)

# Former C names, kept as aliases of the new ones until the release named here.
DEPRECATED_C_NAMES = (("FALLBACK_CTC", "FALLBACK_LAW", "0.4.0"),)

# Bad input, returned by the generated C API only (the controller state is left unchanged).
INPUT_ERRORS = (
    Status(-1, "NULL_POINTER", "bad input: a NULL pointer argument"),
    Status(-2, "NON_FINITE_STATE", "bad input: the state x is not finite"),
    Status(-3, "NON_FINITE_SETPOINT", "bad input: the set point eta_d is not finite"),
    Status(-4, "NOT_INITIALIZED", "bad input: the workspace was not set up by init"),
    Status(-5, "SETPOINT_OUT_OF_RANGE",
           "bad input: |phi_d| or |theta_d| is not below the angle limit"),
    Status(-6, "ABSURD_RATE", "bad input: an Euler rate is beyond the plausible bound"),
)

# Euler rates |x[3..5]| above this many times rate_max are refused as absurd (a broken gyro
# or estimator): a MEMS gyro's full range, 2000 deg/s = 35 rad/s, is 17 rate_max for the
# paper's vehicle, and the Euler rates of a plausible state stay well below 50 rate_max.
ABSURD_RATE_FACTOR = 50.0

CERTIFIED = 0
FALLBACK_SHIFTED = 1
FALLBACK_UNCERTIFIED = 2
FALLBACK_LAW = 3
FALLBACK_CTC = FALLBACK_LAW  # deprecated (DEPRECATED_C_NAMES): removed in 0.4.0

_BY_CODE = {s.code: s for s in STATUSES + INPUT_ERRORS}


def status_message(code: int) -> str:
    status = _BY_CODE.get(int(code))
    return status.message if status else f"unknown status {code}"
