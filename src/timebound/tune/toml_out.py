"""A small TOML writer for scenario data (tables, arrays of tables, inline tables, strings,
numbers, booleans; ``None`` values are left out, as TOML has no null)."""

from __future__ import annotations

import json
import math
import re
from typing import Any

__all__ = ["dumps"]

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k, ensure_ascii=False)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v if x is not None) + "]"
    if isinstance(v, dict):
        items = [f"{_key(k)} = {_value(x)}" for k, x in v.items() if x is not None]
        return "{ " + ", ".join(items) + " }" if items else "{}"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as TOML")


def _is_table_list(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def dumps(data: dict) -> str:
    """``data`` as TOML: scalars and arrays first, then one ``[table]`` per mapping (its
    nested mappings inline) and one ``[[table]]`` per entry of an array of mappings."""
    lines: list[str] = []
    tables, lists = [], []
    for k, v in data.items():
        if v is None:
            continue
        if isinstance(v, dict):
            tables.append((k, v))
        elif _is_table_list(v):
            lists.append((k, v))
        else:
            lines.append(f"{_key(k)} = {_value(v)}")
    for k, v in tables:
        lines += ["", f"[{_key(k)}]"]
        lines += [f"{_key(kk)} = {_value(vv)}" for kk, vv in v.items() if vv is not None]
    for k, v in lists:
        for entry in v:
            lines += ["", f"[[{_key(k)}]]"]
            lines += [f"{_key(kk)} = {_value(vv)}" for kk, vv in entry.items() if vv is not None]
    return "\n".join(lines) + "\n"
