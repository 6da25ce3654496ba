"""Code cites the project's own docs, and every citation resolves.

The code cites ``docs/model.md`` (and the other pages) by file and heading, never a file outside
the repository; a moved or renamed module, page or heading must not leave a dangling reference
behind.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted([*(ROOT / "mdcpp_sim").rglob("*.py"), *(ROOT / "agents").rglob("*.py")])
PAGE = re.compile(r'docs/([a-z_]+)\.md(?:, "([^"]+)"(?: and "([^"]+)")?)?')
MODULE = re.compile(r":(?:mod|class|func|meth):`~?((?:mdcpp_sim|agents)\.[A-Za-z0-9_.]+)`")


def headings(page: Path) -> set[str]:
    return {line.lstrip("#").strip() for line in page.read_text().splitlines()
            if line.startswith("#")}


def test_the_code_cites_no_file_outside_the_repository():
    citing = [f.relative_to(ROOT) for f in SOURCES if "MODEL.md" in f.read_text()]
    assert citing == []


@pytest.mark.parametrize("source", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_docs_citation_names_a_page_and_heading_that_exist(source):
    for m in PAGE.finditer(source.read_text()):
        page = ROOT / "docs" / f"{m.group(1)}.md"
        assert page.is_file(), f"{source.name} cites {page.name}, which does not exist"
        for heading in filter(None, m.groups()[1:]):
            assert heading in headings(page), f"{source.name}: {page.name} has no {heading!r}"


def resolves(dotted: str) -> bool:
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        try:
            for name in parts[cut:]:
                obj = getattr(obj, name)
        except AttributeError:
            return False
        return True
    return False


@pytest.mark.parametrize("source", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_cross_reference_in_a_docstring_resolves(source):
    dangling = [d for d in MODULE.findall(source.read_text()) if not resolves(d)]
    assert dangling == []
