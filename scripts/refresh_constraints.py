#!/usr/bin/env python3
"""Rewrites constraints.txt: the installed version of every package that attitude-nmpc and its
test extras need, directly or through another package.

Refresh it on a machine where the README's test command passes with the new versions:

    python3 -m pip install -U -e '.[test]'     # take the newest versions the registry serves
    python3 -m pytest -q                       # the whole suite, green
    python3 scripts/refresh_constraints.py     # pin what was installed
"""
from __future__ import annotations

import importlib.metadata as metadata
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = "attitude-nmpc"
EXTRAS = ("test",)
OUTPUT = Path(__file__).resolve().parents[1] / "constraints.txt"


def requirement_closure(name: str, extras: tuple[str, ...]) -> dict[str, str]:
    """Installed versions of the requirements of `name` (with `extras`), transitively."""
    versions: dict[str, str] = {}
    pending = [(name, extras)]
    visited: set[tuple[str, tuple[str, ...]]] = set()
    while pending:
        package, wanted = pending.pop()
        key = (canonicalize_name(package), tuple(sorted(wanted)))
        if key in visited:
            continue
        visited.add(key)
        distribution = metadata.distribution(package)
        versions[canonicalize_name(distribution.metadata["Name"])] = distribution.version
        for text in distribution.requires or []:
            requirement = Requirement(text)
            markers = [{"extra": extra} for extra in wanted] or [{"extra": ""}]
            if requirement.marker and not any(requirement.marker.evaluate(m) for m in markers):
                continue
            pending.append((requirement.name, tuple(requirement.extras)))
    versions.pop(canonicalize_name(name))
    return versions


def main() -> None:
    versions = requirement_closure(ROOT, EXTRAS)
    lines = ["# The versions CI was green with (scripts/refresh_constraints.py writes this file;",
             "# its docstring says when and how). scripts/setup.sh installs with them.",
             *(f"{name}=={version}" for name, version in sorted(versions.items()))]
    OUTPUT.write_text("\n".join(lines) + "\n")
    print(f"{OUTPUT.name}: {len(versions)} packages pinned")


if __name__ == "__main__":
    main()
