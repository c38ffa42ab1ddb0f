"""A ``ctypes`` harness for an exported library (:func:`load`), so Python can drive the C code."""

from __future__ import annotations

import ctypes
import hashlib
import json
from pathlib import Path

import numpy as np

from ..sim.native import build_shared_library, cache_dir

#: flags of the harness build: ISO C99, IEEE double in source order (no contraction into FMA)
HARNESS_FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fno-math-errno")


def compile_library(directory: str | Path, name: str | None = None) -> Path:
    """Compile ``<name>.c`` of an export folder into a shared library in the cache
    (keyed by the hash of the source and flags); returns its path."""
    directory = Path(directory)
    if name is None:
        name = _only_manifest(directory)["name"]
    src = directory / f"{name}.c"
    h = hashlib.sha256(src.read_bytes() + (directory / f"{name}.h").read_bytes() + repr(HARNESS_FLAGS).encode()).hexdigest()[:20]
    out = cache_dir() / f"export_{name}_{h}.so"
    build_shared_library(src, (*HARNESS_FLAGS, f"-I{directory}"), ("-lm",), out)
    return out


def _only_manifest(directory: Path) -> dict:
    found = sorted(directory.glob("*.json"))
    if len(found) != 1:
        raise FileNotFoundError(f"{str(directory)!r}: expected one <name>.json of timebound export, found {[p.name for p in found]}")
    return json.loads(found[0].read_text())


_dp = ctypes.POINTER(ctypes.c_double)


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(_dp)


