"""examples/paper.toml with the [disturbance] table of issue 12 (25 % of torque_max on each
axis), written as a file like a user's."""
from pathlib import Path

from helpers.paths import PAPER_TOML

PAPER_DISTURBANCE_TABLE = """
[disturbance]
torque_max = [10.75e-4, 10.75e-4, 4.25e-4]
"""


def paper_with_disturbance(directory: Path, name: str = "paper_dist",
                           input_delay_steps: int = 0) -> Path:
    """The paper's configuration plus the table (named `name`), in directory."""
    text = PAPER_TOML.read_text(encoding="utf-8").replace('name = "paper_quad"',
                                                          f'name = "{name}"')
    if input_delay_steps:
        text = text.replace("[controller]\n",
                            f"[controller]\ninput_delay_steps = {input_delay_steps}\n")
    path = Path(directory) / f"{name}.toml"
    path.write_text(text + PAPER_DISTURBANCE_TABLE, encoding="utf-8")
    return path
