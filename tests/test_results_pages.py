"""The results pages are generated, traceable and current with the shipped studies; the
reference docs speak of what is, not of the work that made it."""

from __future__ import annotations

import ast
import importlib.util
import re
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
PAGES = ROOT / "docs" / "results"
BLOCK = re.compile(r"<!-- results:([\w-]+) -->\n(.*?)<!-- /results:\1 -->", re.S)
ISSUE_N = re.compile(r"\bissues?\s*#?\d+", re.I)


def studies() -> set[str]:
    return {p.stem for p in (ROOT / "scenarios").glob("*.yaml")
            if "arms" in (yaml.safe_load(p.read_text()) or {})}


def pages() -> list[Path]:
    return sorted(p for p in PAGES.glob("*.md") if p.name != "README.md")


def _generator() -> ModuleType:
    """scripts/results.py (not a package), loaded from its path."""
    spec = importlib.util.spec_from_file_location("results_generator",
                                                  ROOT / "scripts" / "results.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


table_of = _generator().summary_table_of  # a page's summary table, as the generator reads it


def test_every_shipped_study_has_a_page_and_every_page_a_study():
    assert {p.stem for p in pages()} == studies()


@pytest.mark.parametrize("page", pages(), ids=lambda p: p.stem)
def test_a_page_names_the_command_that_makes_it_and_its_commit(page):
    text = page.read_text()
    assert f"| command | `python scripts/results.py --only {page.stem}` |" in text
    assert re.search(r"^\| commit \| `[0-9a-f]{7,40}` \|$", text, re.M), "a clean commit"
    assert re.search(r"^\| date \| \d{4}-\d\d-\d\d \|$", text, re.M)
    assert re.search(r"^\| machine \| \d+ cores ", text, re.M)
    assert re.search(r"^\| wall time \| \d+ s on \d+ worker processes \|$", text, re.M)
    assert "fewer than the study file's" not in text, "made with the study's own trials"
    for figure in re.findall(r"!\[[^]]*\]\(([^)]+)\)", text):
        assert (PAGES / figure).is_file(), figure


def test_the_index_lists_every_page():
    index = (PAGES / "README.md").read_text()
    for page in pages():
        assert f"[{page.stem}]({page.name})" in index


def test_every_results_block_in_the_docs_is_its_page_table():
    docs = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    blocks = [(doc, m) for doc in docs for m in BLOCK.finditer(doc.read_text())]
    assert any(doc.name == "README.md" for doc, _ in blocks), "the README cites a results page"
    for doc, m in blocks:
        page = PAGES / f"{m.group(1)}.md"
        assert page.is_file(), f"{doc.name} cites {page.name}"
        assert m.group(2).startswith(table_of(page) + "\n"), f"{doc.name}: {m.group(1)} is stale"


def _docstrings(path: Path) -> list[str]:
    tree = ast.parse(path.read_text())
    nodes = [tree, *(n for n in ast.walk(tree)
                     if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)))]
    return [d for d in (ast.get_docstring(n) for n in nodes) if d]


def test_no_doc_or_test_docstring_speaks_of_issue_numbers():
    found = []
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        found += [f"{doc.relative_to(ROOT)}: {m.group(0)}"
                  for m in ISSUE_N.finditer(doc.read_text())]
    for test in sorted((ROOT / "tests").glob("*.py")):
        for d in _docstrings(test):
            found += [f"{test.name}: {m.group(0)}" for m in ISSUE_N.finditer(d)]
    for scenario in sorted((ROOT / "scenarios").glob("*.yaml")):
        found += [f"{scenario.name}: {m.group(0)}"
                  for m in ISSUE_N.finditer(scenario.read_text())]
    assert found == []


def test_the_issue_pattern_finds_what_it_must():
    """The check above can fail: these are the forms it refuses."""
    word = "issue"  # spelt apart, so that this file is not itself such a text
    for text in (f"{word.title()} 15", f"{word} 11:", f"({word} #3)", f"{word}s 12"):
        assert ISSUE_N.search(text), text
    for text in ("a known issue", "issued 3 commands", "the issue's aims"):
        assert not ISSUE_N.search(text), text


@pytest.mark.slow
@pytest.mark.processes
def test_the_generator_writes_a_stamped_page_with_the_study_table(tmp_path):
    out = tmp_path / "pages"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "results.py"), "--only",
                           "paper_fig4", "--trials", "1", "--workers", "1", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    page = out / "paper_fig4.md"
    text = page.read_text()
    assert "| command | `python scripts/results.py --only paper_fig4 --trials 1` |" in text
    assert "1 trial (fewer than the study file's), 7 runs" in text
    arms = [ln.split("|")[1].strip() for ln in table_of(page).splitlines()[2:]]
    assert arms == ["Sweeping", "Static", "MDCPP80", "MDCPP100", "MDCPP120", "MDCPP150", "MDCPP"]
    assert "Over the 7 runs: 7 completed, 0 ended in an error" in text
    assert (out / "paper_fig4.png").stat().st_size > 1000
    assert "[paper_fig4](paper_fig4.md)" in (out / "README.md").read_text()
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "results.py"), "--only",
                          "no_such_study", "--out", str(out)], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.startswith("results: no study no_such_study")


@pytest.mark.parametrize(("args", "said"), [
    (["--trials", "0"], "results: --trials 0: must be >= 1"),
    (["--only", "beyond", "--workers", "0"], "results: --workers 0: must be >= 1"),
    (["--only", "nope", "--trials", "0"], "results: no study nope (there are: beyond,"),
])
def test_bad_generator_input_is_one_line_before_any_study_runs(tmp_path, capsys, args, said):
    out = tmp_path / "pages"
    assert _generator().main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(said) and err.count("\n") == 1, err
    assert not out.exists()
    (tmp_path / "file").write_text("")
    assert _generator().main(["--only", "beyond", "--out", str(tmp_path / "file")]) == 2
    assert capsys.readouterr().err.startswith(f"results: --out {tmp_path / 'file'}: cannot make")


def test_a_study_named_twice_runs_once(tmp_path, capsys, monkeypatch):
    from mdcpp_sim.errors import InputError

    gen = _generator()
    asked = []

    def study(path, **_):
        asked.append(Path(path).stem)
        raise InputError("stopped here")

    monkeypatch.setattr(gen.mdcpp_sim, "study", study)
    assert gen.main(["--only", "beyond", "--only", "beyond", "--out", str(tmp_path)]) == 2
    assert asked == ["beyond"]
    assert capsys.readouterr().err == "results [1/1] beyond\nresults: stopped here\n"
