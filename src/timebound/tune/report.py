"""Closing the loop: the chosen gains as a scenario file, the verify campaign on that file,
the Pareto figure and the report (Markdown and JSON)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..outputs import atomic_write, write_text_atomic
from .toml_out import dumps

if TYPE_CHECKING:  # study imports this module: the annotation only
    from .study import TuneOutcome

__all__ = ["close_the_loop", "write_tuned_scenario", "pareto_figure", "infeasible_message"]


def _plugins_from(scenario: str, plugins: list[str]) -> list[str]:
    """The ``plugins`` of a scenario file as the tuned file (written elsewhere) must name them:
    a plugin file or module found beside the original scenario file becomes its absolute
    path; an installed module's name stays."""
    if not scenario.endswith(".toml"):
        return list(plugins)
    where = Path(scenario).resolve().parent
    out = []
    for p in plugins:
        cand = where / (p if p.endswith(".py") else f"{p.replace('.', '/')}.py")
        out.append(str(cand.resolve()) if not Path(p).is_absolute() and cand.is_file() else p)
    return out


def write_tuned_scenario(problem, params: dict[str, float], path: Path, *, study: str, trial: int) -> Path:
    """The problem's scenario (case and overrides applied) with ``params`` as a TOML file
    that ``load_scenario`` reads back to the same loop (checked)."""
    from ..scenarios import load_scenario

    scen = problem.scenario_for(params)
    data = scen.model_dump()
    gains = ", ".join(f"{k} = {v:.6g}" for k, v in params.items())
    data["id"] = f"{scen.id}_tuned".replace("/", "_")
    data["title"] = f"{scen.title} (gains tuned: {gains})"
    data["description"] = (f"{scen.description} Gains chosen by `timebound tune` (study {study!r}, trial {trial}): {gains}. "
                           "The paper's claims are not carried over: they are about the paper's gains.").strip()
    data["flags"] = list(data.get("flags", [])) + [
        {"item": path_, "tag": "DEVIATION", "value": value, "note": f"chosen by timebound tune, study {study!r}, trial {trial}"}
        for path_, value in problem.overrides_for(params).items()
    ]
    if data.get("plugins"):
        data["plugins"] = _plugins_from(problem.spec.scenario, data["plugins"])
    data = {k: v for k, v in data.items() if v is not None and v != "" and v != [] and k not in ("cases", "claims", "paper_title")}
    text = dumps(data)
    write_text_atomic(path, text)
    back = load_scenario(path)
    want = scen.model_dump()
    for key in ("plant", "controller", "reference", "observer", "actuator", "disturbance", "sensor", "simulation", "initial_state"):
        if back.model_dump()[key] != want[key]:
            raise RuntimeError(f"tuned scenario {path}: {key} does not read back as written")  # pragma: no cover
    return path


