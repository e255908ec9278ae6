"""valgrind memcheck on the C hardening harness built without sanitizers (the product's -O2,
plus -g): the `paper` and `steps` closed loops and the adversarial calls, in double and
float (tests/c/harness/harness.c). The harness's closed-loop workspace comes from malloc,
not zeroed, so memcheck also sees any read of a workspace field that init does not set up.
The harness's own contract checks are asserted under ASan (test_sanitizers.py); here
memcheck must find no error and no leak."""
import re
import shutil

import pytest

from attitude_nmpc.config import load_config

from helpers import hardening_harness as harness
from helpers.paths import PAPER_TOML

VALGRIND = shutil.which("valgrind")
MEMCHECK = ("valgrind", "--error-exitcode=1", "--leak-check=full")
BUILD = ("-O2", "-g")

pytestmark = [pytest.mark.skipif(VALGRIND is None, reason="valgrind is not installed"),
              pytest.mark.slow]  # builds and runs generated C


@pytest.fixture(scope="module")
def config():
    return load_config(PAPER_TOML)


@pytest.fixture(scope="module", params=("double", "float"))
def built(request, config, tmp_path_factory):
    out = tmp_path_factory.mktemp(f"valgrind_{request.param}")
    return harness.build(config, request.param, out, BUILD), harness.write_setpoints(config, out)


def error_count(stderr: str) -> int:
    match = re.search(r"ERROR SUMMARY: (\d+) errors", stderr)
    assert match, stderr[-2000:]
    return int(match.group(1))


def test_memcheck_is_clean_on_the_scenarios_and_the_adversarial_calls(built):
    executable, setpoints = built
    run = harness.run([*MEMCHECK, executable, *setpoints], timeout=600)
    assert error_count(run.stderr) == 0, run.stderr[-6000:]  # leaks count (--leak-check=full)
    assert "All heap blocks were freed" in run.stderr, run.stderr[-3000:]
    assert run.returncode in (0, harness.CHECKS_FAILED)  # memcheck's own status would be 1
    assert run.loops()["paper"].startswith("steps 1500 ")
    assert run.loops()["steps"].startswith("steps 1500 ")
    assert "DONE" in run.stdout


def test_memcheck_catches_a_write_past_the_torque(built):
    """Negative control: the controller writes u[2] into a buffer of two reals."""
    executable, _ = built
    run = harness.run([*MEMCHECK, executable, "--self-test-overflow"])
    assert run.returncode == 1
    assert "Invalid write of size" in run.stderr and error_count(run.stderr) >= 1
