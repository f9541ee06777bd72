"""The architecture stays as docs/design.md describes it: the layer contracts of pyproject.toml
(import-linter), the lint and format rules (ruff), and a repository that cites only itself."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SOURCE_DIRS = ("schemas", "language", "services", "orchestrator", "evaluation", "collection", "doremi", "benchmarks")


def _run(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # this checkout's packages, whatever is installed
    return subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)


def _tool(name: str) -> str:
    """A console script of the environment the tests run in (ruff, lint-imports)."""
    return str(Path(sys.executable).with_name(name))


def test_layer_contracts_hold():
    """schemas imports nothing of the project; the services never import each other or anything above
    them; the orchestrator never imports evaluation; no import cycle at any depth."""
    out = _run(_tool("lint-imports"), "--no-cache")
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]
    assert "0 broken" in out.stdout


def test_ruff_lint_is_clean():
    out = _run(_tool("ruff"), "check", "--no-cache", ".")
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]


def test_ruff_format_is_applied():
    out = _run(_tool("ruff"), "format", "--check", "--no-cache", ".")
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]


OUTSIDE_REFERENCE = re.compile(r"DESIGN\.md|STYLE\.md|\bDESIGN:|\bNOTES:|NOTES-ENV|\.\./shared|shared/paper")


def _project_files(*suffixes: str) -> list[Path]:
    files = [
        p for d in SOURCE_DIRS + ("docs", "tests", "docker", "scripts") for p in (ROOT / d).rglob("*") if p.is_file()
    ]
    files += [p for p in ROOT.iterdir() if p.is_file()]
    return [p for p in files if p.suffix in suffixes and "__pycache__" not in p.parts]


def test_no_code_or_doc_cites_a_file_outside_the_repository():
    offenders = [
        f"{p.relative_to(ROOT)}:{n}"
        for p in _project_files(".py", ".md", ".toml", ".yml", ".txt", ".sh")
        if p != Path(__file__).resolve()
        for n, line in enumerate(p.read_text(errors="replace").splitlines(), 1)
        if OUTSIDE_REFERENCE.search(line)
    ]
    assert not offenders, offenders


MARKDOWN_LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


@pytest.mark.parametrize("doc", _project_files(".md"), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_of_a_doc_resolves(doc):
    missing = [
        target
        for target in MARKDOWN_LINK.findall(doc.read_text())
        if "://" not in target and not target.startswith("mailto:") and not (doc.parent / target).exists()
    ]
    assert not missing, f"{doc.relative_to(ROOT)} links to files the repository lacks: {missing}"


DESIGN_CITATION = re.compile(r'docs/design\.md((?:,? (?:and )?"[^"]+")+)')


def test_every_section_of_the_design_doc_that_code_cites_exists():
    design = (ROOT / "docs" / "design.md").read_text().splitlines()
    headings = {line[3:].strip() for line in design if line.startswith("## ")}
    cited = {
        (str(p.relative_to(ROOT)), name)
        for p in _project_files(".py", ".md", ".yml", ".sh")
        for names in DESIGN_CITATION.findall(p.read_text(errors="replace"))
        for name in re.findall(r'"([^"]+)"', names)
    }
    assert cited, "no citation found: the pattern no longer matches how the code cites the design"
    assert not sorted(c for c in cited if c[1] not in headings)
