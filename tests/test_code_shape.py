"""The code's shape (the project's standards): no function over 100 lines, no module over
900 lines under src/auvdmpc/. A function's length counts from its ``def`` (decorators
excluded) to its last line, nested functions included in their parent."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "auvdmpc"

MAX_FUNCTION_LINES = 100
MAX_MODULE_LINES = 900


def long_functions(source: str, limit: int = MAX_FUNCTION_LINES) -> list[tuple[str, int]]:
    """``(qualified name, lines)`` of every function or method of ``source`` over ``limit``."""
    found: list[tuple[str, int]] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                name = f"{prefix}{child.name}"
                if not isinstance(child, ast.ClassDef):
                    lines = (child.end_lineno or child.lineno) - child.lineno + 1
                    if lines > limit:
                        found.append((name, lines))
                visit(child, name + ".")

    visit(ast.parse(source), "")
    return found


def _modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def test_no_function_over_100_lines() -> None:
    hits = [
        f"{path.relative_to(ROOT).as_posix()}: {name} ({lines} lines)"
        for path in _modules()
        for name, lines in long_functions(path.read_text(encoding="utf-8"))
    ]
    assert not hits, "split these functions:\n" + "\n".join(hits)


def test_no_module_over_900_lines() -> None:
    hits = [
        f"{path.relative_to(ROOT).as_posix()}: {n} lines"
        for path in _modules()
        if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES
    ]
    assert not hits, "split these modules:\n" + "\n".join(hits)


def test_the_checker_measures_from_def_to_the_last_line() -> None:
    body = "\n".join(f"    x{i} = {i}" for i in range(100))
    source = f"@decorator\ndef long():\n{body}\n\nclass C:\n    def short(self):\n        pass\n"
    assert long_functions(source) == [("long", 101)]
    assert long_functions(source, limit=101) == []
    nested = "def outer():\n    def inner():\n" + "\n".join(f"        y = {i}" for i in range(3))
    assert long_functions(nested, limit=2) == [("outer", 5), ("outer.inner", 4)]
