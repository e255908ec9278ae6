"""Build a generated C directory into a shared library and load it with cffi (ABI mode).

Backend-neutral: it compiles every .c file of the directory with the system C compiler
(`cc`, or $CC) and the strict warning flags of the project, links them with -lm (plus any
extra libraries) into one shared library, and opens it with cffi from a cdef text the
generator produced from the same description as the header (never parsed from C).

Builds are cached: the library's folder is named by a hash of the sources, the flags and
the compiler's version, so an unchanged directory is compiled once. The cache lives outside
the source tree: under `build_root` if given, else under the system temporary directory.
"""
from __future__ import annotations

import hashlib
import os
import shlex
import subprocess
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path

import cffi

# The quality gate of every generated and runtime C file (PREAMBLE, design notes).
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wdouble-promotion", "-Werror")
OPTIMIZATION = ("-O2",)
SHARED = ("-fPIC", "-shared", "-Wl,-Bsymbolic")  # a library's own calls bind to itself
DEFAULT_BUILD_ROOT = Path(tempfile.gettempdir()) / "attitude_nmpc_build"

_lock = threading.Lock()
_loaded: dict[Path, tuple[cffi.FFI, object]] = {}


class BuildError(RuntimeError):
    """The C compiler failed; the message holds its command line and output."""


def run_checked(command: list[str], what: str) -> str:
    """Run a build step or a harness; its stdout, or BuildError with its output."""
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise BuildError(f"{what} failed ({shlex.join(command)}):\n{done.stdout}{done.stderr}")
    return done.stdout


@dataclass(frozen=True)
class Library:
    ffi: cffi.FFI
    lib: object  # the cffi library object: functions and enum constants
    path: Path  # the shared library


def compiler() -> list[str]:
    return shlex.split(os.environ.get("CC", "cc"))


def _compiler_version(cc: list[str]) -> str:
    try:
        done = subprocess.run([*cc, "--version"], capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        raise BuildError(f"cannot run the C compiler {' '.join(cc)!r}: {exc}") from None
    return done.stdout


def sources(source_dir: Path) -> list[Path]:
    return sorted(p for p in Path(source_dir).iterdir() if p.is_file() and p.suffix == ".c")


def _digest(source_dir: Path, flags: list[str], cc: list[str]) -> str:
    h = hashlib.sha256()
    h.update(_compiler_version(cc).encode())
    h.update("\0".join([*cc, *flags]).encode())
    for path in sorted(p for p in Path(source_dir).iterdir()
                       if p.is_file() and p.suffix in (".c", ".h")):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:20]


def build(source_dir, library_name: str, *, build_root=None, extra_flags=(),
          libraries=("m",)) -> Path:
    """Compile source_dir/*.c into lib<library_name>.so (cached); returns its path."""
    source_dir = Path(source_dir).resolve()
    cc = compiler()
    flags = [*STRICT_FLAGS, *OPTIMIZATION, *extra_flags]
    digest = _digest(source_dir, flags, cc)
    folder = Path(build_root or DEFAULT_BUILD_ROOT) / f"{library_name}-{digest}"
    library = folder / f"lib{library_name}.so"
    if library.is_file():
        return library
    folder.mkdir(parents=True, exist_ok=True)
    files = [str(p) for p in sources(source_dir)]
    if not files:
        raise BuildError(f"no .c file in {source_dir}")
    partial = folder / f".lib{library_name}.{os.getpid()}.so"
    command = [*cc, *flags, *SHARED, f"-I{source_dir}", *files, "-o", str(partial),
               *(f"-l{lib}" for lib in libraries)]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        partial.unlink(missing_ok=True)
        raise BuildError(f"the C build failed ({shlex.join(command)}):\n"
                         f"{done.stdout}{done.stderr}")
    partial.replace(library)  # atomic: a concurrent build sees a complete file or none
    return library


def load(path, cdef: str) -> Library:
    """Open a shared library with cffi's ABI mode; one FFI per library path."""
    path = Path(path).resolve()
    with _lock:
        if path not in _loaded:
            ffi = cffi.FFI()
            ffi.cdef(cdef)
            _loaded[path] = (ffi, ffi.dlopen(str(path)))
        ffi, lib = _loaded[path]
    return Library(ffi=ffi, lib=lib, path=path)


def build_and_load(source_dir, library_name: str, cdef: str, **build_options) -> Library:
    return load(build(source_dir, library_name, **build_options), cdef)