class ExportedLibrary:
    """The functions of one exported library, on NumPy arrays.

    ``state = lib.init(y0, ref0)`` (a fresh state buffer, with ``params`` in struct mode: a
    dict of field -> value, defaults from the scenario), ``u, code = lib.step(state, t, y, ref)``,
    ``lib.reference(t)``, ``lib.actuator(t, u)``, ``lib.plant_output(t, x)``,
    ``lib.plant_step(t, x)`` (returns the new ``x``), ``lib.describe()``, ``lib.law_state(state)``.
    """

    def __init__(self, directory: str | Path, manifest: dict, so: Path):
        self.directory = Path(directory)
        self.manifest = manifest
        self.name = manifest["name"]
        self.path = so
        self._lib = lib = ctypes.CDLL(str(so))
        sz = manifest["sizes"]
        self.nx, self.ny, self.nu, self.nref, self.ns = sz["nx"], sz["ny"], sz["nu"], sz["nref"], sz["ns"]
        self.Ts = manifest["Ts"]
        self.struct = manifest["params"] == "struct"
        n = self.name
        f = lambda s: getattr(lib, f"{n}_{s}")  # noqa: E731
        self._state_size = int(self._call("state_size", [], ctypes.c_ulong))
        f("describe").restype = ctypes.c_char_p
        f("describe").argtypes = []
        self._init, self._step = f("init"), f("step")
        self._init.restype, self._step.restype = None, ctypes.c_int
        self._step.argtypes = [ctypes.c_void_p, ctypes.c_double, _dp, _dp, _dp]
        for s, args in [("reference", [ctypes.c_double, _dp]), ("actuator", [ctypes.c_double, _dp, _dp]), ("plant_output", [ctypes.c_double, _dp, _dp]), ("plant_step", [ctypes.c_double, _dp, _dp]), ("plant_initial_state", [_dp])]:
            f(s).argtypes, f(s).restype = args, None
        if self.struct:
            f("default_params").argtypes, f("default_params").restype = [ctypes.c_void_p], None

    def _call(self, s, argtypes, restype):
        fn = getattr(self._lib, f"{self.name}_{s}")
        fn.argtypes, fn.restype = argtypes, restype
        return fn()

    def _buf(self, nbytes: int):
        return (ctypes.c_double * (nbytes // 8 + 1))()

    def params_type(self) -> type[ctypes.Structure]:
        """The ``<name>_params`` struct as a ctypes type (fields as in ``<name>.json``)."""
        ctype = {"float64": ctypes.c_double, "float32": ctypes.c_float, "bool": ctypes.c_int, "int32": ctypes.c_int, "int64": ctypes.c_longlong, "uint32": ctypes.c_uint, "uint8": ctypes.c_ubyte}
        fields = []
        for fd in self.manifest["param_fields"]:
            n = int(np.prod(fd["shape"]))
            t = ctype[fd["dtype"]]
            fields.append((fd["field"], t if not fd["shape"] else t * n))
        return type(f"{self.name}_params", (ctypes.Structure,), {"_fields_": fields})

    def default_params(self) -> ctypes.Structure:
        """The scenario's gains, from ``<name>_default_params``."""
        p = self.params_type()()
        getattr(self._lib, f"{self.name}_default_params")(ctypes.byref(p))
        return p

    def params_from(self, values: dict | None = None) -> ctypes.Structure:
        """A params struct: the scenario's gains, with ``values`` (field -> value) replaced."""
        p = self.default_params()
        by = {fd["field"]: fd for fd in self.manifest["param_fields"]}
        for k, v in (values or {}).items():
            if k not in by:
                raise KeyError(f"params field {k!r}: not one of {sorted(by)}")
            shape = tuple(by[k]["shape"])
            if shape:
                arr = np.ctypeslib.as_array(getattr(p, k))
                arr[:] = np.broadcast_to(np.asarray(v), shape).reshape(-1)
            else:
                setattr(p, k, np.asarray(v).item())
        return p

    def init(self, y0, ref0, params=None):
        state = self._buf(self._state_size)
        y0 = np.ascontiguousarray(y0, dtype=np.float64).reshape(self.ny)
        ref0 = np.ascontiguousarray(ref0, dtype=np.float64).reshape(self.nref)
        if self.struct:
            p = params if isinstance(params, ctypes.Structure) else self.params_from(params)
            self._init.argtypes = [ctypes.c_void_p, ctypes.c_void_p, _dp, _dp]
            self._init(state, ctypes.byref(p), _ptr(y0), _ptr(ref0))
        else:
            self._init.argtypes = [ctypes.c_void_p, _dp, _dp]
            self._init(state, _ptr(y0), _ptr(ref0))
        return state

    def step(self, state, t: float, y, ref):
        y = np.ascontiguousarray(y, dtype=np.float64).reshape(self.ny)
        ref = np.ascontiguousarray(ref, dtype=np.float64).reshape(self.nref)
        u = np.zeros(self.nu)
        code = self._step(state, float(t), _ptr(y), _ptr(ref), _ptr(u))
        return u, int(code)

    def law_state(self, state) -> np.ndarray:
        return np.ctypeslib.as_array(state)[: self.ns].copy()

    def reference(self, t: float) -> np.ndarray:
        r = np.zeros(self.nref)
        getattr(self._lib, f"{self.name}_reference")(float(t), _ptr(r))
        return r.reshape(self.manifest["ref_shape"])

    def actuator(self, t: float, u) -> np.ndarray:
        u = np.ascontiguousarray(u, dtype=np.float64).reshape(self.nu)
        out = np.zeros(self.nu)
        getattr(self._lib, f"{self.name}_actuator")(float(t), _ptr(u), _ptr(out))
        return out

    def plant_initial_state(self) -> np.ndarray:
        x = np.zeros(self.nx)
        getattr(self._lib, f"{self.name}_plant_initial_state")(_ptr(x))
        return x

    def plant_output(self, t: float, x) -> np.ndarray:
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(self.nx)
        y = np.zeros(self.ny)
        getattr(self._lib, f"{self.name}_plant_output")(float(t), _ptr(x), _ptr(y))
        return y

    def plant_step(self, t: float, x, u) -> np.ndarray:
        x = np.array(x, dtype=np.float64).reshape(self.nx)
        u = np.ascontiguousarray(u, dtype=np.float64).reshape(self.nu)
        getattr(self._lib, f"{self.name}_plant_step")(float(t), _ptr(x), _ptr(u))
        return x

    def describe(self) -> str:
        return getattr(self._lib, f"{self.name}_describe")().decode()

    def closed_loop(self, n_ticks: int, x0=None, params=None):
        """``n_ticks`` ticks of the exported law driving the exported plant model from ``x0``
        (default: the scenario's): ``(t, x, u, codes)`` with ``x`` of shape ``(n_ticks + 1, nx)``
        (the state at every tick) and ``u`` of shape ``(n_ticks, nu)``. ``t_k = t0 + k Ts``
        as in the simulator."""
        t0, Ts = self.manifest["t0"], self.Ts
        x = self.plant_initial_state() if x0 is None else np.asarray(x0, dtype=float)
        X, U, codes = [x], [], []
        state = self.init(self.plant_output(0.0, x), self.reference(0.0), params)  # as ClosedLoop.init: y0, ref0 at t = 0
        for k in range(n_ticks):
            t = t0 + k * Ts
            u, code = self.step(state, t, self.plant_output(t, x), self.reference(t))
            x = self.plant_step(t, x, u)
            X.append(x)
            U.append(u)
            codes.append(code)
        return np.array([t0 + k * Ts for k in range(n_ticks + 1)]), np.array(X), np.array(U), np.array(codes)


def load(directory: str | Path, name: str | None = None) -> ExportedLibrary:
    """Compile (cached) and load the library exported into ``directory`` (``name``: which
    one, when the folder holds several)."""
    directory = Path(directory)
    manifest = _only_manifest(directory) if name is None else json.loads((directory / f"{name}.json").read_text())
    return ExportedLibrary(directory, manifest, compile_library(directory, manifest["name"]))
