"""docs/README.md lists every section of docs/method.md, by its stable anchor and title."""
import re

from helpers.paths import REPO

SECTION = re.compile(r'^#{2,3} <a id="(s[\d.]+)"></a>([\d.]+) (.+)$', re.M)


def test_the_index_lists_every_section_of_the_method():
    method = (REPO / "docs" / "method.md").read_text(encoding="utf-8")
    index = (REPO / "docs" / "README.md").read_text(encoding="utf-8")
    sections = SECTION.findall(method)
    assert len(sections) >= 10
    for anchor, number, title in sections:
        assert f"[§{number} {title}](method.md#{anchor})" in index, f"§{number} {title}"
    listed = re.findall(r"\(method\.md#(s[\d.]+)\)", index)
    assert listed == [anchor for anchor, _, _ in sections]  # in order, nothing extra
