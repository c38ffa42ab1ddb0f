"""Generate the C99 library of an exported closed loop's law (see :mod:`timebound.export`).

Every function of the library is a JAX function of the loop's own blocks, traced to a jaxpr
and translated by :mod:`timebound.sim.jaxpr_to_c` (the native backend's translator); this
module only lays the translated bodies out as a plain ISO C99 library:

* ``step`` is the sampled-mode tick of :func:`timebound.sim._tick.ticks` restricted to the
  law: ``d_hat = estimate(s_o, y)``, ``u = control(t, s_c, y, ref, d_hat)``, then
  ``substeps`` steps of the configured solver on ``(s_o, s_c)`` with ``y, ref, d_hat, u``
  held. In sampled mode the law's state derivatives do not read the plant state
  (:meth:`ClosedLoop.law_derivatives`), so a solver step of the whole loop state is, leaf by
  leaf, the same arithmetic as this step of the law state plus :func:`plant_step` of the
  plant state;
* generated code is made portable: no ``<stdint.h>`` (integer types renamed to typedefs
  of the .c file), no GNU attributes, ``restrict`` instead of ``__restrict__``, only the
  helper functions that are used, and unused temporaries removed (``-Wall -Werror``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import re
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..sim.closed_loop import ClosedLoop, LoopOutputs, LoopState, tree_all_finite
from ..sim.config import SimConfig
from ..sim.integrators import STEPPERS
from ..sim.jaxpr_to_c import C_PRELUDE, CFunctionWriter, FunctionTable, UnsupportedPrimitive, c_type, CValue
from ..sim.native import program_key

#: return codes of ``step`` (bits)
STEP_OK, STEP_LEFT_DOMAIN, STEP_NON_FINITE = 0, 1, 2

_INT_TYPES = {"int32_t": "int", "int64_t": "long long", "uint32_t": "unsigned int", "uint8_t": "unsigned char"}


class ExportError(ValueError):
    """A loop that cannot be exported: the message names the block and the reason."""

    def __init__(self, block: str, reason: str):
        self.block, self.reason = block, reason
        super().__init__(f"cannot export {block}: {reason}")


@dataclasses.dataclass(frozen=True)
class Leaf:
    """One array leaf of the system: its path, C field name, value, and whether it is a
    run-time parameter (a field of the parameter struct) or compiled in."""

    path: str
    field: str
    value: np.ndarray
    in_struct: bool

    @property
    def ctype(self) -> str:
        return _portable_type(c_type(self.value.dtype))


def _portable_type(ct: str) -> str:
    return "tb_" + ct if ct in _INT_TYPES else ct


def _c_ident(path: str) -> str:
    s = re.sub(r"[^A-Za-z0-9]+", "_", path).strip("_")
    return s or "p"


def system_leaves(system: ClosedLoop, params: str) -> list[Leaf]:
    """The array leaves of ``system`` in ``jax.tree.leaves`` order. With ``params="struct"``
    those of the controller and the observer (the law's gains) are struct fields."""
    arrays = eqx.filter(system, eqx.is_array)
    out, used = [], set()
    for path, leaf in jax.tree_util.tree_flatten_with_path(arrays)[0]:
        p = jax.tree_util.keystr(path)
        name = _c_ident(p)
        while name in used:
            name += "_"
        used.add(name)
        law = p.startswith(".controller") or p.startswith(".observer")
        out.append(Leaf(p.lstrip("."), name, np.asarray(leaf), params == "struct" and law))
    return out


# ------------------------------------------------------------------ the traced functions


class Traced:
    """The jaxprs of the exported functions of ``system`` under ``cfg`` and their sizes."""

    def __init__(self, system: ClosedLoop, cfg: SimConfig):
        arrays, static = eqx.partition(system, eqx.is_array)
        p_leaves, p_def = jax.tree.flatten(arrays)
        self.p_specs = [jax.ShapeDtypeStruct(np.shape(x), jnp.asarray(x).dtype) for x in p_leaves]

        def sys_of(p):
            return eqx.combine(jax.tree.unflatten(p_def, list(p)), static)

        step = STEPPERS[cfg.solver]
        h, nsub = cfg.dt, cfg.substeps
        plant = system.plant
        self.nx, self.nu = plant.n_states, plant.n_inputs
        self.order = system.controller.ref_order
        x_spec = jax.ShapeDtypeStruct((self.nx,), jnp.float64)
        t_spec = jax.ShapeDtypeStruct((), jnp.float64)
        y_spec = jax.eval_shape(lambda p, x: sys_of(p).sensor(jnp.asarray(0.0), x), self.p_specs, x_spec)
        ref_spec = jax.eval_shape(lambda p, t: sys_of(p).reference.derivatives(t, self.order), self.p_specs, t_spec)
        self.ny, self.ref_shape = int(np.prod(y_spec.shape)), tuple(ref_spec.shape)
        self.y_shape = tuple(y_spec.shape)
        law0 = jax.eval_shape(lambda p, y, r: sys_of(p).law_init(y, r), self.p_specs, y_spec, ref_spec)
        s_leaves, self.s_def = jax.tree.flatten(law0)
        self.s_shapes = [tuple(a.shape) for a in s_leaves]
        self.s_dtypes = [np.dtype(a.dtype) for a in s_leaves]
        self.ns = int(sum(int(np.prod(s)) for s in self.s_shapes))
        n_obs = len(jax.tree.leaves(law0[0]))
        self.n_obs_state = int(sum(int(np.prod(s)) for s in self.s_shapes[:n_obs]))
        s_specs = [jax.ShapeDtypeStruct(s, d) for s, d in zip(self.s_shapes, self.s_dtypes)]

        def init_fn(p, y0, ref0):
            return jax.tree.leaves(sys_of(p).law_init(y0, ref0))

        def step_fn(p, t, s_flat, y, ref):
            sy = sys_of(p)
            s_o, s_c = jax.tree.unflatten(self.s_def, list(s_flat))
            out: LoopOutputs = sy.law_outputs(t, s_o, s_c, y, ref)
            inside = sy.in_domain(t, LoopState(jnp.zeros((0,)), s_o, s_c), out)
            field = lambda tau, Z: sy.law_derivatives(tau, Z[0], Z[1], out)  # noqa: E731
            Sn = jax.lax.fori_loop(0, nsub, lambda i, Z: step(field, t + i * h, Z, h), (s_o, s_c))
            finite = tree_all_finite(Sn) & jnp.all(jnp.isfinite(out.u))
            code = jnp.where(inside, 0, STEP_LEFT_DOMAIN) + jnp.where(finite, 0, STEP_NON_FINITE)
            return [out.u, *jax.tree.leaves(Sn), code.astype(jnp.int32)]

        def plant_step_fn(p, t, x, u):
            sy = sys_of(p)
            field = lambda tau, z: sy.plant_derivative(tau, z, u)  # noqa: E731
            return [jax.lax.fori_loop(0, nsub, lambda i, z: step(field, t + i * h, z, h), x)]

        u_spec = jax.ShapeDtypeStruct((self.nu,), jnp.float64)
        mk = jax.make_jaxpr
        self.jaxprs: dict[str, jax.extend.core.ClosedJaxpr] = {
            "init": mk(init_fn)(self.p_specs, y_spec, ref_spec),
            "step": mk(step_fn)(self.p_specs, t_spec, s_specs, y_spec, ref_spec),
            "reference": mk(lambda p, t: [sys_of(p).reference.derivatives(t, self.order)])(self.p_specs, t_spec),
            "actuator": mk(lambda p, t, u: [sys_of(p).actuator(t, u)])(self.p_specs, t_spec, u_spec),
            "plant_output": mk(lambda p, t, x: [sys_of(p).sensor(t, x)])(self.p_specs, t_spec, x_spec),
            "plant_step": mk(plant_step_fn)(self.p_specs, t_spec, x_spec, u_spec),
        }
        # the traced programs, the solver settings and the value of every array leaf (the gains
        # and models compiled in or given as struct defaults): one hash names one exported law
        values = hashlib.sha256(b"".join(np.ascontiguousarray(np.asarray(x)).tobytes() + str(np.shape(x)).encode() for x in p_leaves)).hexdigest()
        self.key = program_key(list(self.jaxprs.values()), (cfg.solver, repr(cfg.dt), repr(cfg.tick), values))


def probe_blocks(system: ClosedLoop, cfg: SimConfig) -> None:
    """Translate each block method alone and raise :class:`ExportError` naming the first
    one that has no C translation (called after the whole step failed to translate)."""
    t = jnp.asarray(0.0)
    x = jnp.zeros(system.plant.n_states)
    y = system.sensor(t, x)
    ref = system.reference.derivatives(t, system.controller.ref_order)
    s_o, s_c = system.law_init(y, ref)
    d_hat = jnp.zeros(system.plant.n_inputs) if system.observer is None else system.observer.estimate(s_o, y)
    u = jnp.zeros(system.plant.n_inputs)
    c, o = system.controller, system.observer
    calls: list[tuple[str, object, str, Callable, tuple]] = [
        ("sensor", system.sensor, "__call__(t, x)", lambda t, x: system.sensor(t, x), (t, x)),
        ("reference", system.reference, "derivatives(t, k)", lambda t: system.reference.derivatives(t, c.ref_order), (t,)),
        ("controller", c, "init(y0, ref0)", lambda y, r: c.init(y, r), (y, ref)),
        ("controller", c, "control(t, s, y, ref, d_hat)", lambda t, s, y, r, d: c.control(t, s, y, r, d), (t, s_c, y, ref, d_hat)),
        ("controller", c, "deriv(t, s, y, ref, d_hat)", lambda t, s, y, r, d: c.deriv(t, s, y, r, d), (t, s_c, y, ref, d_hat)),
        ("controller", c, "in_domain(t, s, y, ref, d_hat)", lambda t, s, y, r, d: jnp.asarray(c.in_domain(t, s, y, r, d)), (t, s_c, y, ref, d_hat)),
        ("actuator", system.actuator, "__call__(t, u)", lambda t, u: system.actuator(t, u), (t, u)),
        ("plant", system.plant, "dynamics(t, x, u, w)", lambda t, x, u: system.plant.dynamics(t, x, u, u), (t, x, u)),
    ]
    if o is not None:
        calls[3:3] = [
            ("observer", o, "init(y0)", lambda y: o.init(y), (y,)),
            ("observer", o, "estimate(s, y)", lambda s, y: o.estimate(s, y), (s_o, y)),
            ("observer", o, "deriv(t, s, y, u)", lambda t, s, y, u: o.deriv(t, s, y, u), (t, s_o, y, u)),
        ]
    if system.disturbance is not None:
        calls.append(("disturbance", system.disturbance, "__call__(t, x)", lambda t, x: system.disturbance(t, x), (t, x)))
    for kind, block, method, fn, args in calls:
        closed = jax.make_jaxpr(fn)(*args)
        w = CFunctionWriter(functions=FunctionTable(portable=True))
        vals = []
        for v in closed.jaxpr.invars:
            atoms = np.empty(v.aval.shape, dtype=object)
            for idx in np.ndindex(v.aval.shape):
                atoms[idx] = "in0"
            vals.append(CValue(atoms, v.aval.dtype))
        try:
            w.run(closed, vals)
        except UnsupportedPrimitive as exc:
            raise ExportError(f"{kind} block {type(block).__name__} ({kind}.{method})", f"{exc} (the C translator, timebound.sim.jaxpr_to_c, does not cover it)") from None


# ------------------------------------------------------------------ C source assembly


def _helpers() -> dict[str, str]:
    """The scalar helpers of the translator's prelude (the non-vector forms), as portable
    ``static`` functions by name."""
    text = re.sub(r"#ifdef TB_VECTOR_LIBM.*?#else\n(.*?)#endif\n", r"\1", C_PRELUDE, flags=re.S)
    out = {}
    for line in text.splitlines():
        m = re.match(r"TB_INLINE (double) (tb_\w+)\((.*)$", line)
        if m:
            out[m.group(2)] = "static double " + line[len("TB_INLINE double ") :]
    return out


_HELPERS = _helpers()
_TOKEN = re.compile(r"\b[A-Za-z_]\w*\b")
_CONST_DECL = re.compile(r"^\s*const [A-Za-z_][\w ]*? ([A-Za-z_]\w*)(\[\d+\])? = ")


def dead_code(lines: list[str]) -> list[str]:
    """Drop ``const`` declarations whose name is never read (every emitted expression is pure),
    repeatedly, so that ``-Wunused-variable`` has nothing to say."""
    counts: dict[str, int] = {}
    toks = [_TOKEN.findall(ln) for ln in lines]
    for ts in toks:
        for tk in ts:
            counts[tk] = counts.get(tk, 0) + 1
    decl = {}
    for i, ln in enumerate(lines):
        m = _CONST_DECL.match(ln)
        if m:
            decl[m.group(1)] = i
    alive = [True] * len(lines)
    work = [n for n in decl if counts.get(n, 0) <= 1]
    while work:
        n = work.pop()
        i = decl[n]
        if not alive[i] or counts.get(n, 0) > 1:
            continue
        alive[i] = False
        for tk in toks[i]:
            counts[tk] -= 1
            if tk in decl and tk != n and counts[tk] <= 1 and alive[decl[tk]]:
                work.append(tk)
    return [ln for ln, a in zip(lines, alive) if a]


def portable(text: str) -> str:
    """Integer types of ``<stdint.h>`` renamed to the typedefs of the generated .c file."""
    return re.sub(r"\b(u?int(?:8|32|64)_t)\b", r"tb_\1", text)


class Writer:
    """A C function body over named input buffers, translated from one jaxpr."""

    def __init__(self, table: FunctionTable, prefix: str):
        self.w = CFunctionWriter(prefix=prefix, functions=table)

    def read(self, shape, dtype, expr_of: Callable[[int], str]) -> CValue:
        dt = np.dtype(dtype)
        n = int(np.prod(shape))
        atoms = np.empty(n, dtype=object)
        ct = c_type(dt)
        for i in range(n):
            src = expr_of(i)
            expr = f"({src} != 0.0)" if dt.kind == "b" else (src if ct == "double" else f"(({ct}){src})")
            atoms[i] = self.w.tmp(dt, expr)
        return CValue(atoms.reshape(shape), dt)

    def scalar(self, name: str, dtype=np.float64) -> CValue:
        a = np.empty((), dtype=object)
        a[()] = name
        return CValue(a, dtype)

    def literal(self, value: np.ndarray) -> CValue:
        return self.w.literal_value(value, value.dtype)

    def write(self, v: CValue, expr_of: Callable[[int], str], cast: str = "double", offset: int = 0) -> None:
        for i, atom in enumerate(v.atoms.reshape(-1)):
            self.w._emit(f"{expr_of(offset + i)} = ({cast})({atom});")

    def body(self) -> str:
        return "\n".join(dead_code(self.w.lines))
