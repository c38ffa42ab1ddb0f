"""Lay the translated functions of :class:`~._generate.Traced` out as ``<name>.h`` / ``<name>.c``."""

from __future__ import annotations

import dataclasses
import json
import textwrap

import numpy as np

from .._version import __version__
from ..sim.closed_loop import ClosedLoop
from ..sim.config import SimConfig
from ..sim.jaxpr_to_c import FunctionTable, UnsupportedPrimitive
from ._generate import _HELPERS, _INT_TYPES, _TOKEN, STEP_LEFT_DOMAIN, STEP_NON_FINITE, ExportError, Leaf, Traced, Writer, dead_code, portable, probe_blocks, system_leaves

#: longest ``describe`` string: ISO C99 compilers need only accept 4095 characters in a literal
MAX_DESCRIBE = 4000


@dataclasses.dataclass
class Library:
    """The generated files and what the ctypes harness needs to drive them."""

    name: str
    header: str
    source: str
    manifest: dict


_ASCII = {"\u2013": "-", "\u2014": "-", "\u2212": "-", "\u2019": "'", "\u2018": "'", "\u201c": '"', "\u201d": '"', "\u2264": "<=", "\u2265": ">=", "\u00d7": "x", "\u2016": "||", "\u00b7": "*", "\u2192": "->", "\u221e": "inf"}  # fmt: skip


def ascii_text(text: str) -> str:
    """``text`` in the basic source character set of C (common symbols spelled out, others ``?``)."""
    return "".join(_ASCII.get(ch, ch if 32 <= ord(ch) < 127 or ch == "\n" else "?") for ch in text)


def _first_sentence(doc: str | None) -> str:
    """The first paragraph of a block's docstring (it names the paper and the equations)."""
    if not doc:
        return ""
    text = " ".join(doc.strip().split("\n\n")[0].split()).replace("``", "")
    return text if len(text) <= 400 else text[:397] + "..."


def _fmt_value(v: np.ndarray) -> str:
    flat = np.asarray(v).reshape(-1)
    if flat.size > 12:
        return f"<{v.dtype} array of shape {tuple(v.shape)}>"
    vals = ", ".join(repr(float(x)) if v.dtype.kind == "f" else repr(x.item()) for x in flat)
    return vals if v.ndim == 0 else f"[{vals}]"


def _actuator_note(system: ClosedLoop) -> str:
    from ..actuators import IdealActuator

    act = system.actuator
    kind = type(act).__name__
    if isinstance(act, IdealActuator):
        return "actuator: ideal (the plant receives u as commanded); nothing to export."
    obs = system.observer
    seen = " The observer is built with input = 'applied': NAME_step computes NAME_actuator(t, u) itself and feeds it to the observer, exactly as the simulator does." if obs is not None and obs.input == "applied" else ""
    return (
        f"actuator: {kind} ({_first_sentence(type(act).__doc__)}) is NOT applied to u_out by NAME_step: "
        "u_out is the commanded input, as in the simulator, where the block models the hardware between "
        "command and plant. It is exported as NAME_actuator(t, u, u_applied) and the plant model applies it; "
        "call it on u_out yourself only if the limit is one your software must enforce." + seen
    )


