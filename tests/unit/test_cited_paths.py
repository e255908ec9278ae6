"""Every path of this repository that the code, the docs and the messages cite exists.

A cited path is a word with a slash whose first folder is one of the project's (`generator/`,
`c_runtime/`, `problem/`, `rti/`, ...), or a bare file name of ours (`*.py`, `*.j2`). It
exists when it names a tracked file or folder relative to the repository, to one of the
package roots (generator/ is `attitude_nmpc`, c_runtime/, templates/, tests/) or to the citing
file's folder. Patterns (`verify/bench_<name>.py`, `src/*.c`), build outputs (`build/...`)
and the files a test makes (`tmp_path / "name.py"`) are not paths of the tree; neither are the
few paths of other projects listed in NOT_OURS.
"""
from __future__ import annotations

import collections
import os
import re
import subprocess

from helpers.paths import REPO

ROOTS = ("", "generator/", "c_runtime/", "templates/", "tests/")
TOP_LEVEL = {"generator", "c_runtime", "templates", "tests", "docs", "examples", "scripts",
             "cmake", ".ci", "attitude_nmpc"}
# Paths that name another project's files, or what a build makes; each with its owner.
NOT_OURS = {
    "docs/system/arm/mps2.rst": "QEMU's documentation",
    "examples/app_out_of_tree_controller": "the Crazyflie firmware's example app",
    "examples/crazyflie_app/src/nmpc": "the controller the app's Makefile generates",
}
THIS = "tests/unit/test_cited_paths.py"
BINARY_SUFFIXES = (".npy", ".png", ".pdf", ".elf", ".bin", ".a", ".so")
# A path with a folder, or a bare file name of ours; not inside a longer word, a pattern or
# a call.
CITED = re.compile(r"(?<![\w/.<>{}*$-])((?:[\w.-]+/)+[\w.-]*\w|[\w-]+\.(?:py|j2))(?![\w/(<*])")


def tracked_files() -> list[str]:
    listed = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True,
                            check=True).stdout.split()
    return [f for f in listed if (REPO / f).is_file()]


def _folders(files: list[str]) -> set[str]:
    folders = set()
    for f in files:
        folder = os.path.dirname(f)
        while folder:
            folders.add(folder)
            folder = os.path.dirname(folder)
    return folders


def missing_citations() -> dict[str, list[str]]:
    """Cited path -> the places (file:line) that cite it, for each path that does not exist."""
    files = tracked_files()
    known = set(files) | _folders(files)
    basenames = collections.Counter(os.path.basename(f) for f in files)
    subfolders = {d.split("/")[1] for d in known if d.count("/") >= 1
                  and d.split("/")[0] in ("generator", "c_runtime", "templates", "tests")}
    missing = collections.defaultdict(list)
    for name in files:
        if name.startswith("tests/data/") or name.endswith(BINARY_SUFFIXES) or name == THIS:
            continue  # data, binaries, and this file's examples of stale paths
        text = (REPO / name).read_text(encoding="utf-8", errors="replace")
        for number, line in enumerate(text.splitlines(), 1):
            for match in CITED.finditer(line):
                cited = match.group(1).rstrip(".")
                if line[max(0, match.start() - 3):match.start()] in ('/ "', "/ '"):
                    continue  # a file a test makes: tmp_path / "name.py"
                if cited in NOT_OURS or _exists(cited, name, known, basenames, subfolders):
                    continue
                missing[cited].append(f"{name}:{number}")
    return dict(missing)


def _exists(cited: str, citing: str, known: set[str], basenames, subfolders) -> bool:
    if "/" not in cited:
        return basenames[cited] > 0
    first = cited.split("/")[0]
    if first not in TOP_LEVEL and first not in subfolders:
        return True  # not a path of this repository (a URL's path, a unit like N/m)
    if first == "build" or ("/build/" in cited and not cited.startswith("generator/")):
        return True  # what a build makes
    path = cited.replace("attitude_nmpc/", "generator/", 1)
    candidates = [root + path for root in ROOTS]
    candidates.append(os.path.normpath(os.path.join(os.path.dirname(citing), path)))
    return any(c.rstrip("/") in known for c in candidates)


def test_every_cited_path_exists():
    missing = missing_citations()
    assert not missing, "cited paths that do not exist:\n" + "\n".join(
        f"  {path}: {', '.join(places)}" for path, places in sorted(missing.items()))


def test_a_stale_path_is_found():
    """The check itself: a path under a project folder that is not there is reported, a
    pattern and a build output are not."""
    files = tracked_files()
    known = set(files) | _folders(files)
    basenames = collections.Counter(os.path.basename(f) for f in files)
    subfolders = {"problem", "qp", "rti"}
    assert not _exists("generator/qp.py", "c_runtime/qp/qp.h", known, basenames, subfolders)
    assert not _exists("rti_subproblem.py", "c_runtime/rti/rti.h", known, basenames, subfolders)
    assert _exists("reference/qp.py", "c_runtime/qp/qp.h", known, basenames, subfolders)
    assert not _exists("problem/qp.py", "c_runtime/qp/qp.h", known, basenames, subfolders)
    assert _exists("qcqp.h", "c_runtime/qp/qp.c", known, basenames, subfolders)
    assert _exists("build/cf2.elf", "examples/crazyflie_app/README.md", known, basenames,
                   subfolders)
    assert CITED.search("verify/bench_<name>.py") is None
    assert CITED.search("src/*.c") is None