def pareto_figure(outcome, path: Path) -> list[Path]:
    """Every trial's objectives (two first objectives; one objective: against the trial
    number), infeasible ones crossed, the feasible front joined, the chosen trial starred."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = outcome.spec
    recs = outcome.trials
    labels = [o.label for o in spec.objectives]
    fig, ax = plt.subplots(figsize=(6, 4.2))
    feas = [r for r in recs if r.evaluation.feasible]
    infe = [r for r in recs if not r.evaluation.feasible]

    # one objective: against the first constraint with a limit (the trade-off the limit
    # cuts), else against the trial number
    axis_c = None
    if len(labels) == 1 and recs:
        for j, c in enumerate(recs[0].evaluation.constraints):
            if c.kind not in ("status",) and c.limit is not None and c.kind != "settling_within_bound":
                axis_c = j
                break

    def xy(rs):
        if len(labels) == 1:
            ys = [r.evaluation.objectives[0] for r in rs]
            if axis_c is None:
                return [r.number for r in rs], ys
            return [r.evaluation.constraints[axis_c].measured for r in rs], ys
        return [r.evaluation.objectives[0] for r in rs], [r.evaluation.objectives[1] for r in rs]

    def finite(xs, ys):
        pts = [(x, y) for x, y in zip(xs, ys) if math.isfinite(x) and math.isfinite(y)]
        return [p[0] for p in pts], [p[1] for p in pts]

    ax.scatter(*finite(*xy(infe)), marker="x", color="0.6", label=f"infeasible ({len(infe)})")
    ax.scatter(*finite(*xy(feas)), marker="o", color="C0", s=18, label=f"feasible ({len(feas)})")
    front = [outcome.trial(n) for n in outcome.front]
    if front and len(labels) > 1:
        fx, fy = xy(front)
        order = np.argsort(fx)
        ax.plot(np.asarray(fx)[order], np.asarray(fy)[order], "-o", color="C3", ms=4, label=f"Pareto front ({len(front)})")
    if outcome.chosen is not None:
        cx, cy = xy([outcome.trial(outcome.chosen)])
        ax.scatter(cx, cy, marker="*", s=220, color="C1", zorder=5, label=f"chosen (trial {outcome.chosen})")
    if len(labels) == 1:
        if axis_c is None:
            ax.set_xlabel("trial")
        else:
            c0 = recs[0].evaluation.constraints[axis_c]
            ax.axvline(c0.limit, color="k", ls="--", lw=1, label=f"limit {c0.limit:g}")
            ax.set_xlabel(c0.label.rsplit("<=", 1)[0].strip() if "<=" in c0.label else c0.label)
        ax.set_ylabel(labels[0])
    else:
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
    ys = [v for r in recs for v in r.evaluation.objectives[-1:] if math.isfinite(v) and v > 0]
    if ys and max(ys) / min(ys) > 100:
        ax.set_yscale("log")
    xs = [x for x in finite(*xy(recs))[0] if x > 0]
    if len(labels) > 1 and xs and max(xs) / min(xs) > 100:
        ax.set_xscale("log")
    ax.set_title(f"timebound tune: {spec.name}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths = []
    for ext in ("png",):
        p = path.with_suffix(f".{ext}")
        atomic_write(p, lambda tmp, ext=ext: fig.savefig(tmp, dpi=130, format=ext), suffix=f".{ext}")
        paths.append(p)
    plt.close(fig)
    return paths


def _verify_spec(outcome, scenario_path: Path):
    from ..verify.spec import VerifySpec

    spec, v = outcome.spec, outcome.spec.verify
    ev = outcome.trial(outcome.chosen).evaluation
    bound: dict = {"kind": "auto", "block": v.block}
    if isinstance(v.bound, float):
        bound = {"kind": "constant", "value": v.bound, "name": v.bound_name or f"constant bound {v.bound:g} s"}
    elif v.bound == "none":
        bound = {"kind": "none"}
    elif v.bound == "tuned":
        vals = [c.measured for c in ev.constraints if c.kind == "bound" and math.isfinite(c.measured)]
        if not vals:
            raise ValueError("verify.bound = 'tuned' needs a 'bound' constraint with a finite value at the chosen gains")
        bound = {"kind": "constant", "value": float(max(vals)), "name": f"bound constrained by the study (trial {outcome.chosen})"}
    data = {
        "name": f"{spec.name}-verify",
        "description": f"verify campaign on the gains chosen by study {spec.name!r}",
        "scenario": str(scenario_path),
        "runs": v.runs,
        "seed": spec.seed + 1 if v.seed is None else v.seed,
        "band": v.band or spec.band,
        "chunk_size": min(v.chunk_size, v.runs),
        "initial": (v.initial or spec.initial).model_dump(),
        "disturbance": v.disturbance.model_dump(),
        "bound": bound,
        "signal": v.signal,
    }
    for k in ("t1",):
        if getattr(v, k) is not None:
            data[k] = getattr(v, k)
    for k in ("dt", "Ts"):
        if getattr(spec, k) is not None:
            data[k] = getattr(spec, k)
    return VerifySpec.model_validate(data)


def _verdict(counts: dict[str, int]) -> str:
    bad = counts.get("violation", 0) + counts.get("failed", 0)
    n = sum(counts.values())
    if bad:
        return f"violated in {bad} of {n} runs"
    if counts.get("inconclusive", 0):
        return f"inconclusive in {counts['inconclusive']} of {n} runs"
    if counts.get("ok", 0) == n:
        return f"holds in all {n} runs"
    return f"no bound in {counts.get('no_bound', 0)} of {n} runs (nothing violated)"


def close_the_loop(outcome, problem, *, verify: bool, wall_s: float):
    out = outcome.out_dir
    files = dict(outcome.files)
    files["figure"] = pareto_figure(outcome, out / "pareto")[0]
    counts = verdict = None
    if outcome.chosen is not None:
        r = outcome.trial(outcome.chosen)
        files["scenario"] = write_tuned_scenario(problem, r.params, out / "tuned_scenario.toml", study=outcome.spec.name, trial=r.number)
        if verify and outcome.spec.verify is not None:
            from ..verify import Campaign, run_verify

            vspec = _verify_spec(outcome, files["scenario"])
            res = run_verify(Campaign.from_spec(vspec), out / "verify", progress=False)
            counts = res.counts()
            verdict = _verdict(counts)
            files["verify"] = res.summary_path
            summary = res.summary
            worst = summary.sort_values("margin").iloc[0] if "margin" in summary and summary["margin"].notna().any() else None
            counts = dict(counts)
            if worst is not None:
                verdict += f"; least margin {float(worst['margin']):.4g} s (run {int(worst['run'])}, settling {float(worst['settling']):.4g} s, bound {float(worst['bound']):.4g} s)"
    outcome = dataclasses.replace(outcome, files=files, verify_counts=counts, verify_verdict=verdict, wall_s=wall_s)
    files["report"] = write_text_atomic(out / "report.md", report_text(outcome))
    files["result"] = write_text_atomic(out / "result.json", json.dumps(result_json(outcome), indent=2, sort_keys=True))
    return dataclasses.replace(outcome, files=files)


def result_json(outcome) -> dict:
    spec = outcome.spec
    d = {
        "study": spec.name,
        "trials": len(outcome.trials),
        "feasible_trials": sum(r.evaluation.feasible for r in outcome.trials),
        "front": list(outcome.front),
        "chosen": outcome.chosen,
        "objectives": [o.label for o in spec.objectives],
        "verify_counts": outcome.verify_counts,
        "verify_verdict": outcome.verify_verdict,
        "converted_leaves": list(outcome.converted),
    }
    if outcome.chosen is not None:
        ev = outcome.trial(outcome.chosen).evaluation
        d["gains"] = ev.params
        d["objective_values"] = list(ev.objectives)
        d["constraints"] = [c.to_dict() for c in ev.constraints]
        d["active_constraints"] = outcome.active_constraints()
    else:
        d["closest"] = outcome.closest
        d["binding"] = outcome.binding
        if outcome.closest is not None:
            d["closest_gains"] = outcome.trial(outcome.closest).params
    return json.loads(json.dumps(d, default=lambda x: str(x)))


def report_text(outcome) -> str:
    spec = outcome.spec
    n = len(outcome.trials)
    nf = sum(r.evaluation.feasible for r in outcome.trials)
    lines = [f"# timebound tune: {spec.name}", ""]
    if spec.description:
        lines += [spec.description, ""]
    lines += [
        f"Scenario `{spec.scenario}`" + (f", case `{spec.case}`" if spec.case else "") + f"; {spec.runs} initial states per trial (worst case), seed {spec.seed}; "
        f"{n} trials ({nf} feasible), sampler {spec.budget.sampler}, batch {spec.budget.batch}; {outcome.wall_s:.1f} s.",
        "",
    ]
    if outcome.chosen is None:
        lines += ["**Infeasible.** " + infeasible_message(outcome), ""]
        return "\n".join(lines) + "\n"
    ev = outcome.trial(outcome.chosen).evaluation
    lines += [f"## Chosen gains (trial {outcome.chosen})", "", "| gain | value | range |", "|---|---|---|"]
    for g in spec.gains:
        lines.append(f"| {g.label} | {ev.params[g.label]:.6g} | [{g.low:g}, {g.high:g}]{' log' if g.log else ''} |")
    lines += ["", "| objective | value (worst run) |", "|---|---|"]
    for o, v in zip(spec.objectives, ev.objectives):
        lines.append(f"| {o.direction} {o.label} | {v:.6g} |")
    active = set(outcome.active_constraints())
    lines += ["", "## Constraints at the chosen gains", "", "| constraint | measured | limit | slack | active | detail |", "|---|---|---|---|---|---|"]
    for c in ev.constraints:
        lim = "holds" if c.limit is None else f"{c.limit:g}"
        slack = "" if c.limit is None or c.kind == "status" else f"{-c.violation:.3g}"
        lines.append(f"| {c.label} | {c.measured:.6g} | {lim} | {slack} | {'yes' if c.label in active else ''} | {c.detail} |")
    if len(spec.objectives) > 1:
        lines += ["", f"Pareto front: trials {list(outcome.front)}; the chosen one has the least sum of objectives scaled to [0, 1] over the front."]
    lines += ["", f"Figure: `{Path(outcome.files['figure']).name}`. Scenario file: `{Path(outcome.files['scenario']).name}`."]
    if outcome.verify_verdict is not None:
        lines += ["", "## Verification", "", f"`verify` on the tuned scenario: **{outcome.verify_verdict}**; verdicts {outcome.verify_counts}."]
    if outcome.converted:
        lines += ["", f"Note: {len(outcome.converted)} searched value(s) reach the loop as Python numbers and were converted to array leaves."]
    return "\n".join(lines) + "\n"


def infeasible_message(outcome: TuneOutcome) -> str:
    """What an infeasible study says: the closest candidate and the binding constraint."""
    if outcome.closest is None:
        return "no trial finished"
    r = outcome.trial(outcome.closest)
    gains = ", ".join(f"{k} = {v:.6g}" for k, v in r.params.items())
    return (f"no feasible candidate in {len(outcome.trials)} trials; closest: trial {r.number} ({gains}); "
            f"binding constraint: {outcome.binding}")
