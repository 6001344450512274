"""The repository explains itself: citations point into docs/, the module map is complete.

* No file under src/auvdmpc/ sends a reader outside the repository (the project's working notes or
  a tracker issue); the rationale lives in docs/decisions.md.
* Every citation ``docs/decisions.md "<Section>"`` (in src/, docs/ and README.md) names a
  heading that docs/decisions.md has, and docs/decisions.md has the sections the code is
  organised by.
* Every module under src/auvdmpc/ has a row in the layer table of docs/architecture.md.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PACKAGE = SRC / "auvdmpc"
DECISIONS = ROOT / "docs" / "decisions.md"
ARCHITECTURE = ROOT / "docs" / "architecture.md"

#: Sections of docs/decisions.md that the code cites by name.
REQUIRED_SECTIONS = (
    "Vehicle",
    "Reference and formation",
    "Communication",
    "Outer loop",
    "Inner loop",
    "Laguerre",
    "Terminal constraint",
    "Observers",
    "Simulation",
    "Bounds",
    "The paper's claims, as measured",
)

#: Citations that leave the repository: the working notes, or a tracker issue
#: (``issue "Speed"``, ``issue 5``, ``issue #5``, "the issue's acceptance").
OUTSIDE_CITATION = re.compile(
    r"PAPER_NOTES|SAFETY_FINDINGS|\bissue\s*[\"'#\d]|\bthe issue's\b|\bissue acceptance\b",
    re.IGNORECASE,
)

#: ``decisions.md "<Section>"`` (or with single quotes), possibly broken over lines, also
#: inside Python string concatenations (``"... decisions.md "\n "'Vehicle')"``).
DECISIONS_CITATION = re.compile(
    r"decisions\.md\)?,?(?:\s|[\"']\s*[\"'])+([\"'])(.{1,80}?)\1", re.DOTALL
)

_HEADING = re.compile(r"^#{2,6}\s+(.+?)\s*$", re.MULTILINE)
_TEXT_SUFFIXES = {".py", ".yaml", ".yml", ".md", ".txt", ".toml", ".cfg", ".json"}


def _text_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.is_file() and p.suffix in _TEXT_SUFFIXES)


def _headings(markdown: str) -> set[str]:
    return {" ".join(h.split()) for h in _HEADING.findall(markdown)}


def cited_sections(text: str) -> list[str]:
    """The section names of every ``decisions.md "<Section>"`` citation in ``text``."""
    return [" ".join(m.group(2).split()) for m in DECISIONS_CITATION.finditer(text)]


def layer_table_modules(markdown: str) -> set[str]:
    """Module paths (``mpc/outer_loop.py``) in the tables of the "Layers" section."""
    match = re.search(r"^## Layers\b.*?(?=^## |\Z)", markdown, re.MULTILINE | re.DOTALL)
    if match is None:
        return set()
    rows = [line for line in match.group(0).splitlines() if line.startswith("|")]
    return {token for row in rows for token in re.findall(r"`([\w/]+\.py)`", row)}


def package_modules(package: Path) -> set[str]:
    """Every ``.py`` file of the package, relative to it (``sim/build.py``)."""
    return {p.relative_to(package).as_posix() for p in package.rglob("*.py")}


def test_no_file_under_src_cites_outside_the_repository() -> None:
    hits = [
        f"{path.relative_to(ROOT)}:{n}: {line.strip()}"
        for path in _text_files(PACKAGE)
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        if OUTSIDE_CITATION.search(line)
    ]
    assert not hits, "cite docs/ instead:\n" + "\n".join(hits)


@pytest.mark.parametrize(
    ("line", "outside"),
    [
        ('Solve path (issue "Speed").', True),
        ("the benchmark of issue 5", True),
        ("The issue's acceptance: 50 seeds", True),
        ('(PAPER_NOTES "Vehicle")', True),
        ('(docs/decisions.md "Vehicle")', False),
        ("a solver that issues a warning", False),
    ],
)
def test_the_outside_citation_pattern(line: str, outside: bool) -> None:
    assert bool(OUTSIDE_CITATION.search(line)) is outside


def test_decisions_has_the_sections_the_code_is_organised_by() -> None:
    headings = _headings(DECISIONS.read_text(encoding="utf-8"))
    missing = [s for s in REQUIRED_SECTIONS if s not in headings]
    assert not missing, f"docs/decisions.md lacks the sections {missing}"


def test_every_decisions_citation_names_an_existing_section() -> None:
    headings = _headings(DECISIONS.read_text(encoding="utf-8"))
    files = _text_files(PACKAGE) + [p for p in _text_files(ROOT / "docs") if p != DECISIONS]
    files.append(ROOT / "README.md")
    cited = {
        (path.relative_to(ROOT).as_posix(), section)
        for path in files
        for section in cited_sections(path.read_text(encoding="utf-8"))
    }
    assert any(p.startswith("src/") for p, _ in cited), "no citation found in src/"
    unknown = sorted(f'{path}: "{section}"' for path, section in cited if section not in headings)
    assert not unknown, "no such heading in docs/decisions.md:\n" + "\n".join(unknown)


@pytest.mark.parametrize(
    ("text", "sections"),
    [
        ('(docs/decisions.md "Outer loop")', ["Outer loop"]),
        ("(docs/decisions.md 'Observers')", ["Observers"]),
        ('docs/decisions.md\n    "Reference and\n    formation"', ["Reference and formation"]),
        ('"... (docs/decisions.md "\n        "\'Inner loop\')."', ["Inner loop"]),
        ('decisions.md "Vehicle" and decisions.md "No such"', ["Vehicle", "No such"]),
        ("docs/decisions.md, where the paper is silent", []),
    ],
)
def test_the_citation_pattern(text: str, sections: list[str]) -> None:
    assert cited_sections(text) == sections


def test_every_module_is_in_the_layer_table() -> None:
    listed = layer_table_modules(ARCHITECTURE.read_text(encoding="utf-8"))
    missing = sorted(package_modules(PACKAGE) - listed)
    assert not missing, f"docs/architecture.md's layer table lacks {missing}"


def test_the_layer_table_reader_sees_a_missing_module() -> None:
    table = "## Layers\n\n| layer | module |\n|---|---|\n| 0 | `vehicle/model.py` |\n\n## Next\n"
    assert layer_table_modules(table) == {"vehicle/model.py"}
    assert layer_table_modules(table + "| 1 | `agent.py` |\n") == {"vehicle/model.py"}
    assert {"vehicle/model.py", "agent.py"} - layer_table_modules(table) == {"agent.py"}
