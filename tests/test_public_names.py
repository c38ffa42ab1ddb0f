"""Tests use the package's public names only (issue: a traced loop is a value).

Static check (``ast``) of every test module: no ``import timebound.x._y``, no
``from timebound.x._y import ...``, no ``from timebound.x import _y``, and no ``m._name`` on a
name bound to a timebound module. A private name a test needs is a sign that the package's
public surface lacks something; make it public instead of reaching in.
"""

from __future__ import annotations

import ast
from pathlib import Path

TESTS = Path(__file__).parent


def _private(dotted: str) -> bool:
    return any(part.startswith("_") and not part.startswith("__") for part in dotted.split("."))


def private_uses(source: str) -> list[str]:
    """The private timebound names ``source`` imports or reaches, as ``"line: what"``."""
    tree = ast.parse(source)
    found, modules = [], set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "timebound":
                    if _private(alias.name):
                        found.append(f"{node.lineno}: import {alias.name}")
                    modules.add(alias.asname or alias.name.split(".")[0])
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "timebound":
            if _private(node.module):
                found.append(f"{node.lineno}: from {node.module}")
            for alias in node.names:
                if _private(alias.name):
                    found.append(f"{node.lineno}: from {node.module} import {alias.name}")
                modules.add(alias.asname or alias.name)
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in modules
                and _private(node.attr)):
            found.append(f"{node.lineno}: {node.value.id}.{node.attr}")
    return found


def test_no_test_uses_a_private_name():
    offenders = {p.name: uses for p in sorted(TESTS.rglob("*.py")) if (uses := private_uses(p.read_text()))}
    assert offenders == {}, offenders


def test_the_check_finds_each_kind_of_private_use():
    source = (
        "import timebound.sim._leaves\n"
        "from timebound.sim._memory import check_output\n"
        "from timebound.verify.falsify import _Candidates\n"
        "from timebound.sim import native\n"
        "native._toolchain()\n"
        "native.__name__\n"
    )
    assert [u.split(":")[0] for u in private_uses(source)] == ["1", "2", "3", "5"]