def _describe(system, cfg, meta, leaves, key, params) -> str:
    c, o = system.controller, system.observer
    lines = [
        f"timebound {__version__} export '{meta.get('name')}'",
        f"scenario: {meta.get('scenario') or '(a ClosedLoop from Python)'}" + (f", case {meta['case']}" if meta.get("case") else ""),
    ]
    if meta.get("title"):
        lines.append(f"title: {meta['title']}")
    if meta.get("equations"):
        lines.append(f"equations (scenario): {', '.join(meta['equations'])}")
    lines.append(f"law: {type(c).__name__}: {_first_sentence(type(c).__doc__)}")
    lines.append(f"observer: {type(o).__name__}: {_first_sentence(type(o).__doc__)}" if o is not None else "observer: none (d_hat = 0)")
    lines.append(f"tick Ts = {cfg.tick!r} s; law states advanced by {cfg.substeps} {cfg.solver} step(s) of h = {cfg.dt!r} s per tick, inputs held (sampled mode)")
    if meta.get("as_sampled"):
        lines.append("NOTE: the scenario runs in continuous mode; this is its sampled (zero-order-hold) version, simulate(..., mode='sampled')")
    lines.append(f"parameters: {'run-time struct NAME_params (controller and observer leaves)' if params == 'struct' else 'compiled in'}")
    lines.append(f"program sha256 (traced jaxprs, parameter values, solver, translator source): {key}")
    lines.append("gains:")
    budget = MAX_DESCRIBE - sum(len(s) + 1 for s in lines) - 200
    law = [lf for lf in leaves if lf.path.startswith(("controller", "observer"))]
    for i, lf in enumerate(law):
        s = f"  {lf.path} = {_fmt_value(lf.value)}"
        if len(s) + 1 > budget:
            lines.append(f"  ... and {len(law) - i} more leaves (all of them in {meta.get('name')}.json)")
            break
        budget -= len(s) + 1
        lines.append(s)
    return ascii_text("\n".join(lines).replace("NAME", meta["name"]))


def _c_string(text: str) -> str:
    out = []
    lines = text.split("\n")
    for i, line in enumerate(lines):
        esc = line.replace("\\", "\\\\").replace('"', '\\"')
        esc = "".join(ch if 32 <= ord(ch) < 127 else "?" for ch in esc)
        out.append(f'    "{esc}' + ('\\n"' if i < len(lines) - 1 else '"'))
    return "\n".join(out)


def _comment(text: str) -> str:
    """``text`` as the lines of a C block comment, long lines wrapped."""
    out = []
    for ln in text.replace("*/", "* /").split("\n"):
        indent = " " * (len(ln) - len(ln.lstrip()) + 2)
        out += [" * " + w for w in textwrap.wrap(ln, 95, subsequent_indent=indent, break_on_hyphens=False)] or [" *"]
    return "\n".join(out)


def _params_of(tr: Traced, w: Writer, leaves: list[Leaf], struct_expr: str | None):
    """Jaxpr values of the system's array leaves: literals, or struct fields read through ``struct_expr``."""
    vals = []
    for lf, spec in zip(leaves, tr.p_specs):
        if lf.in_struct and struct_expr is not None:
            scalar = lf.value.ndim == 0
            vals.append(w.read(spec.shape, spec.dtype, (lambda i, f=lf.field, sc=scalar: f"{struct_expr}{f}" if sc else f"{struct_expr}{f}[{i}]")))
        else:
            vals.append(w.literal(lf.value.astype(spec.dtype)))
    return vals


def _function(sig: str, params: list[str], pre: list[str], body: str, post: list[str]) -> str:
    voids = "".join(f"    (void){p};\n" for p in params)
    pre_s = "".join(f"    {ln}\n" for ln in pre)
    post_s = "".join(f"    {ln}\n" for ln in post)
    return f"{sig}\n{{\n{voids}{pre_s}{body}\n{post_s}}}\n"


