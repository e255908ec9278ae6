"""Shared paths for the tests."""
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
EXAMPLES = REPO / "examples"
PAPER_TOML = EXAMPLES / "paper.toml"
CRAZYFLIE_TOML = EXAMPLES / "crazyflie.toml"
