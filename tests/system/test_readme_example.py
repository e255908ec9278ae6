"""The README's Python example runs as printed (from the repository root)."""
import os
import re
import subprocess
import sys

import pytest

from helpers.paths import REPO


@pytest.mark.slow
def test_the_readme_python_example_runs():
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## From Python"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    result = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                            text=True, timeout=300, env=dict(os.environ))
    assert result.returncode == 0, result.stderr
    assert result.stdout == ("eps_max = 8.3047, certified: True\n"
                             "certified steps: 200 of 200\n")
