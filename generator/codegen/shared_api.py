"""The declarations that both backends' <name>.h share: the status enum, <name>_step,
<name>_status_message and <name>_eta_dot_from_body_rates (the C API of the design notes),
described once for the header and for cffi's cdef (c_declarations.py)."""
from __future__ import annotations

from attitude_nmpc import statuses
from attitude_nmpc.codegen.c_declarations import Dim, Enum, EnumMember, Function, Parameter
from attitude_nmpc.problem.model import NU, NX

def status_enum(name: str, NAME: str, codes=()) -> Enum:
    """The return codes: the ladder's, the bad-input ones, then the backend's own."""
    members = tuple(EnumMember(f"{NAME}_STATUS_{s.c_name}", s.code, s.message)
                    for s in statuses.STATUSES + statuses.INPUT_ERRORS + tuple(codes))
    codes_by_name = {s.c_name: s.code for s in statuses.STATUSES}
    aliases = tuple(EnumMember(f"{NAME}_STATUS_{old}", codes_by_name[new],
                               f"deprecated: {NAME}_STATUS_{new}, removed in {removed}")
                    for old, new, removed in statuses.DEPRECATED_C_NAMES)
    return Enum(f"{name}_status", f"Return values of the functions below (see "
                f"{name}_status_message).", members, aliases)


def sample_function(function: str, name: str, NAME: str, real: str, doc: str) -> Function:
    """A function of (ws, x, eta_d, u, info), as <name>_step (and RTI's <name>_feedback)."""
    const = f"const {real}"
    return Function("int", f"{name}_{function}", (
        Parameter(f"{name}_workspace *", "ws"),
        Parameter(const, "x", (Dim(f"{NAME}_NX", NX),)),
        Parameter(const, "eta_d", (Dim("3", 3),)),
        Parameter(real, "u", (Dim(f"{NAME}_NU", NU),)),
        Parameter(f"{name}_info *", "info")), doc)


def utility_functions(name: str, real: str) -> tuple[Function, Function]:
    """<name>_status_message and <name>_eta_dot_from_body_rates."""
    three, const = (Dim("3", 3),), f"const {real}"
    return (
        Function("const char *", f"{name}_status_message", (Parameter("int", "status"),),
                 "A static string describing a status code."),
        Function("void", f"{name}_eta_dot_from_body_rates",
                 (Parameter(const, "eta", three), Parameter(const, "omega", three),
                  Parameter(real, "eta_dot", three)),
                 "eta_dot = W(eta)^-1 omega, (1) and (3): the controller's state from the\n"
                 "gyro's body rates omega (rad/s) and the Euler angles eta (rad)."),
    )
