"""Paths of the repository that the tests read."""
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples"
PAPER_TOML = EXAMPLES / "paper.toml"
CRAZYFLIE_TOML = EXAMPLES / "crazyflie.toml"
