"""Where Ipopt's C interface is, for building a generated Ipopt controller on this machine.

`system_ipopt()` is the installation the generated CMakeLists.txt would find: pkg-config's
"ipopt" module (Debian's coinor-libipopt-dev, Ipopt 3.11), else the usual Debian paths.
`casadi_ipopt()` is the Ipopt 3.14 that the casadi Python package bundles (headers and
libipopt.so): the tests build against it too, because 3.14 changed the C interface's types.

Only libipopt is linked: the shared library records its own dependencies (MUMPS, BLAS,
LAPACK), while Debian's ipopt.pc also lists -llapack and -lblas, which link only when the
-dev packages of those libraries are installed (coinor-libipopt-dev does not pull them in).
"""
from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from attitude_nmpc import entry_points

DEBIAN_INCLUDE_DIR = Path("/usr/include/coin")


class IpoptNotFound(entry_points.Unavailable):
    """No usable Ipopt C interface (header and library)."""


@dataclass(frozen=True)
class IpoptInstallation:
    include_dir: Path  # holds IpStdCInterface.h and IpoptConfig.h
    library_dir: Path | None  # holds libipopt.so; None: the linker's default path
    version: str  # IPOPT_VERSION of IpoptConfig.h

    @property
    def flags(self) -> tuple[str, ...]:
        """Compiler and linker flags (before the sources) to build against it."""
        flags = [f"-I{self.include_dir}"]
        if self.library_dir is not None:
            flags += [f"-L{self.library_dir}", f"-Wl,-rpath,{self.library_dir}"]
        return tuple(flags)

    @property
    def major_minor(self) -> tuple[int, int]:
        major, minor = self.version.split(".")[:2]
        return int(major), int(minor)


def _version(include_dir: Path) -> str:
    config = include_dir / "IpoptConfig.h"
    try:
        text = config.read_text(encoding="utf-8", errors="replace")
    except OSError:
        raise IpoptNotFound(f"{config} is missing") from None
    match = re.search(r'#\s*define\s+IPOPT_VERSION\s+"([0-9.]+)"', text)
    if not match:
        raise IpoptNotFound(f"{config} does not define IPOPT_VERSION")
    return match.group(1)


def _pkg_config(*args: str) -> str | None:
    if shutil.which("pkg-config") is None:
        return None
    done = subprocess.run(["pkg-config", *args, "ipopt"], capture_output=True, text=True)
    return done.stdout.strip() if done.returncode == 0 else None


def system_ipopt() -> IpoptInstallation:
    """Ipopt as installed on the system (pkg-config, else Debian's paths)."""
    include_dir = None
    includes = _pkg_config("--cflags-only-I")
    for flag in (includes or "").split():
        candidate = Path(flag[2:])
        if (candidate / "IpStdCInterface.h").is_file():
            include_dir = candidate
    if include_dir is None and (DEBIAN_INCLUDE_DIR / "IpStdCInterface.h").is_file():
        include_dir = DEBIAN_INCLUDE_DIR
    if include_dir is None:
        raise IpoptNotFound("Ipopt's C interface (IpStdCInterface.h) was not found: on Debian "
                            "or Ubuntu install coinor-libipopt-dev")
    library_dir = None
    dirs = _pkg_config("--libs-only-L")
    for flag in (dirs or "").split():
        if list(Path(flag[2:]).glob("libipopt.so*")):
            library_dir = Path(flag[2:])
            break
    return IpoptInstallation(include_dir, library_dir, _version(include_dir))


def casadi_ipopt() -> IpoptInstallation:
    """The Ipopt (3.14) bundled with the casadi Python package."""
    import casadi

    root = Path(casadi.__file__).resolve().parent
    include_dir = root / "include" / "coin-or"
    if not (include_dir / "IpStdCInterface.h").is_file() or not (root / "libipopt.so").exists():
        raise IpoptNotFound(f"the casadi package at {root} has no Ipopt C interface")
    return IpoptInstallation(include_dir, root, _version(include_dir))