def _law_functions(system: ClosedLoop, cfg: SimConfig, tr, table, leaves, name: str, struct: bool) -> dict[str, str]:
    """The C of the library's functions translated from the traced law: ``init``, ``step``
    and the compiled-in ``reference``, ``actuator``, ``plant_output`` and ``plant_step``."""
    N = name.upper()
    fns: dict[str, str] = {}
    try:
        # ---- init
        w = Writer(table, "i")
        P = _params_of(tr, w, leaves, "params->" if struct else None)
        y0 = w.read(tr.y_shape, np.float64, lambda i: f"y0[{i}]")
        r0 = w.read(tr.ref_shape, np.float64, lambda i: f"ref0[{i}]")
        outs = w.w.run(tr.jaxprs["init"], [*P, y0, r0])
        off = 0
        for v in outs:
            w.write(v, lambda i: f"state->s[{i}]", offset=off)
            off += v.atoms.size
        sig = f"void {name}_init({name}_state *state{', const ' + name + '_params *params' if struct else ''}, const double y0[{N}_NY], const double ref0[{N}_NREF])"
        fns["init"] = _function(sig, ["state", "y0", "ref0"] + (["params"] if struct else []), ["state->params = *params;"] if struct else [], w.body(), [])
        # ---- step
        w = Writer(table, "s")
        P = _params_of(tr, w, leaves, "state->params." if struct else None)
        t = w.scalar("t")
        off = 0
        S = []
        for shape, dt in zip(tr.s_shapes, tr.s_dtypes):
            S.append(w.read(shape, dt, lambda i, o=off: f"state->s[{o + i}]"))
            off += int(np.prod(shape))
        y = w.read(tr.y_shape, np.float64, lambda i: f"y[{i}]")
        ref = w.read(tr.ref_shape, np.float64, lambda i: f"ref[{i}]")
        outs = w.w.run(tr.jaxprs["step"], [*P, t, *S, y, ref])
        u, news, code = outs[0], outs[1:-1], outs[-1]
        w.write(u, lambda i: f"u_out[{i}]")
        lines = [f"const int code = (int)({code.atoms[()]});", f"if (!(code & {STEP_NON_FINITE})) {{"]
        off = 0
        for v in news:
            for i, atom in enumerate(v.atoms.reshape(-1)):
                lines.append(f"    state->s[{off + i}] = (double)({atom});")
            off += v.atoms.size
        lines += ["}", "return code;"]
        for ln in lines:
            w.w._emit(ln)
        sig = f"int {name}_step({name}_state *state, double t, const double y[{N}_NY], const double ref[{N}_NREF], double u_out[{N}_NU])"
        fns["step"] = _function(sig, ["state", "t", "y", "ref", "u_out"], [], w.body(), [])
        # ---- reference, actuator, plant model: compiled in
        for key, sig, args, inputs, out_expr in [
            ("reference", f"void {name}_reference(double t, double ref_out[{N}_NREF])", ["t", "ref_out"], [("t", ())], "ref_out"),
            ("actuator", f"void {name}_actuator(double t, const double u[{N}_NU], double u_applied[{N}_NU])", ["t", "u", "u_applied"], [("t", ()), ("u", (tr.nu,))], "u_applied"),
            ("plant_output", f"void {name}_plant_output(double t, const double x[{N}_NX], double y_out[{N}_NY])", ["t", "x", "y_out"], [("t", ()), ("x", (tr.nx,))], "y_out"),
            ("plant_step", f"void {name}_plant_step(double t, double x[{N}_NX], const double u[{N}_NU])", ["t", "x", "u"], [("t", ()), ("x", (tr.nx,)), ("u", (tr.nu,))], "x"),
        ]:
            w = Writer(table, key[0] + key[-1])
            P = _params_of(tr, w, leaves, None)
            vals = [w.scalar(nm) if shape == () else w.read(shape, np.float64, lambda i, nm=nm: f"{nm}[{i}]") for nm, shape in inputs]
            (o,) = w.w.run(tr.jaxprs[key], [*P, *vals])
            w.write(o, lambda i, e=out_expr: f"{e}[{i}]")
            fns[key] = _function(sig, args, [], w.body(), [])
    except UnsupportedPrimitive as exc:
        probe_blocks(system, cfg)
        raise ExportError("the law's step", f"{exc} (no single block method fails alone)") from None
    return fns


def _needed_helpers(used: set[str]) -> list[str]:
    """The sources of the C helpers the code uses (the tokens ``used``), with the helpers
    they use in turn, in the order of ``_HELPERS``."""
    changed = True
    chosen: set[str] = set()
    while changed:
        changed = False
        for h in _HELPERS:
            if h not in chosen and (h in used or any(h in _TOKEN.findall(_HELPERS[c]) for c in chosen)):
                chosen.add(h)
                changed = True
    return [src for h, src in _HELPERS.items() if h in chosen]


