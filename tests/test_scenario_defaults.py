"""A scenario factory takes its defaults from the constructor it calls (issue: one source of truth).

Static check (``ast`` + ``inspect``) of :mod:`timebound.scenarios.builtin`: a factory parameter
whose default is written as a literal, while a constructor the factory calls has a parameter of
the same name with a default, is a copy. An equal copy fails (it must read
``default_of(Constructor, "name")``); a different value is a deliberate override and must be
listed in ``OVERRIDES`` with its reason. ``None`` (nothing given) is not a copied value.
"""

from __future__ import annotations

import ast
import inspect

import pytest

from timebound.scenarios import builtin

OVERRIDES = {
    ("_panda", "armature"): "a scalar 0.0 broadcast to 7 joints; the constructor's None means the same",
    ("_fxtesdo_manipulator", "strict"): "a scenario file checks the ESO gain condition strictly",
}
NOT_BLOCKS = {"float", "int", "len", "tuple", "list", "dict", "str", "isinstance", "any", "all", "min", "max",
              "ValueError", "TypeError", "ratio", "default_of"}


def _called_blocks(fn: ast.FunctionDef) -> list:
    found = []
    for call in (n for n in ast.walk(fn) if isinstance(n, ast.Call)):
        expr = ast.unparse(call.func)
        if expr in NOT_BLOCKS or expr.startswith(("np.", "jnp.", "math.", "jax.", "_")):
            continue
        try:
            obj = eval(expr, vars(builtin))  # a name or attribute path of the module's namespace
            inspect.signature(obj)
        except (NameError, AttributeError, TypeError, ValueError, SyntaxError):
            continue
        found.append(obj)
    return found


def _literal_defaults(fn: ast.FunctionDef) -> dict[str, ast.expr]:
    a = fn.args
    positional = a.posonlyargs + a.args
    pairs = list(zip(positional[len(positional) - len(a.defaults):], a.defaults))
    pairs += [(arg, d) for arg, d in zip(a.kwonlyargs, a.kw_defaults) if d is not None]
    return {arg.arg: d for arg, d in pairs
            if isinstance(d, (ast.Constant, ast.Tuple, ast.List, ast.UnaryOp)) and not (isinstance(d, ast.Constant) and d.value is None)}


def _copies() -> tuple[list[tuple[str, str, object]], list[tuple[str, str]]]:
    tree = ast.parse(inspect.getsource(builtin))
    equal, differing = [], []
    for fn in (n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name.startswith("_")):
        factory = getattr(builtin, fn.name)
        for name in _literal_defaults(fn):
            mine = inspect.signature(factory).parameters[name].default
            for block in _called_blocks(fn):
                theirs = inspect.signature(block).parameters.get(name)
                if theirs is None or theirs.default is inspect.Parameter.empty:
                    continue
                if type(mine) is type(theirs.default) and mine == theirs.default:
                    equal.append((fn.name, name, mine))
                else:
                    differing.append((fn.name, name))
                break
    return equal, differing


def test_no_factory_copies_a_constructor_default():
    equal, _ = _copies()
    assert equal == [], f"defaults copied from the constructor (use default_of): {equal}"


def test_every_override_is_listed_with_its_reason():
    _, differing = _copies()
    assert set(differing) == set(OVERRIDES), set(differing) ^ set(OVERRIDES)


def test_the_check_finds_a_copy():
    """The check itself: a factory written with a copied default is reported."""
    src = "def _f(k1, alpha=0.6):\n    return FTSC(None, k1, k1, alpha)\n"
    fn = ast.parse(src).body[0]
    assert list(_literal_defaults(fn)) == ["alpha"]
    assert builtin.FTSC in _called_blocks(fn)
    assert inspect.signature(builtin.FTSC).parameters["alpha"].default == 0.6


@pytest.mark.parametrize("factory, name, block", [
    ("_two_link_arm", "g", builtin.TwoLinkArm),
    ("_ftdo", "lambda3", builtin.FTDO),
])
def test_a_factory_default_is_the_constructors(factory, name, block):
    assert inspect.signature(getattr(builtin, factory)).parameters[name].default == inspect.signature(block).parameters[name].default
