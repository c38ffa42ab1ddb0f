"""Code shape the project keeps (issue 26): no function of the package is over 100 lines."""

from __future__ import annotations

import ast
from pathlib import Path

import timebound

LIMIT = 100


def _long_functions(tree: ast.AST, limit: int = LIMIT) -> list[tuple[str, int]]:
    return [(n.name, n.end_lineno - n.lineno + 1) for n in ast.walk(tree)
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.end_lineno - n.lineno + 1 > limit]


def test_no_function_is_over_100_lines():
    root = Path(timebound.__file__).parent
    long = {f"{p.relative_to(root)}:{name}": n for p in sorted(root.rglob("*.py")) for name, n in _long_functions(ast.parse(p.read_text()))}
    assert not long, long


def test_the_check_counts_lines_of_a_function():
    body = "\n".join(f"    x{i} = {i}" for i in range(LIMIT))
    assert _long_functions(ast.parse(f"def f():\n{body}\n")) == [("f", LIMIT + 1)]
    assert _long_functions(ast.parse("def g():\n    pass\n")) == []