def generate(system: ClosedLoop, cfg: SimConfig, *, name: str, params: str = "compiled", x0=None, meta: dict | None = None) -> Library:
    """The C library of ``system``'s law under ``cfg`` (sampled mode). See :func:`timebound.export.export`."""
    meta = dict(meta or {}, name=name)
    leaves = system_leaves(system, params)
    tr = Traced(system, cfg)
    table = FunctionTable(inline=False, portable=True, prefix="tb_f")
    struct = params == "struct"
    N = name.upper()
    fns = _law_functions(system, cfg, tr, table, leaves, name, struct)

    describe = _describe(system, cfg, meta, leaves, tr.key, params)
    x0v = np.zeros(tr.nx) if x0 is None else np.asarray(x0, dtype=float).reshape(tr.nx)
    extra = [
        f"void {name}_plant_initial_state(double x0[{N}_NX])\n{{\n" + "".join(f"    x0[{i}] = {_lit(v)};\n" for i, v in enumerate(x0v)) + "}\n",
        f"const char *{name}_describe(void)\n{{\n    return\n{_c_string(describe)};\n}}\n",
        f"unsigned long {name}_state_size(void)\n{{\n    return (unsigned long)sizeof({name}_state);\n}}\n",
    ]
    struct_fields = [lf for lf in leaves if lf.in_struct]
    if struct:
        body = []
        for lf in struct_fields:
            flat = lf.value.reshape(-1)
            if lf.value.ndim == 0:
                body.append(f"    p->{lf.field} = {_lit(flat[0], lf.value.dtype)};")
            else:
                body += [f"    p->{lf.field}[{i}] = {_lit(v, lf.value.dtype)};" for i, v in enumerate(flat)]
        extra.append(f"void {name}_default_params({name}_params *p)\n{{\n" + "\n".join(body) + "\n}\n")

    outlined = ["\n".join(dead_code(src.split("\n"))) for src in table.sources]
    code = portable("\n".join(outlined + [fns[k] for k in ("init", "step", "reference", "actuator", "plant_output", "plant_step")] + extra))
    used = set(_TOKEN.findall(code))
    helpers = _needed_helpers(used)
    ints = "".join(f"typedef {c} tb_{n};\n" for n, c in _INT_TYPES.items() if f"tb_{n}" in used)
    check = "typedef char tb_int_is_32_bits[(sizeof(int) == 4) ? 1 : -1];\n" if "tb_int32_t" in used else ""
    source = (
        f"/* {name}.c: generated by timebound {__version__} (timebound.export); do not edit.\n{_comment(describe)}\n */\n"
        f"#include <math.h>\n#include \"{name}.h\"\n\n{ints}{check}"
        + "\n".join(helpers)
        + "\n\n"
        + code
    )
    layout = _state_layout(tr)
    header = _header(name, tr, cfg, describe, ascii_text(_actuator_note(system).replace("NAME", name)), struct_fields, layout, params)
    manifest = {
        "name": name,
        "timebound_version": __version__,
        "program_sha256": tr.key,
        "params": params,
        "sizes": {"nx": tr.nx, "ny": tr.ny, "nu": tr.nu, "nref": int(np.prod(tr.ref_shape)), "ns": tr.ns},
        "y_shape": list(tr.y_shape),
        "ref_shape": list(tr.ref_shape),
        "Ts": cfg.tick,
        "dt": cfg.dt,
        "substeps": cfg.substeps,
        "solver": cfg.solver,
        "t0": cfg.t0,
        "x0": x0v.tolist(),
        "state_layout": layout,
        "param_fields": [{"field": lf.field, "path": lf.path, "shape": list(lf.value.shape), "dtype": str(lf.value.dtype), "value": lf.value.tolist()} for lf in struct_fields],
        "gains": [{"path": lf.path, "shape": list(lf.value.shape), "value": lf.value.tolist()} for lf in leaves if lf.path.startswith(("controller", "observer"))],
        "describe": describe,
        **{k: v for k, v in meta.items() if k not in ("name",)},
    }
    json.dumps(manifest)
    return Library(name, header, source, manifest)


def _lit(v, dtype=np.float64) -> str:
    from ..sim.jaxpr_to_c import c_literal

    return c_literal(v, dtype)


def _state_layout(tr: Traced) -> list[dict]:
    out, off = [], 0
    for i, shape in enumerate(tr.s_shapes):
        n = int(np.prod(shape))
        out.append({"block": "observer" if off < tr.n_obs_state else "controller", "offset": off, "shape": list(shape)})
        off += n
    return out


