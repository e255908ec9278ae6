"""The generated controller under AddressSanitizer + UndefinedBehaviorSanitizer, in a
standalone C harness (no Python in the process: loading ASan into Python is fragile). In
double and float, the harness runs the `paper` and `steps` scenarios closed loop and the
adversarial calls of the C API contract (tests/c/harness/harness.c). Any sanitizer report
ends the process (-fno-sanitize-recover=all) with its own exit status."""
import os

import pytest

from attitude_nmpc.config import load_config

from helpers import hardening_harness as harness
from helpers.paths import PAPER_TOML

pytestmark = pytest.mark.slow  # C builds, whole closed loops or envelope grids: seconds each

SANITIZE = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all",
            "-fno-omit-frame-pointer", "-g", "-O1")
ASAN_EXIT, UBSAN_EXIT = 98, 97  # distinct from the harness's own exit statuses (0, 2, 3)
SANITIZER_ENV = {
    "ASAN_OPTIONS": f"detect_leaks=1:halt_on_error=1:exitcode={ASAN_EXIT}",
    "UBSAN_OPTIONS": f"print_stacktrace=1:halt_on_error=1:exitcode={UBSAN_EXIT}",
}
REPORTS = ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:")


@pytest.fixture(scope="module")
def config():
    return load_config(PAPER_TOML)


@pytest.fixture(scope="module")
def environment():
    return {**os.environ, **SANITIZER_ENV}


@pytest.fixture(scope="module", params=("double", "float"))
def sanitized(request, config, tmp_path_factory):
    out = tmp_path_factory.mktemp(f"asan_{request.param}")
    return harness.build(config, request.param, out, SANITIZE), harness.write_setpoints(config, out)


@pytest.fixture(scope="module")
def sanitized_run(sanitized, environment):
    executable, setpoints = sanitized
    return harness.run([executable, *setpoints], env=environment)


def test_no_sanitizer_report_on_the_scenarios_and_the_adversarial_calls(sanitized_run):
    run = sanitized_run
    reports = [marker for marker in REPORTS if marker in run.stderr]
    assert not reports, run.stderr[-4000:]
    assert run.returncode not in (ASAN_EXIT, UBSAN_EXIT), run.stderr[-4000:]
    # It ran to the end: both scenarios over their 1500 steps, then the adversarial calls.
    loops = run.loops()
    assert loops["paper"].startswith("steps 1500 ") and loops["steps"].startswith("steps 1500 ")
    assert "adversarial calls 49" in run.stdout and "DONE" in run.stdout


def test_the_harness_checks_of_the_api_contract_pass(sanitized_run):
    run = sanitized_run
    assert run.failed_checks() == [], "\n".join(run.failed_checks()[:40])
    assert run.returncode == 0, run.stderr[-4000:]


def test_the_sanitizers_catch_an_overflow_and_undefined_behaviour(sanitized, environment,
                                                                   config):
    """Negative controls: a torque buffer one element short, written by the controller itself,
    and a signed overflow in the harness are reported and stop the process."""
    executable, _ = sanitized
    overflow = harness.run([executable, "--self-test-overflow"], env=environment)
    assert overflow.returncode == ASAN_EXIT
    assert "heap-buffer-overflow" in overflow.stderr
    assert f"{config.name}_feedback" in overflow.stderr  # the write is in the controller
    ub = harness.run([executable, "--self-test-ub"], env=environment)
    assert ub.returncode == UBSAN_EXIT
    assert "signed integer overflow" in ub.stderr
