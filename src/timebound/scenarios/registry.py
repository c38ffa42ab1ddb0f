"""The block catalogue: the block factories that scenario files refer to by ``type``.

A factory is a plain function with keyword parameters; its signature (with type
annotations) is the schema of the block's ``params`` table. A param whose value is a
table with a ``type`` key is itself built as a block (e.g. a controller's nominal
model), so ``kind`` for nested blocks is inferred from the parameter annotation or
given as ``kind`` in the table.

The catalogue is explicit:

* the built-in types are listed in one place, :data:`timebound.scenarios.builtin.BUILTIN_BLOCKS`;
* user types are added with :func:`register_block` (a decorator), in a module that is
  imported by the user's code, by ``--plugin MODULE`` on the command line, by a scenario
  file's top-level ``plugins = ["module"]`` (:func:`load_plugins`), or by an installed
  package through the ``timebound.blocks`` entry-point group, loaded when the catalogue is
  first used (:func:`load_entry_points`). Nothing registers itself by being imported
  inside the package.

What is registered lives in one :class:`BlockCatalogue` object (the user types, whether the
entry points were loaded, and the params models made from the factories' signatures): the
process's, made on first use, or the one of an enclosing :func:`use_block_catalogue` block
(a test takes a fresh one, so that what it registers does not outlive it).
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.metadata
import importlib.util
import inspect
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pydantic

from .._swappable import Swappable
from .builtin import BUILTIN_BLOCKS

__all__ = [
    "KINDS",
    "BlockCatalogue",
    "block_catalogue",
    "use_block_catalogue",
    "ENTRY_POINT_GROUP",
    "ScenarioError",
    "PluginError",
    "register_block",
    "block_types",
    "block_factory",
    "build_block",
    "load_plugin",
    "load_plugins",
    "load_entry_points",
]

KINDS = ("plant", "controller", "observer", "actuator", "reference", "disturbance", "sensor")
#: the entry-point group of installed packages that add block types
ENTRY_POINT_GROUP = "timebound.blocks"



class BlockCatalogue:
    """The block types registered on top of the built-in ones, and what is derived from them.

    ``user``: per kind, the user factories by type name (:func:`register_block`);
    ``entry_points_loaded``: whether the ``timebound.blocks`` entry points were loaded into it;
    ``models``: the pydantic params model of each factory used so far (its signature as a
    schema), made once per factory.
    """

    def __init__(self) -> None:
        self.user: dict[str, dict[str, Callable]] = {k: {} for k in KINDS}
        self.models: dict[tuple[str, str, Callable], type[pydantic.BaseModel]] = {}
        self.entry_points_loaded = False


_HOLDER = Swappable(BlockCatalogue)  # the process's catalogue, made on first use


def block_catalogue() -> BlockCatalogue:
    """The catalogue in use: the one of the innermost :func:`use_block_catalogue` block, else
    the process's."""
    return _HOLDER.get()


def use_block_catalogue(catalogue: BlockCatalogue) -> contextlib.AbstractContextManager[BlockCatalogue]:
    """Register into and build from ``catalogue`` inside the ``with`` block.

    A plugin module is imported once per process: one imported before the block keeps its
    types in the catalogue it registered into, and is not imported again for this one."""
    return _HOLDER.use(catalogue, name="use_block_catalogue")

if set(BUILTIN_BLOCKS) != set(KINDS):
    raise ImportError(f"BUILTIN_BLOCKS lists kinds {sorted(BUILTIN_BLOCKS)}, must list {sorted(KINDS)}")


class ScenarioError(ValueError):
    """A scenario config error; the message names the field, the value and the rule."""

    def __init__(self, field: str, value: Any, rule: str):
        self.field, self.value, self.rule = field, value, rule
        super().__init__(f"{field} = {value!r}: {rule}")


class PluginError(ScenarioError):
    """A plugin module, or an entry point of ``timebound.blocks``, that cannot be loaded."""


class Shown:
    """A stand-in for a value in an error message: its repr is ``text`` (e.g. ``(not given)``
    for a missing field, or a short summary of a table, so that a message never prints a
    whole parsed file or a built block's repr as the value)."""

    def __init__(self, text: str):
        self.text = text

    def __repr__(self) -> str:
        return self.text

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Shown) and other.text == self.text

    def __hash__(self) -> int:
        return hash(self.text)


#: the value an error shows for a required field that is not given
NOT_GIVEN = Shown("(not given)")