def _header(name, tr: Traced, cfg, describe, act_note, fields, layout, params) -> str:
    N = name.upper()
    struct = params == "struct"
    ref_text = "[r]" if tr.order == 0 else "[r, r']" if tr.order == 1 else f"[r, r', ..., r^({tr.order})]"
    lay = "; ".join(f"s[{e['offset']}..{e['offset'] + int(np.prod(e['shape'])) - 1}] {e['block']} {tuple(e['shape'])}" for e in layout if int(np.prod(e["shape"]))) or "none (a static law)"
    pfields = "".join(f"    {lf.ctype} {lf.field}{'' if lf.value.ndim == 0 else f'[{lf.value.size}]'}; /* {lf.path} {tuple(lf.value.shape)} */\n" for lf in fields)
    ptype = f"typedef struct {{\n{pfields}}} {name}_params;\n\n" if struct else ""
    pmember = f"    {name}_params params; /* the gains in use; may be changed between steps */\n" if struct else ""
    init_p = f", const {name}_params *params" if struct else ""
    return f"""/* {name}.h: generated by timebound (timebound.export); do not edit.
 *
{_comment(describe)}
 *
{_comment(act_note)}
 *
 * Usage, at every tick k (t = t0 + k Ts, Ts = {N}_TS s):
 *   measure y; ref = {ref_text} (row-major {tr.ref_shape}, e.g. {name}_reference(t, ref));
 *   code = {name}_step(&state, t, y, ref, u);   then send u (held until the next tick).
 * Start with {name}_init(&state{', &params' if struct else ''}, y0, ref0) from the first measurement and reference.
 * Plain ISO C99, only <math.h>: no heap, no global or static mutable data, reentrant (all
 * memory is the caller's {name}_state).
 */
#ifndef {N}_H
#define {N}_H

#ifdef __cplusplus
extern "C" {{
#endif

#define {N}_TS {cfg.tick!r}          /* controller tick (s) */
#define {N}_NY {tr.ny}              /* measurement y entries (plant sensor output) */
#define {N}_NU {tr.nu}              /* control inputs */
#define {N}_NREF {int(np.prod(tr.ref_shape))}            /* reference entries: {tr.order + 1} derivative(s) x {tr.ref_shape[-1] if tr.ref_shape else 1} */
#define {N}_NS {tr.ns}              /* law state entries: {lay} */
#define {N}_NX {tr.nx}              /* plant model states (simulation only) */

/* return bits of {name}_step: 0 = ok */
#define {N}_LEFT_DOMAIN {STEP_LEFT_DOMAIN}     /* the law's state or inputs left the set its paper admits */
#define {N}_NON_FINITE {STEP_NON_FINITE}      /* u or the new state is not finite; the state is kept */

{ptype}typedef struct {{
    double s[{max(tr.ns, 1)}]; /* observer then controller states */
{pmember}}} {name}_state;

/* law: observer + controller */
void {name}_init({name}_state *state{init_p}, const double y0[{N}_NY], const double ref0[{N}_NREF]);
int {name}_step({name}_state *state, double t, const double y[{N}_NY], const double ref[{N}_NREF], double u_out[{N}_NU]);
{f"void {name}_default_params({name}_params *p); /* the scenario's gains */" if struct else ""}
/* the scenario's reference generator: ref_out = [r(t), r'(t), ...] */
void {name}_reference(double t, double ref_out[{N}_NREF]);
/* the scenario's actuator block (see above) */
void {name}_actuator(double t, const double u[{N}_NU], double u_applied[{N}_NU]);
const char *{name}_describe(void);
unsigned long {name}_state_size(void);

/* plant model of the scenario (for simulation and tests, not for the robot):
   y = sensor(t, x); x advanced in place over one tick with u held (same solver and substeps) */
void {name}_plant_initial_state(double x0[{N}_NX]);
void {name}_plant_output(double t, const double x[{N}_NX], double y_out[{N}_NY]);
void {name}_plant_step(double t, double x[{N}_NX], const double u[{N}_NU]);

#ifdef __cplusplus
}}
#endif

#endif /* {N}_H */
"""
