"""The hand-written headers of the test controller "tc" (tests/c/rti/tc*.h, for the CTest suite
of c_runtime/rti/) stay in step with what the generator writes for a controller named tc:
the same declarations and workspace layout (tc.h, tc_internal.h, after the preprocessor, the
numbers left out: tc's are round numbers of its own), the same members of the constant data
(tc_data.c) and the same model calls with the same parameters (tc_model_calls.h, whose
bodies are a hand-written test model). With and without a [disturbance] table
(TC_DISTURBANCE)."""
import re
import subprocess
from pathlib import Path

import pytest

from attitude_nmpc.codegen import rti as codegen_rti
from attitude_nmpc.config import load_config

from helpers.nominal_reference import split_literals
from helpers.paths import EXAMPLES, REPO

TC_DIR = REPO / "tests" / "c" / "rti"
INCLUDES = [REPO / "c_runtime" / "qp", REPO / "c_runtime" / "rti"]
MODEL_CALL = re.compile(r"static inline void (model_\w+)\(([^)]*)\)", re.S)
# Arithmetic on numbers is a value too: (# + #) is #.
DESIGNATOR = re.compile(r"\.(\w+)\s*=")  # .member = of a designated initializer
NUMBER_EXPRESSION = re.compile(r"\(\s*#(?:\s*[-+*/]\s*#)*\s*\)|#(?:\s*[-+*/]\s*#)+")


@pytest.fixture(scope="module", params=[False, True], ids=["nominal", "disturbance"])
def rendered(request, tmp_path_factory):
    source = "paper_disturbance.toml" if request.param else "paper.toml"
    config = load_config(EXAMPLES / source).with_changes(horizon_steps=2)
    out = tmp_path_factory.mktemp("tc_rendered")
    for name, text in codegen_rti.render(config, "tc", "double").items():
        (out / name).write_text(text)
    return request.param, out


def declarations(header: Path, include: Path, disturbance: bool) -> list[str]:
    """The header after the preprocessor, one declaration per entry, numbers as '#'."""
    defines = ["-DTC_SINGLE_PRECISION=0"] + (["-DTC_DISTURBANCE"] if disturbance else [])
    command = ["cc", "-E", "-P", *defines, f"-I{include}", *(f"-I{i}" for i in INCLUDES),
               str(header)]
    text = subprocess.run(command, capture_output=True, text=True, check=True).stdout
    own = text[text.find("typedef enum"):]  # after the system headers' declarations
    skeleton, _ = split_literals(" ".join(own.split()))
    while NUMBER_EXPRESSION.search(skeleton):
        skeleton = NUMBER_EXPRESSION.sub("#", skeleton)
    return [d.strip() for d in skeleton.split(";") if d.strip()]


@pytest.mark.parametrize("header", ["tc.h", "tc_internal.h"])
def test_the_test_headers_declare_what_the_generator_writes(rendered, header):
    disturbance, out = rendered
    ours = declarations(TC_DIR / header, TC_DIR, disturbance)
    generated = declarations(out / header, out, disturbance)
    assert ours == generated


def test_the_test_model_has_the_generated_model_calls(rendered):
    _, out = rendered

    def calls(path: Path) -> dict[str, str]:
        return {name: " ".join(params.split())
                for name, params in MODEL_CALL.findall(path.read_text())}

    assert calls(TC_DIR / "tc_model_calls.h") == calls(out / "tc_model_calls.h")


def test_the_test_data_initializes_what_the_generator_writes(rendered):
    """tc_data.c sets the members of tc_data that the generated tc_data.c sets, in its order
    (the declarations themselves are compared above, in tc_internal.h)."""
    disturbance, out = rendered

    def members(path: Path, include: Path) -> list[str]:
        defines = ["-DTC_SINGLE_PRECISION=0"] + (["-DTC_DISTURBANCE"] if disturbance else [])
        text = subprocess.run(["cc", "-E", "-P", *defines, f"-I{include}", str(path)],
                              capture_output=True, text=True, check=True).stdout
        return DESIGNATOR.findall(text[text.find("tc_constant_data tc_data"):])

    assert members(TC_DIR / "tc_data.c", TC_DIR) == members(out / "tc_data.c", out)
    assert "u_max" in members(out / "tc_data.c", out)
