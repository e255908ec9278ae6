"""What a user program sees of a generated controller: the macros that including <name>.h
(which includes <name>_config.h) defines, found by the preprocessor (`cc -dM -E`), and the
allow-lists of the two backends. Every other macro of a controller is its own and belongs in
<name>_internal.h, which only the controller's C includes."""
from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

from attitude_nmpc.build import cbuild

# The suffixes of the <NAME>_ macros a user may see: the include guards, the real type's
# precision, the dimensions of the API, the workspace's size, and the limits and figures a
# firmware reads (examples/crazyflie_app/src/vehicle_checks.h and controller_nmpc.c, the
# test harnesses). The status codes are enumerators of <name>.h, not macros.
RTI_PUBLIC = frozenset({
    "H", "CONFIG_H", "SINGLE_PRECISION", "NX", "NU", "N", "WORKSPACE_BYTES",
    "INPUT_DELAY_STEPS", "SAMPLE_TIME", "U_MAX", "U_MAX_X", "U_MAX_Y", "U_MAX_Z", "INERTIA",
    "INERTIA_X", "INERTIA_Y", "INERTIA_Z", "ANGLE_MAX", "RATE_MAX", "RATE_INPUT_MAX"})
# ... with a [disturbance] table: the bound of the estimate that info.disturbance reports
# (examples/crazyflie_app/src/Kbuild looks for it).
RTI_DISTURBANCE_PUBLIC = RTI_PUBLIC | {"DISTURBANCE_MAX"}
# ... with an [actuator] table: the lag's factor per sample, with which a firmware carries
# info.applied_torque across its own delay (examples/crazyflie_app/src/Kbuild looks for it).
RTI_LAG_PUBLIC = RTI_PUBLIC | {"LAG_FACTOR"}
# The Ipopt backend: its workspace is counted in doubles, and info.max_margin and
# info.ipopt_status are read against CERTIFY_TOL and IPOPT_NOT_SOLVED.
IPOPT_PUBLIC = frozenset({
    "H", "CONFIG_H", "NX", "NU", "N", "WORKSPACE_DOUBLES", "SAMPLE_TIME", "INPUT_DELAY_STEPS",
    "U_MAX", "ANGLE_MAX", "RATE_INPUT_MAX", "CERTIFY_TOL", "IPOPT_NOT_SOLVED"})


def _defined_macros(source: str, include_dir: Path) -> set[str]:
    with tempfile.TemporaryDirectory(prefix="public_headers_") as work:
        path = Path(work) / "probe.c"
        path.write_text(source)
        done = subprocess.run([*cbuild.compiler(), "-std=c99", "-dM", "-E",
                               f"-I{include_dir}", str(path)],
                              capture_output=True, text=True, check=True)
    return {line.split()[1].split("(")[0] for line in done.stdout.splitlines()
            if line.startswith("#define ")}


def macros_seen_by_a_user(include_dir: Path, name: str) -> set[str]:
    """The macros that `#include "<name>.h"` adds to a C99 program's, whatever their names
    (an unprefixed one would show up too)."""
    user = _defined_macros(f'#include "{name}.h"\n', include_dir)
    return user - _defined_macros("\n", include_dir)


def leaks(include_dir: Path, name: str, allowed: frozenset[str]) -> dict:
    """The macros a user sees beyond `allowed` (suffixes of <NAME>_), and the allowed ones
    that are missing."""
    prefix = name.upper() + "_"
    seen = macros_seen_by_a_user(include_dir, name)
    expected = {prefix + suffix for suffix in allowed}
    return {"internal macros in the public headers": sorted(seen - expected),
            "public macros missing": sorted(expected - seen)}
