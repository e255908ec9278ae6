"""The code-generation backends behind `--backend`: one protocol that every command uses.

A backend is a set of lazy "module:function" entries (imported only when used, so that a
missing optional part, Ipopt say, is one clear error and not an import failure):

    generate(config, out_dir, name, precision) -> list[Path]   write the C controller
    cdef(config, name, precision) -> str                       its cffi declarations
    controller(config, precision=..., build_root=...)          the built C as a Controller
    verify(config, precision, steps) -> list[report]           report.passed, .summary()
    bench(config, horizons, steps, ipopt_steps) -> results     timing, printed by
    bench_report(results) -> str

Every function raises GenerateError (codegen/rti.py) for input the backend cannot take (a
precision it does not generate, say) and entry_points.Unavailable when something it needs
is not installed; a build or a closed loop that fails raises its own error (BuildError,
ClosedLoopError, InputRefused).
"""
from __future__ import annotations

from dataclasses import dataclass

from attitude_nmpc import entry_points

ROLES = ("generate", "cdef", "controller", "verify", "bench", "bench_report")


@dataclass(frozen=True)
class Backend:
    name: str
    summary: str  # one line, for --help
    precisions: tuple[str, ...]
    entries: tuple[tuple[str, str], ...]  # (role, "module:function") for every role

    def function(self, role: str):
        """The function of a role; entry_points.Unavailable names what is missing."""
        return entry_points.load(dict(self.entries)[role], f"the {self.name!r} backend")


def _backend(name: str, summary: str, precisions: tuple[str, ...]) -> Backend:
    """A backend whose modules follow the naming of the package: codegen/<name>.py,
    controllers/c_<name>.py, verify/lockstep_<name>.py and verify/bench_<name>.py."""
    package = "attitude_nmpc"
    entries = {
        "generate": f"{package}.codegen.{name}:generate",
        "cdef": f"{package}.codegen.{name}:cdef",
        "controller": f"{package}.controllers.c_{name}:make",
        "verify": f"{package}.verify.lockstep_{name}:verify",
        "bench": f"{package}.verify.bench_{name}:bench",
        "bench_report": f"{package}.verify.bench_{name}:report",
    }
    return Backend(name, summary, precisions, tuple((r, entries[r]) for r in ROLES))


BACKENDS = {
    "rti": _backend("rti", "SQP real-time iteration with our dense QP (the default)",
                    ("double", "float")),
    "ipopt": _backend("ipopt", "the full NLP solved by Ipopt every step (needs libipopt on "
                               "the target)", ("double",)),
}
DEFAULT = "rti"


def backend_help() -> str:
    return "; ".join(f"{b.name}: {b.summary}" for b in BACKENDS.values())
