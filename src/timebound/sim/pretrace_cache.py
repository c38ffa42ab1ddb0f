"""Pre-trace cache of the native backend: a rerun finds its compiled library without tracing.

Why: the library cache of :mod:`timebound.sim.native` is keyed by the traced program
(:func:`~timebound.sim.native.program_key`), so finding a library means tracing the closed
loop first, which costs seconds per program (about 2 s for a two-link arm, 8 s for the Panda)
and made up most of a warm rerun of ``make reproduce``.

How: everything that determines the traced program is hashed without tracing it (the
*pre-trace key*):

* the closed loop's pytree: the treedef walked node by node (class identities as
  ``module.qualname``, static fields and every other baked-in value by value, exactly), the
  shape and dtype of every array leaf (their values are run-time inputs of the program,
  see :class:`~timebound.sim.native.NativeProgram`), and the exact value of every
  non-array leaf (a Python float or int is compiled in as a constant);
* the :class:`~timebound.sim.SimConfig`, the program options (batch, per-lane parameters);
* the source that is traced: every ``.py`` file of the ``timebound`` package, the source file
  of every class and function found in the loop (and of their base classes), and every module
  loaded from outside the Python installation (the user's scripts and their helper modules);
* the versions of Python, JAX, jaxlib, Equinox and NumPy, the JAX settings that change a trace
  (x64, matmul precision, dtype and rank promotion), the C compiler (``$CC``) and the machine.

Anything the key cannot describe exactly (a lambda's closure holding an object of unknown
kind, a class defined at the interactive prompt, a tracer) makes the program uncacheable: it
is traced as before. The entry ``tb_pre_<key>.pkl`` next to the libraries holds the program
key and what :class:`~timebound.sim.native.NativeProgram` needs to run without its jaxprs
(carry and record layouts and tree definitions, flags); it is written atomically, read only
when the library it names is on disk, and checked against the live loop (parameter count and
shapes). If the program must be translated after all (its library is gone), it is traced then
and an entry whose traced key differs is replaced, so a stale entry cannot give a wrong result.

Set ``TIMEBOUND_TRACE_CACHE=0`` to turn it off (every program is traced; the library cache
keyed by the traced program still applies), or pass ``pretrace=False`` to a
:class:`~timebound.sim.ProgramCache`. Every memo of this module (file digests, which modules
are the user's) belongs to the :class:`~timebound.sim.ProgramCache` in use.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import hashlib
import json
import os
import pickle
import platform
import sys
import tempfile
import time
import types
from pathlib import Path

import equinox as eqx
import jax
import numpy as np

from ._cache import ENV_PRETRACE, program_cache

__all__ = ["enabled", "pretrace_key", "restore", "remember", "library_c_init", "cached_value", "Uncacheable", "ENV", "IMPORTED_AT", "user_module_files", "cache_dir"]

ENV = ENV_PRETRACE
_FORMAT = 3  # 3: an entry is one ProgramLayout
_PACKAGE = Path(__file__).resolve().parents[1]


def cache_dir() -> Path:
    """Where compiled programs (and their pre-trace entries) are kept: the directory of the
    :class:`~timebound.sim.ProgramCache` in use."""
    return program_cache().directory


def enabled() -> bool:
    """Whether the pre-trace cache of the :class:`~timebound.sim.ProgramCache` in use is on."""
    return program_cache().pretrace


class Uncacheable(Exception):
    """The loop holds something the pre-trace key cannot describe exactly."""


# ---------------------------------------------------------------- source files
def _digest(path: str) -> str:
    """The file's SHA-256, hashed once per cache (process). The code traced is the code
    loaded, so a file modified after the cache started (or while it is used) makes the
    program uncacheable: its loaded code may not be the code on disk."""
    cache = program_cache()
    st = os.stat(path)
    stamp = (st.st_mtime_ns, st.st_size, st.st_ino)
    hit = cache.digests.get(path)
    if hit is not None:
        if hit[0] != stamp:
            raise Uncacheable(f"{path} changed while this process ran")
        return hit[1]
    if st.st_mtime >= IMPORTED_AT - 1.0:
        raise Uncacheable(f"{path} was modified after this process started")
    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    cache.digests[path] = (stamp, digest)
    return digest


IMPORTED_AT = time.time()  # when this package was imported: older than any code it loaded since


def _user_file(f: str) -> str | None:
    cache = program_cache()
    if f not in cache.user_files:
        roots, pkg = cache.installation_roots(), str(_PACKAGE) + os.sep
        p = os.path.realpath(f)
        user = f.endswith(".py") and not (os.path.abspath(f).startswith(roots) or p.startswith(roots) or p.startswith(pkg))
        cache.user_files[f] = p if user else None
    return cache.user_files[f]


def user_module_files() -> set[str]:
    """Source files of the loaded modules that are neither the Python installation's (stdlib,
    site-packages) nor this package's (hashed whole): the user's scripts and helpers."""
    out = set()
    for mod in list(sys.modules.values()):
        f = getattr(mod, "__file__", None)
        if isinstance(f, str):
            p = _user_file(f)
            if p is not None and os.path.isfile(p):
                out.add(p)
    return out


def _source_of(obj, files: set[str]) -> None:
    """Add the source file of the module that defines ``obj`` (a class: of it and its bases)."""
    objs = obj.__mro__ if isinstance(obj, type) else (obj,)
    for o in objs:
        mod = sys.modules.get(getattr(o, "__module__", None) or "")
        if mod is None:
            raise Uncacheable(f"{o!r}: its module is not loaded")
        if mod.__name__ in ("builtins", "__main__") and getattr(mod, "__file__", None) is None:
            if mod.__name__ == "__main__":
                raise Uncacheable(f"{o!r} is defined at the interactive prompt (no source file)")
            continue
        f = getattr(mod, "__file__", None)
        if f is None:  # a built-in extension module: its version is the interpreter's
            continue
        files.add(os.path.realpath(f))


# ---------------------------------------------------------------- exact descriptions
def _importable(obj) -> tuple[str, str] | None:
    """``(module, qualname)`` if ``obj`` is reachable by that name (a module-level class or
    function), else ``None``."""
    mod_name, qual = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if not isinstance(mod_name, str) or not isinstance(qual, str) or "<" in qual:
        return None
    target = sys.modules.get(mod_name)
    for part in qual.split("."):
        target = getattr(target, part, None)
        if target is None:
            return None
    return (mod_name, qual) if target is obj else None


def _code(code: types.CodeType, files: set[str], seen: set[int]):
    consts = tuple(_code(c, files, seen) if isinstance(c, types.CodeType) else _describe(c, files, seen) for c in code.co_consts)
    return ("code", code.co_name, code.co_code, consts, code.co_names, code.co_varnames, code.co_freevars, code.co_argcount, code.co_kwonlyargcount, code.co_flags)


def _describe(obj, files: set[str], seen: set[int]):
    """An exact, process-independent description of ``obj`` (raises :class:`Uncacheable`)."""
    if obj is None or isinstance(obj, (bool, int, str, bytes)):
        return (type(obj).__name__, obj)
    if isinstance(obj, float):
        return ("float", obj.hex())
    if isinstance(obj, complex):
        return ("complex", obj.real.hex(), obj.imag.hex())
    if isinstance(obj, jax.core.Tracer):
        raise Uncacheable("the loop holds a JAX tracer")
    if isinstance(obj, (np.ndarray, np.generic, jax.Array)):  # a baked-in constant: its bytes
        a = np.asarray(obj)
        if a.dtype == object:
            raise Uncacheable("object array")
        return ("array", a.shape, a.dtype.str, hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest())
    if isinstance(obj, np.dtype):
        return ("dtype", obj.str)
    if obj is Ellipsis:
        return ("ellipsis",)
    if type(obj).__name__ == "_Missing" and type(obj).__module__.startswith("equinox"):
        return ("eqx.MISSING",)
    if id(obj) in seen:
        raise Uncacheable("a reference cycle")
    seen = seen | {id(obj)}
    if isinstance(obj, enum.Enum):
        return ("enum", _describe(type(obj), files, seen), obj.name)
    ref = _importable(obj) if isinstance(obj, (type, types.FunctionType, types.BuiltinFunctionType)) or callable(obj) else None
    if ref is not None:
        _source_of(obj, files)
        return ("ref", *ref)
    if isinstance(obj, type) and obj.__module__ == "builtins":  # NoneType, ...: unique by name
        return ("builtin-type", obj.__qualname__)
    if isinstance(obj, type):
        raise Uncacheable(f"class {obj!r} is not importable by its name")
    if isinstance(obj, (tuple, list)) and (type(obj) in (tuple, list) or not hasattr(obj, "_fields")):
        return (_describe(type(obj), files, seen), tuple(_describe(x, files, seen) for x in obj))
    if isinstance(obj, (set, frozenset)):
        return ("set", tuple(sorted(repr(_describe(x, files, seen)) for x in obj)))
    if isinstance(obj, dict):
        return (_describe(type(obj), files, seen), tuple((_describe(k, files, seen), _describe(v, files, seen)) for k, v in obj.items()))
    if isinstance(obj, types.FunctionType):  # a lambda or a closure: its code, defaults and cells
        _source_of(obj, files)
        cells = tuple(_describe(c.cell_contents, files, seen) for c in (obj.__closure__ or ()))
        return ("function", obj.__module__, obj.__qualname__, _code(obj.__code__, files, seen),
                _describe(obj.__defaults__, files, seen), _describe(obj.__kwdefaults__, files, seen), cells)
    if isinstance(obj, types.MethodType):
        return ("method", _describe(obj.__func__, files, seen), _describe(obj.__self__, files, seen))
    if isinstance(obj, functools.partial):
        return ("partial", _describe(obj.func, files, seen), _describe(obj.args, files, seen), _describe(obj.keywords, files, seen))
    wrapped = getattr(obj, "__wrapped__", None)
    if wrapped is not None and callable(obj) and type(obj).__module__.startswith("jax"):  # a jitted function
        return ("jax-wrapped", type(obj).__name__, _describe(wrapped, files, seen))
    leaves, treedef = jax.tree_util.tree_flatten(obj)
    if treedef.num_nodes > 1 or (leaves and leaves[0] is not obj):  # a pytree node (a Module in a static field)
        return ("tree", _tree(obj, files, seen))
    if dataclasses.is_dataclass(obj):
        fields = tuple((f.name, _describe(getattr(obj, f.name), files, seen)) for f in dataclasses.fields(obj))
        return ("dataclass", _describe(type(obj), files, seen), fields)
    raise Uncacheable(f"no exact description of a {type(obj).__module__}.{type(obj).__qualname__}")


def _treedef(td, files: set[str], seen: set[int]):
    data = td.node_data()
    if data is None:
        return "*"
    kind, aux = data
    return (_describe(kind, files, seen), _describe(aux, files, seen), tuple(_treedef(c, files, seen) for c in td.children()))


def _tree(tree, files: set[str], seen: set[int]):
    """The structure of ``tree`` node by node, the shape and dtype of each array leaf and the
    exact value of every other leaf."""
    leaves, td = jax.tree_util.tree_flatten(tree)
    out = []
    for x in leaves:
        if isinstance(x, jax.core.Tracer):
            raise Uncacheable("the loop holds a JAX tracer")
        if eqx.is_array(x):  # a run-time parameter of the program
            out.append(("param", tuple(np.shape(x)), np.dtype(x.dtype).str))
        else:
            out.append(_describe(x, files, seen))
    return (_treedef(td, files, seen), tuple(out))


def _environment(toolchain: tuple) -> tuple:
    versions = []
    for name in ("jax", "jaxlib", "equinox", "numpy"):
        mod = sys.modules.get(name) or __import__(name)
        versions.append((name, getattr(mod, "__version__", "?")))
    settings = tuple((k, str(getattr(jax.config, k, None))) for k in ("jax_enable_x64", "jax_default_matmul_precision", "jax_numpy_dtype_promotion", "jax_numpy_rank_promotion", "jax_dynamic_shapes"))
    return (sys.version, platform.machine(), platform.system(), tuple(versions), settings, tuple(toolchain))


def _package_digest() -> str:
    """Hash of every ``.py`` file of the ``timebound`` package (names and contents)."""
    h, root = hashlib.sha256(), str(_PACKAGE)
    files = sorted(os.path.join(d, f) for d, _, names in os.walk(root) for f in names if f.endswith(".py"))
    for f in files:
        h.update(f"{os.path.relpath(f, root)}\0{_digest(f)}\0".encode())
    return h.hexdigest()


def pretrace_key(system, cfg, *, batch: bool, vary_system: bool, tag: str = "program", toolchain: tuple = ()) -> str:
    """The pre-trace key of the program of ``system`` under ``cfg`` (see the module docstring);
    raises :class:`Uncacheable` when the loop cannot be described exactly. ``toolchain``:
    what else decides the program (the native backend passes its C compiler and whether it is
    GCC, which pick the build flags)."""
    files: set[str] = set()
    tree = _tree(system, files, set())
    config = _describe(cfg, files, set())
    files |= user_module_files()
    files = {f for f in files if not f.startswith(str(_PACKAGE) + os.sep)}
    h = hashlib.sha256()
    h.update(repr((_FORMAT, tag, tree, config, bool(batch), bool(vary_system), _environment(toolchain), _package_digest())).encode())
    for f in sorted(files):
        h.update(f"{f}\0{_digest(f)}\0".encode())
    return h.hexdigest()[:32]


# ---------------------------------------------------------------- entries
class _Pickler(pickle.Pickler):
    """Pickles tree definitions: Equinox's MISSING sentinel (compared by identity when a
    module is unflattened) travels by name."""

    def persistent_id(self, obj):
        from equinox._module._flatten import MISSING

        return "eqx.MISSING" if obj is MISSING else None


class _Unpickler(pickle.Unpickler):
    def persistent_load(self, pid):
        from equinox._module._flatten import MISSING

        if pid == "eqx.MISSING":
            return MISSING
        raise pickle.UnpicklingError(f"unknown persistent id {pid!r}")


def _entry_path(prekey: str) -> Path:
    return cache_dir() / f"tb_pre_{prekey}.pkl"


def library_c_init(key: str) -> bool | None:
    """Whether the cached library ``key`` has its initial carry in C (from its own metadata),
    or ``None`` when the library is not on disk."""
    d = cache_dir()
    if not (d / f"tb_{key}.so").exists():
        return None
    try:
        return bool(json.loads((d / f"tb_{key}.json").read_text())["c_init"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def restore(system, cfg, p_leaves, *, batch: bool, vary_system: bool, toolchain: tuple = ()) -> tuple[str | None, tuple | None]:
    """``(prekey, hit)``: the pre-trace key of the program of ``system`` (``None`` if
    uncacheable or off) and, on a hit, ``(layout, c_init)`` from its entry (nothing traced);
    ``hit`` is ``None`` when there is no usable entry or its library is gone. ``p_leaves``:
    the array leaves of ``system`` (its run-time parameters), checked against the entry."""
    if not enabled():
        return None, None
    try:
        prekey = pretrace_key(system, cfg, batch=batch, vary_system=vary_system, toolchain=toolchain)
    except Uncacheable:
        return None, None
    try:
        with open(_entry_path(prekey), "rb") as fh:
            entry = _Unpickler(fh).load()
    except FileNotFoundError:
        return prekey, None
    except Exception:  # unreadable (truncated, from an older format, a class that moved): trace
        return prekey, None
    if not isinstance(entry, dict) or entry.get("format") != _FORMAT or entry.get("prekey") != prekey:
        return prekey, None
    layout = entry.get("layout")
    c_init = library_c_init(getattr(layout, "key", ""))
    if c_init is None:
        return prekey, None
    shapes = tuple(tuple(np.shape(x))[1:] if vary_system else tuple(np.shape(x)) for x in p_leaves)
    if shapes != tuple(layout.p_shapes) or sum(int(np.prod(s)) for s in shapes) != layout.n_p:
        return prekey, None  # cannot happen for a true key; refuse rather than trust
    return prekey, (layout, c_init)


def remember(prekey: str | None, layout) -> None:
    """Write the pre-trace entry ``layout`` (a :class:`~timebound.sim.native.ProgramLayout`)
    of a freshly traced program under ``prekey`` (atomically; nothing if ``prekey`` is
    ``None`` or the layout's tree definitions cannot be pickled)."""
    if prekey is None:
        return
    entry = {"format": _FORMAT, "prekey": prekey, "layout": layout}
    path = _entry_path(prekey)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                _Pickler(fh, protocol=pickle.HIGHEST_PROTOCOL).dump(entry)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except (pickle.PicklingError, TypeError, AttributeError, OSError):
        return


def cached_value(system, cfg, what: str, compute) -> int:
    """``compute()`` (an int that a trace of ``system`` under ``cfg`` determines, such as the
    number of recorded scalars, or 1 for a loop check that passed), kept on disk under the
    pre-trace key tagged ``what`` so that a rerun does not trace for it. Nothing is kept when
    ``compute`` raises."""
    if not enabled():
        return compute()
    try:
        prekey = pretrace_key(system, cfg, batch=False, vary_system=False, tag=what)
    except Uncacheable:
        return compute()
    path = _entry_path(prekey).with_suffix(".json")
    try:
        entry = json.loads(path.read_text())
        if entry.get("format") == _FORMAT and entry.get("prekey") == prekey and isinstance(entry.get("value"), int):
            return entry["value"]
    except (OSError, ValueError, AttributeError):
        pass
    value = int(compute())
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            json.dump({"format": _FORMAT, "prekey": prekey, "value": value}, fh)
        os.replace(tmp, path)
    except OSError:
        pass
    return value
