"""The README's figure tables (written by scripts/figures.py) name commands that exist and
parse, with files that exist: a reader can rerun every figure. Their values are not checked
here (the figures change with the machine; scripts/figures.py measures them)."""
import importlib.util
import re
import shlex
import sys

import pytest

from attitude_nmpc.cli import build_parser

from helpers.paths import REPO

SPEC = importlib.util.spec_from_file_location("figures", REPO / "scripts" / "figures.py")
FIGURES = importlib.util.module_from_spec(SPEC)
sys.modules[SPEC.name] = FIGURES  # its dataclasses look their module up
SPEC.loader.exec_module(FIGURES)


def _parses(command: str) -> None:
    words = shlex.split(command)
    assert words[0] == "attitude-nmpc", command
    args = build_parser().parse_args(words[1:])  # SystemExit (a test error) if it does not
    for word in words[1:]:
        if word.startswith("examples/"):
            assert (REPO / word).exists(), f"{command}: {word} does not exist"
    assert callable(args.run)


@pytest.mark.parametrize("spec", FIGURES.FIGURES, ids=lambda s: s.key)
def test_each_figure_s_command_parses(spec):
    _parses(spec.command)


def test_the_readme_tables_are_the_script_s_and_their_commands_parse():
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    for table, (begin, end) in FIGURES.BLOCKS.items():
        assert readme.count(begin) == 1 and readme.count(end) == 1, table
        block = readme.split(begin, 1)[1].split(end, 1)[0]
        commands = re.findall(r"\| `(attitude-nmpc [^`]+)` \|", block)
        assert commands, f"the README's {table} table is empty"
        for command in commands:
            _parses(command)
        keys = {s.command for s in FIGURES.FIGURES if s.table == table}
        assert set(commands) <= keys  # nothing in the table that the script does not measure


def test_the_details_page_keeps_its_hand_written_sections():
    # scripts/figures.py rewrites docs/figures.md between its markers only: the measurements
    # behind the defaults (docs/method.md cites them) follow the markers and must survive.
    page = (REPO / "docs" / "figures.md").read_text(encoding="utf-8")
    begin, end = FIGURES.DETAILS_BLOCK
    assert page.count(begin) == 1 and page.count(end) == 1
    hand = page.split(end, 1)[1]
    assert "## Measurements behind the defaults" in hand
    rendered = FIGURES.with_block(page, begin, end, "# Figures\n\nnew", "docs/figures.md")
    assert rendered.split(end, 1)[1] == hand
    assert rendered.split(begin, 1)[1].split(end, 1)[0] == "\n# Figures\n\nnew\n"
    with pytest.raises(SystemExit):
        FIGURES.with_block(page.replace(end, ""), begin, end, "x", "docs/figures.md")


def test_every_section_of_the_measurements_that_method_cites_exists():
    method = (REPO / "docs" / "method.md").read_text(encoding="utf-8")
    page = (REPO / "docs" / "figures.md").read_text(encoding="utf-8")
    citation = re.escape("docs/figures.md") + r',? \(?"([^"]+)"'
    cited = set(re.findall(citation, method.replace("\n", " ")))
    assert cited, "method.md cites no section of docs/figures.md"
    section = r"^#{2,3} (.+?)(?: \(" + re.escape("docs/method.md") + r"[^)]*\))?$"
    headings = set(re.findall(section, page, re.M))
    assert cited <= headings, sorted(cited - headings)
