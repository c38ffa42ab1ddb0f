"""Registry of block factories that scenario files refer to by ``type``.

A factory is a plain function with keyword parameters; its signature (with type
annotations) is the schema of the block's ``params`` table. A param whose value is a
table with a ``type`` key is itself built as a block (e.g. a controller's nominal
model), so ``kind`` for nested blocks is inferred from the parameter annotation or
given as ``kind`` in the table.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

import pydantic

KINDS = ("plant", "controller", "observer", "actuator", "reference", "disturbance", "sensor")

_REGISTRY: dict[str, dict[str, Callable]] = {k: {} for k in KINDS}
_MODELS: dict[tuple[str, str], type[pydantic.BaseModel]] = {}


class ScenarioError(ValueError):
    """A scenario config error; the message names the field, the value and the rule."""

    def __init__(self, field: str, value: Any, rule: str):
        self.field, self.value, self.rule = field, value, rule
        super().__init__(f"{field} = {value!r}: {rule}")


def register_block(kind: str, name: str) -> Callable[[Callable], Callable]:
    """Decorator: register ``factory`` as block type ``name`` of ``kind``."""
    if kind not in KINDS:
        raise ValueError(f"kind={kind!r}: must be one of {KINDS}")

    def deco(factory: Callable) -> Callable:
        if name in _REGISTRY[kind] and _REGISTRY[kind][name] is not factory:
            raise ValueError(f"{kind} type {name!r} is already registered")
        _REGISTRY[kind][name] = factory
        return factory

    return deco


def block_types(kind: str) -> list[str]:
    _load_builtin()
    return sorted(_REGISTRY[kind])


def _params_model(kind: str, name: str, factory: Callable) -> type[pydantic.BaseModel]:
    key = (kind, name)
    if key not in _MODELS:
        fields: dict[str, Any] = {}
        for p in inspect.signature(factory, eval_str=True).parameters.values():
            if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                continue
            ann = Any if p.annotation is inspect.Parameter.empty else p.annotation
            if _block_classes(ann):
                ann = Any  # checked by isinstance in build_block, never constructed by pydantic
            default = ... if p.default is inspect.Parameter.empty else p.default
            fields[p.name] = (ann, default)
        _MODELS[key] = pydantic.create_model(
            f"{kind}_{name}_params",
            __config__=pydantic.ConfigDict(extra="forbid", arbitrary_types_allowed=True, strict=False),
            **fields,
        )
    return _MODELS[key]


def _is_block_table(v: Any) -> bool:
    return isinstance(v, dict) and "type" in v


def build_block(kind: str, spec: dict, where: str) -> Any:
    """Build a block from ``{"type": ..., "params": {...}}``; errors name ``where``."""
    _load_builtin()
    if not isinstance(spec, dict):
        raise ScenarioError(where, spec, "must be a table with a 'type' key")
    unknown = set(spec) - {"type", "params", "kind"}
    if unknown:
        raise ScenarioError(f"{where}.{sorted(unknown)[0]}", spec[sorted(unknown)[0]], "unknown key (allowed: type, params, kind)")
    kind = spec.get("kind", kind)
    if kind not in KINDS:
        raise ScenarioError(f"{where}.kind", kind, f"must be one of {list(KINDS)}")
    name = spec.get("type")
    if not isinstance(name, str) or name not in _REGISTRY[kind]:
        raise ScenarioError(f"{where}.type", name, f"unknown {kind} type; known: {sorted(_REGISTRY[kind])}")
    params = spec.get("params", {})
    if not isinstance(params, dict):
        raise ScenarioError(f"{where}.params", params, "must be a table")
    factory = _REGISTRY[kind][name]
    built: dict[str, Any] = {}
    sig = inspect.signature(factory, eval_str=True).parameters
    for key, value in params.items():
        if _is_block_table(value):
            nested_kind = value.get("kind") or _kind_from_annotation(sig.get(key))
            built[key] = build_block(nested_kind, value, f"{where}.params.{key}")
        elif isinstance(value, list) and value and all(_is_block_table(v) for v in value):
            nested_kind = _kind_from_annotation(sig.get(key))
            built[key] = [build_block(v.get("kind") or nested_kind, v, f"{where}.params.{key}[{i}]") for i, v in enumerate(value)]
        else:
            built[key] = value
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
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"])
        raise ScenarioError(f"{where}.params.{loc}", err.get("input"), err["msg"]) from None
    kwargs = {k: getattr(validated, k) for k in model.model_fields}
    try:
        return factory(**kwargs)
    except ScenarioError:
        raise
    except Exception as exc:  # a factory's own validation: report it as a config error
        raise ScenarioError(f"{where}.params", params, f"{type(exc).__name__}: {exc}") from None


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


_LOADED = False


def _load_builtin() -> None:
    global _LOADED
    if not _LOADED:
        _LOADED = True
        from . import builtin  # noqa: F401
        from .. import papers  # noqa: F401  (paper modules register their blocks)
