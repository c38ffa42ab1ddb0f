"""Export a closed loop's law (observer + controller) as a dependency-free C99 library.

:func:`export` (a :class:`~timebound.sim.ClosedLoop` and its :class:`~timebound.sim.SimConfig`)
and :func:`export_scenario` (a scenario id or file, as ``timebound export``) write

* ``<name>.h`` / ``<name>.c``: plain ISO C99 using only ``<math.h>``, no heap and no global
  mutable state: a state struct, ``<name>_init(state, y0, ref0)``,
  ``<name>_step(state, t, y, ref, u_out)`` (the sampled-mode tick of the simulator restricted
  to the law: same solver, same substeps), the scenario's reference generator and actuator
  block, a plant model for simulation, and ``<name>_describe()``;
* ``<name>.json``: the sizes, the state layout, the gains and the description (read by
  :func:`load`).

The code is the translation of the traced JAX program by the native backend's translator
(:mod:`timebound.sim.jaxpr_to_c`): no block is written twice. :func:`load` compiles the
library and drives it through ``ctypes``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from pathlib import Path

from ..outputs import check_output_dir
from ..sim import dynamic_floats
from ..sim.closed_loop import ClosedLoop
from ..sim.config import SimConfig
from ._generate import STEP_LEFT_DOMAIN, STEP_NON_FINITE, STEP_OK, ExportError
from ._library import Library, generate
from ._load import ExportedLibrary, compile_library, load

__all__ = [
    "ExportError",
    "ExportedLibrary",
    "Library",
    "STEP_LEFT_DOMAIN",
    "STEP_NON_FINITE",
    "STEP_OK",
    "compile_library",
    "export",
    "export_scenario",
    "load",
    "default_name",
]

PARAMS = ("compiled", "struct")


def default_name(scenario_id: str, case: str | None = None) -> str:
    """A C identifier from a scenario id and case (``zhao2010/case4``, ``rftsc`` -> ``zhao2010_case4_rftsc``)."""
    s = re.sub(r"[^A-Za-z0-9]+", "_", f"{scenario_id}_{case}" if case else scenario_id).strip("_").lower()
    return s if s and s[0].isalpha() else f"tb_{s}"


def _check_out(out: Path, name: str, force: bool) -> Path:
    out = Path(out).expanduser()
    if out.exists() and out.is_dir() and any(out.iterdir()) and not force:
        raise FileExistsError(f"--out {str(out)!r} exists and is not empty: not overwritten without --force (force=True)")
    check_output_dir(out)
    return out


def export(
    system: ClosedLoop,
    cfg: SimConfig,
    out: str | Path,
    *,
    name: str = "controller",
    params: str = "compiled",
    force: bool = False,
    x0=None,
    as_sampled: bool = False,
    meta: dict | None = None,
) -> Path:
    """Write ``<name>.h``, ``<name>.c`` and ``<name>.json`` for the law of ``system`` into the
    folder ``out``; returns the folder.

    Arguments:
        system: the closed loop; its controller and observer are exported, its reference
            and actuator as helper functions, its plant, disturbance and sensor as a plant
            model for simulation.
        cfg: the simulation settings; ``mode`` must be ``"sampled"`` (the exported step is
            the simulator's sampled tick: ``Ts = cfg.tick``, ``cfg.substeps`` steps of
            ``cfg.solver``), unless ``as_sampled`` exports the sampled version of a
            continuous-mode configuration.
        out: output folder; an existing non-empty folder is refused unless ``force``.
        name: C prefix of every symbol (a C identifier).
        params: ``"compiled"`` (gains are literals) or ``"struct"`` (the controller's and
            observer's array leaves are fields of ``<name>_params``, given to ``init``).
        x0: the plant model's initial state (``<name>_plant_initial_state``).

    Returns:
        The output folder.

    Raises:
        ExportError: naming the block and the reason (continuous mode, a primitive with no
            C translation, a bad option).
        FileExistsError: ``out`` exists, is not empty, and ``force`` is false.
    """
    if params not in PARAMS:
        raise ExportError("option params", f"params={params!r}: must be one of {PARAMS}")
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name or ""):
        raise ExportError("option name", f"name={name!r}: must be a C identifier (a letter, then letters, digits or '_')")
    if cfg.mode != "sampled":
        if not as_sampled:
            raise ExportError(
                f"controller block {type(system.controller).__name__} (simulation.mode = {cfg.mode!r})",
                "in continuous mode the simulator evaluates the controller and observer at every integrator "
                "stage, which a controller called once per tick cannot reproduce; export the zero-order-hold "
                "version that simulate(..., mode='sampled') runs with --as-sampled (Python: as_sampled=True)",
            )
        cfg = dataclasses.replace(cfg, mode="sampled")
    out = _check_out(Path(out), name, force)
    system = dynamic_floats(system)  # float gains are parameters, as in simulate (compiled in, or struct fields)
    system.check(x0 if x0 is not None else [0.0] * system.plant.n_states, cfg.t0)
    lib = generate(system, cfg, name=name, params=params, x0=x0, meta=dict(meta or {}, as_sampled=as_sampled))
    _write_all(out, {f"{name}.h": lib.header, f"{name}.c": lib.source, f"{name}.json": json.dumps(lib.manifest, indent=1)})
    return out


def _write_all(out: Path, files: dict[str, str]) -> None:
    """Write every file of ``files`` into ``out``, all or none: each goes to a temporary file
    first and the set is renamed into place only once every one is written, so a full disk
    leaves neither a half-written ``.c`` nor a ``.h`` of another export. A failed write is an
    :class:`OSError` naming the file it was writing."""
    from ..outputs import atomic_write

    out.mkdir(parents=True, exist_ok=True)
    staged: list[tuple[Path, Path]] = []
    try:
        for fname, text in files.items():
            final = out / fname
            tmp = out / f".{fname}.staged.tmp"
            try:
                atomic_write(tmp, lambda t, text=text: Path(t).write_text(text))
            except OSError as exc:
                raise OSError(exc.errno, exc.strerror or str(exc), str(final)) from None
            staged.append((tmp, final))
    except BaseException:
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)
        raise
    for tmp, final in staged:
        os.replace(tmp, final)


def export_scenario(
    scenario: str | Path,
    out: str | Path,
    *,
    case: str | None = None,
    name: str | None = None,
    params: str = "compiled",
    force: bool = False,
    as_sampled: bool = False,
) -> Path:
    """:func:`export` of a packaged scenario id or a scenario file (and case), as
    ``timebound export``; the default ``name`` is :func:`default_name` of the id and case.
    Raises :class:`~timebound.scenarios.ScenarioError` for a bad scenario or case."""
    from ..scenarios import load_scenario

    scen = load_scenario(scenario)
    sid = f"{scen.paper}/{scen.id}" if scen.paper and not scen.id.startswith(scen.paper) else scen.id
    if case is not None:
        scen = scen.case(case)
    system, x0, cfg = scen.build()
    meta = {"scenario": str(scenario), "case": case, "title": scen.title, "equations": list(scen.equations), "paper": scen.paper, "scenario_id": sid}
    return export(system, cfg, out, name=name if name is not None else default_name("_".join(Path(str(scenario)).with_suffix("").parts[-2:]), case), params=params, force=force, x0=x0, as_sampled=as_sampled, meta=meta)