def suggest(name: Any, options: Iterable[str]) -> str:
    """``" (did you mean 'kp'?)"`` for the closest of ``options`` to ``name`` (difflib), or ``""``."""
    if not isinstance(name, str):
        return ""
    import difflib

    close = difflib.get_close_matches(name, sorted(set(options)), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def shown_value(value: Any, limit: int = 200) -> Any:
    """A value for an error message: itself when short; a table as the list of its keys; else
    its repr cut to ``limit`` characters (a :class:`Shown`)."""
    if isinstance(value, dict):
        keys = ", ".join(map(str, value))
        return Shown(f"(a table with keys {keys})"[:limit] if value else "(an empty table)")
    text = repr(value)
    return value if len(text) <= limit else Shown(text[:limit] + "...")


def register_block(kind: str, name: str) -> Callable[[Callable], Callable]:
    """Decorator: add ``factory`` to the catalogue as block type ``name`` of ``kind``.

    Arguments:
        kind: one of :data:`KINDS`.
        name: the ``type`` a scenario file gives; must not be a built-in type of ``kind``
            nor a type that another factory registered.

    Returns:
        the decorator, which returns the factory unchanged. Registering the same function
        again (same module and qualified name, e.g. after a module reload) replaces it.
    """
    if kind not in KINDS:
        raise ValueError(f"register_block kind={kind!r}: must be one of {KINDS}")
    if not (isinstance(name, str) and name):
        raise ValueError(f"register_block name={name!r}: must be a non-empty string")
    if name in BUILTIN_BLOCKS[kind]:
        raise ValueError(f"register_block name={name!r}: is a built-in {kind} type; choose another name")

    def deco(factory: Callable) -> Callable:
        if not callable(factory):
            raise TypeError(f"register_block({kind!r}, {name!r}): {factory!r} is not callable")
        user = block_catalogue().user[kind]
        old = user.get(name)
        if old is not None and old is not factory and _origin(old) != _origin(factory):
            raise ValueError(f"{kind} type {name!r} is already registered by {_origin(old)}")
        user[name] = factory
        return factory

    return deco


def _origin(factory: Callable) -> str:
    return f"{getattr(factory, '__module__', '?')}.{getattr(factory, '__qualname__', repr(factory))}"


def _catalogue(kind: str) -> dict[str, Callable]:
    load_entry_points()
    return {**BUILTIN_BLOCKS[kind], **block_catalogue().user[kind]}


def block_types(kind: str) -> list[str]:
    """The type names of ``kind`` (built-in and user), sorted."""
    if kind not in KINDS:
        raise ValueError(f"kind={kind!r}: must be one of {KINDS}")
    return sorted(_catalogue(kind))


def block_factory(kind: str, name: str) -> Callable:
    """The factory of block type ``name`` of ``kind`` (its signature is the params schema)."""
    if kind not in KINDS:
        raise ValueError(f"kind={kind!r}: must be one of {KINDS}")
    cat = _catalogue(kind)
    if name not in cat:
        raise KeyError(f"unknown {kind} type {name!r}; known: {sorted(cat)}")
    return cat[name]


# ----------------------------------------------------------------------------- plugins
def load_plugin(module: str, *, search: str | Path | None = None, where: str = "--plugin") -> ModuleType:
    """Import a plugin module, whose :func:`register_block` factories then join the catalogue.

    Arguments:
        module: an importable module name (``my_blocks``, ``pkg.blocks``), or the path of a
            ``.py`` file. A name is looked for first in ``search`` and then on ``sys.path``.
        search: the folder searched first for a module name and against which a relative
            file path is taken (default: the current directory, as ``python -m`` does; a
            scenario file's own folder for its ``plugins`` key).
        where: the field an error names (``--plugin``, ``plugins[0]``).

    Returns:
        the imported module (imported once; later calls return the same module).

    Raises:
        PluginError: naming the module and the cause, when it cannot be found or
            importing it raises.
    """
    if not (isinstance(module, str) and module.strip()):
        raise PluginError(where, module, "must be a module name or the path of a .py file")
    base = Path(search) if search is not None else Path.cwd()
    if module.endswith(".py") or "/" in module or "\\" in module:
        path = (Path(module) if Path(module).is_absolute() else base / module).resolve()
        if not path.is_file():
            raise PluginError(where, module, f"no such plugin file ({path})")
        name = path.stem
        known = sys.modules.get(name)
        if known is not None and getattr(known, "__file__", None) == str(path):
            return known
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        try:
            spec.loader.exec_module(mod)
        except (Exception, SystemExit) as exc:  # a plugin that calls sys.exit() must not end the process silently
            del sys.modules[name]
            raise PluginError(where, module, f"importing the plugin file raised {type(exc).__name__}: {exc}") from exc
        return mod
    first = str(base.resolve())
    sys.path.insert(0, first)
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name is not None and (module == exc.name or module.startswith(exc.name + ".")):
            raise PluginError(where, module, f"no module named {exc.name!r} (searched {first}, then sys.path)") from None
        raise PluginError(where, module, f"importing the plugin raised ModuleNotFoundError: {exc}") from exc
    except (Exception, SystemExit) as exc:  # sys.exit() in a plugin: an error, not a silent exit
        raise PluginError(where, module, f"importing the plugin raised {type(exc).__name__}: {exc}") from exc
    finally:
        sys.path.remove(first)


def load_plugins(modules: Iterable[str], *, search: str | Path | None = None, where: str = "plugins") -> list[ModuleType]:
    """:func:`load_plugin` for each module, in order; an error names ``where[i]``."""
    return [load_plugin(m, search=search, where=f"{where}[{i}]") for i, m in enumerate(modules)]


def load_entry_points(*, force: bool = False) -> list[str]:
    """Load the ``timebound.blocks`` entry points of the installed packages (once; ``force``
    loads them again, e.g. after installing a package into a running session).

    Each entry point names a module whose :func:`register_block` factories register when it
    is imported (``my_blocks = "my_package.blocks"``), or a function that is called once with
    no arguments (``my_blocks = "my_package.blocks:register"``). Called on the first use of
    the catalogue. A failing entry point raises :class:`PluginError` (naming the entry point
    and its distribution), and is tried again on the next use: the catalogue is never left
    half-filled without an error.

    Returns:
        the names of the entry points this call loaded (empty once they are loaded).
    """
    catalogue = block_catalogue()
    if catalogue.entry_points_loaded and not force:
        return []
    catalogue.entry_points_loaded = False
    names = []
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        dist = getattr(getattr(ep, "dist", None), "name", None) or "?"
        what = f"entry point {ep.name} = {ep.value!r} of group {ENTRY_POINT_GROUP} (distribution {dist})"
        try:
            obj = ep.load()
            if not isinstance(obj, ModuleType):
                if not callable(obj):
                    raise TypeError(f"{obj!r} is neither a module nor a callable")
                obj()
        except (Exception, SystemExit) as exc:
            raise PluginError(ENTRY_POINT_GROUP, ep.value, f"{what} failed: {type(exc).__name__}: {exc}") from exc
        names.append(ep.name)
    catalogue.entry_points_loaded = True
    return names


# ----------------------------------------------------------------------------- building
def _params_model(kind: str, name: str, factory: Callable) -> type[pydantic.BaseModel]:
    key, models = (kind, name, factory), block_catalogue().models
    if key not in models:
        fields: dict[str, Any] = {}
        for p in inspect.signature(factory, eval_str=True).parameters.values():
            if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                continue
            ann = Any if p.annotation is inspect.Parameter.empty else p.annotation
            if _block_classes(ann):
                ann = Any  # checked by isinstance in build_block, never constructed by pydantic
            default = ... if p.default is inspect.Parameter.empty else p.default
            fields[p.name] = (ann, default)
        models[key] = pydantic.create_model(
            f"{kind}_{name}_params",
            __config__=pydantic.ConfigDict(extra="forbid", arbitrary_types_allowed=True, strict=True),
            **fields,
        )
    return models[key]


def to_builtin(x: Any) -> Any:
    """NumPy scalars and arrays as Python numbers and lists (for the Python API: a scenario
    given as a mapping may hold ``np.float64(0.1)`` or ``np.int64(10)``); other values as is."""
    if isinstance(x, dict):
        return {k: to_builtin(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_builtin(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


def _is_block_table(v: Any) -> bool:
    return isinstance(v, dict) and "type" in v


def build_block(kind: str, spec: dict, where: str) -> Any:
    """Build a block from ``{"type": ..., "params": {...}}``; errors name ``where``."""
    if not isinstance(spec, dict):
        raise ScenarioError(where, spec, "must be a table with a 'type' key")
    unknown = set(spec) - {"type", "params", "kind"}
    if unknown:
        key = sorted(unknown)[0]
        raise ScenarioError(f"{where}.{key}", shown_value(spec[key]), f"unknown key{suggest(key, ('type', 'params', 'kind'))}; allowed: type, params, kind")
    kind = spec.get("kind", kind)
    if kind not in KINDS:
        raise ScenarioError(f"{where}.kind", kind, f"must be one of {list(KINDS)}")
    name = spec.get("type")
    catalogue = _catalogue(kind)
    if not isinstance(name, str) or name not in catalogue:
        raise ScenarioError(
            f"{where}.type", name,
            f"unknown {kind} type{suggest(name, catalogue)}; known: {sorted(catalogue)} (a type of your own: register_block and --plugin)",
        )
    params = spec.get("params", {})
    if not isinstance(params, dict):
        raise ScenarioError(f"{where}.params", params, "must be a table")
    factory = catalogue[name]
    built: dict[str, Any] = {}
    sig = inspect.signature(factory, eval_str=True).parameters
    accepted = [p.name for p in sig.values() if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
    what = f"of {kind} type {name!r}"
    listing = f"its parameters: {', '.join(sorted(accepted)) or 'none'}"
    if not any(p.kind is p.VAR_KEYWORD for p in sig.values()):
        for key in params:  # a misspelt name is reported as itself, before the "missing" one it leaves
            if key not in sig:
                raise ScenarioError(f"{where}.params.{key}", shown_value(params[key]), f"not a parameter {what}{suggest(key, accepted)}; {listing}")
    for key, value in params.items():
        if _is_block_table(value):
            nested_kind = value.get("kind") or _kind_from_annotation(sig.get(key))
            built[key] = build_block(nested_kind, value, f"{where}.params.{key}")
        elif isinstance(value, list) and value and all(_is_block_table(v) for v in value):
            nested_kind = _kind_from_annotation(sig.get(key))
            built[key] = [build_block(v.get("kind") or nested_kind, v, f"{where}.params.{key}[{i}]") for i, v in enumerate(value)]
        else:
            built[key] = to_builtin(value)  # numpy scalars from the Python API; files are validated strictly
    for key, value in built.items():
        classes = _block_classes(sig[key].annotation) if key in sig else ()
        if classes and not isinstance(value, classes) and not (value is None and _allows_none(sig[key].annotation)):
            items = value if isinstance(value, list) and _is_list_annotation(sig[key].annotation) else [value]
            if not all(isinstance(v, classes) for v in items):
                want = " or ".join(c.__name__ for c in classes)
                raise ScenarioError(f"{where}.params.{key}", params.get(key), f"must be a table with a 'type' key building a {want}")
    model = _params_model(kind, name, factory)
    try:
        validated = model.model_validate(built)
    except pydantic.ValidationError as exc:
        field, value, rule = validation_error(exc, model)
        if value is NOT_GIVEN:
            rule = f"{rule}: a required parameter {what}; {listing}"
        raise ScenarioError(f"{where}.params.{field}", value, rule) from None
    kwargs = {k: getattr(validated, k) for k in model.model_fields}
    try:
        block = factory(**kwargs)
    except ScenarioError:
        raise
    except Exception as exc:  # a factory's own validation: report it as a config error
        field, value, rule = _factory_error(str(exc), params)
        if field is not None:
            raise ScenarioError(f"{where}.params.{field}", value, rule) from None
        raise ScenarioError(f"{where}.params", params, f"{type(exc).__name__}: {exc}") from None
    base = _kind_base(kind)
    if not isinstance(block, base):
        raise ScenarioError(f"{where}.type", name, f"the factory of {kind} type {name!r} returned a {type(block).__name__}, "
                                                   f"not an instance of {base.__name__} (a registered factory must return the block)")
    return block


def _kind_base(kind: str) -> type:
    """The abstract class every block of ``kind`` derives from."""
    from ..actuators import AbstractActuator
    from ..controllers.base import AbstractController
    from ..observers.base import AbstractObserver
    from ..plants.base import AbstractPlant
    from ..sensors import AbstractSensor
    from ..signals import AbstractDisturbance, AbstractReference

    return {"plant": AbstractPlant, "controller": AbstractController, "observer": AbstractObserver, "actuator": AbstractActuator,
            "reference": AbstractReference, "disturbance": AbstractDisturbance, "sensor": AbstractSensor}[kind]


def validation_error(exc: pydantic.ValidationError, model: type[pydantic.BaseModel] | None = None) -> tuple[str, Any, str]:
    """The first error of a pydantic validation as ``(field, value, rule)``: a missing field
    shows :data:`NOT_GIVEN` (not the table it is missing from), an unknown key is named with
    the closest accepted key of ``model`` at that place, a wrong choice with the closest
    choice, and a long value is cut (:func:`shown_value`)."""
    errors = exc.errors()
    err = errors[0]
    member = next((i for i, p in enumerate(err["loc"]) if isinstance(p, str) and _UNION_MEMBER.match(p)), None)
    if member is not None:  # a union: the member that got furthest into the value says most
        prefix = tuple(err["loc"][:member])
        err = max((e for e in errors if tuple(e["loc"][:member]) == prefix), key=lambda e: len(e["loc"]))
    loc = tuple(err["loc"])
    field = shown_field(loc)
    kind, msg, value = err["type"], err["msg"].removeprefix("Value error, "), err.get("input")
    if kind == "missing":
        return field, NOT_GIVEN, msg
    if kind == "extra_forbidden":
        names = _model_fields_at(model, loc[:-1]) if model is not None else []
        allowed = f"; allowed: {', '.join(names)}" if names else ""
        return field, shown_value(value), f"unknown key{suggest(loc[-1], names)}{allowed}"
    if kind == "literal_error" and isinstance(value, str):
        import re

        choices = re.findall(r"'([^']*)'", str((err.get("ctx") or {}).get("expected", "")))
        return field, value, f"{msg}{suggest(value, choices)}"
    return field, shown_value(value), msg


_UNION_MEMBER = __import__("re").compile(r"^(float|int|str|bool|none|constrained-[a-z]+|[a-z-]+\[.*\])$")


def shown_field(loc: tuple) -> str:
    """The dotted field name of a pydantic error location, without the union members pydantic
    names in it (``disturbance.amplitude.float`` -> ``disturbance.amplitude``)."""
    parts = [str(p) for p in loc if not (isinstance(p, str) and _UNION_MEMBER.match(p))]
    return ".".join(parts) or "<root>"


def _model_fields_at(model: Any, loc: tuple) -> list[str]:
    """The field names of the pydantic model found by following ``loc`` (field names, list
    indices, discriminator tags) from ``model``; ``[]`` where the path leads elsewhere."""
    import typing

    def unwrap(t: Any, tag: Any = None) -> list[Any]:
        origin = typing.get_origin(t)
        if origin is typing.Annotated:
            return unwrap(typing.get_args(t)[0], tag)
        if origin in (typing.Union, __import__("types").UnionType):
            return [m for a in typing.get_args(t) for m in unwrap(a, tag)]
        return [t]

    current: list[Any] = [model]
    for part in loc:
        nxt: list[Any] = []
        for t in current:
            for m in unwrap(t):
                if isinstance(part, int) and typing.get_origin(m) in (list, tuple):
                    nxt += [typing.get_args(m)[0]]
                elif isinstance(m, type) and issubclass(m, pydantic.BaseModel) and part in m.model_fields:
                    nxt.append(m.model_fields[part].annotation)
                elif isinstance(m, type) and issubclass(m, pydantic.BaseModel) and isinstance(part, str):
                    tags = [f for f in m.model_fields.values() if typing.get_origin(f.annotation) is typing.Literal]
                    if any(part in typing.get_args(f.annotation) for f in tags):
                        nxt.append(m)  # a discriminated union's member, named by its tag
        current = nxt
    for t in current:
        for m in unwrap(t):
            if isinstance(m, type) and issubclass(m, pydantic.BaseModel):
                return sorted(m.model_fields)
    return []


def _factory_error(msg: str, params: dict) -> tuple[str | None, Any, str]:
    """A block's ``"Cls.field=value: rule"`` / ``"field=value: rule"`` message as (field, value, rule)
    when ``field`` is one of the given params, else ``(None, None, msg)``."""
    import re

    m = re.match(r"^(?:[A-Za-z_]\w*\.)?([A-Za-z_]\w*)\s*=.*?: (.+)$", msg, re.S)
    if m and m.group(1) in params:
        return m.group(1), params[m.group(1)], m.group(2)
    return None, None, msg


def _block_classes(ann: Any) -> tuple[type, ...]:
    """Equinox block classes named by an annotation (``X``, ``X | None``, ``list[X]``)."""
    import typing

    import equinox as eqx

    if isinstance(ann, type):
        return (ann,) if issubclass(ann, eqx.Module) else ()
    out: tuple[type, ...] = ()
    for arg in typing.get_args(ann):
        out += _block_classes(arg)
    return out


def _allows_none(ann: Any) -> bool:
    import typing

    return type(None) in typing.get_args(ann)


def _is_list_annotation(ann: Any) -> bool:
    import typing

    return typing.get_origin(ann) in (list, tuple)


def _kind_from_annotation(param: inspect.Parameter | None) -> str:
    if param is None or param.annotation is inspect.Parameter.empty:
        return "plant"
    text = str(param.annotation).lower()
    for kind in KINDS:
        if kind in text:
            return kind
    return "plant"
