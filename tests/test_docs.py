"""The docs site builds strictly, and every citation of a docs page in the code points at one that exists."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
CITATION = re.compile(r"docs/([\w/.-]+\.md)(?:#([\w-]+))?")


def _anchors(page):
    text = page.read_text()
    return set(re.findall(r"\{#([\w-]+)\}", text))


def _cited_files():
    sources = [p for p in (ROOT / "src" / "srl").rglob("*") if p.suffix in (".py", ".yaml") and p.is_file()]
    tests = [p for p in (ROOT / "tests").rglob("*.py") if p.name != "test_docs.py"]  # it spells the patterns out
    return sources + tests + [ROOT / "README.md", ROOT / "pyproject.toml"]


@pytest.mark.slow
def test_the_docs_site_builds_strictly(tmp_path):
    pytest.importorskip("mkdocs")
    result = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
                            cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert (tmp_path / "site" / "methods" / "srl" / "index.html").exists()


@pytest.mark.slow
def test_the_strict_build_fails_on_a_broken_link(tmp_path):
    pytest.importorskip("mkdocs")
    shutil.copytree(DOCS, tmp_path / "docs")
    shutil.copy(ROOT / "mkdocs.yml", tmp_path / "mkdocs.yml")
    page = tmp_path / "docs" / "theory.md"
    page.write_text(page.read_text() + "\nSee [a page that is not there](no-such-page.md).\n")
    result = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
                            cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert result.returncode != 0 and "no-such-page.md" in result.stderr


def test_every_citation_of_the_docs_in_the_code_and_readme_exists():
    cited = 0
    for path in _cited_files():
        for page, anchor in CITATION.findall(path.read_text()):
            target = DOCS / page
            assert target.is_file(), f"{path.relative_to(ROOT)} cites docs/{page}, which does not exist"
            if anchor:
                assert anchor in _anchors(target), f"{path.relative_to(ROOT)} cites docs/{page}#{anchor}: no such anchor"
            cited += 1
    assert cited >= 30  # the code cites the decisions and method pages throughout


def test_no_citation_points_outside_the_repository():
    outside = re.compile(r"spec/|\bspec \d|ambiguity \d|algorithms\.md|envs\.md|\.\./shared|\[(KEM|DBC|DRQ|DRM)\]")
    offenders = [f"{p.relative_to(ROOT)}:{n}" for p in _cited_files() + sorted(DOCS.rglob("*.md"))
                 for n, line in enumerate(p.read_text().splitlines(), 1) if outside.search(line)]
    assert not offenders, f"citations a user cannot open: {offenders}"


def test_the_decisions_are_numbered_one_to_n_and_each_names_its_anchor():
    headings = re.findall(r"^### (\d+)\. .* \{#d(\d+)\}$", (DOCS / "decisions.md").read_text(), re.M)
    assert all(number == anchor for number, anchor in headings), headings
    assert [int(number) for number, _ in headings] == list(range(1, len(headings) + 1)) and len(headings) >= 27
