"""A tuning study as data: which scenario, which gains over which ranges, which objectives,
which constraints, which budget, and how the chosen gains are verified.

A study is a :class:`TuneSpec` (pydantic, frozen), written as a TOML file (top-level keys are
the fields below, with ``[[gains]]``, ``[[objectives]]``, ``[[constraints]]`` entries and
``[initial]``, ``[context]``, ``[budget]``, ``[verify]`` tables) or built in Python.
Everything that changes a trial's result is in the spec: a spec fixes the study (every
suggestion, every evaluation) bit for bit.

Constraints (``kind``):

* ``"hypothesis"`` — one named hypothesis of a block's own guarantee
  (``block.settling_guarantee``, :mod:`timebound.guarantee`) must hold in every run of the
  trial's batch (e.g. FTDO's ``"mu4 >= sup|varpi|"``, FTSMDO's ``"eta > L and phi1 > M h(phi1)"``);
* ``"hypotheses"`` — every hypothesis of that guarantee but the ``waive``\\ d ones;
* ``"bound"`` — the guarantee's bound ``<= max`` seconds, over the scenario's own initial state
  (``over = "nominal"``) or the worst run of the batch (``over = "batch"``); the hypotheses in
  ``waive`` are not required for the bound to count (and the report says so);
* ``"settling_within_bound"`` — measured settling time ``<=`` that bound (plus one tick) in
  every run of the batch;
* ``"metric"`` — a measured metric (worst run) ``<= max``;
* ``"actuator"`` — the peak ``|u|`` (every tick, worst run and channel) ``<= limit``.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import pydantic
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..verify.spec import BoundSpec, ContextSpec, DisturbanceSpec, InitialSpec

__all__ = [
    "TuneSpecError",
    "GainRange",
    "Objective",
    "Constraint",
    "Budget",
    "ContextSpec",
    "VerifyStep",
    "TuneSpec",
    "METRICS",
    "load_tune_spec",
    "parse_tune_spec",
    "schema_markdown",
]

#: measured metrics (worst run of a trial's batch; per run the sum or max over channels)
METRICS: dict[str, str] = {
    "settling": "settling time (s from t0) of the tracked signal in the band `band` (last exit, every tick; max over channels)",
    "u_peak": "peak |u| over every tick (max over channels), N m or the plant's input unit",
    "iae": "integral of |e| over the horizon (saved grid, sum over channels)",
    "energy": "control energy, integral of u^2 over the horizon (saved grid, sum over channels)",
    "chattering": "chattering index: total variation of u per second (saved grid, sum over channels)",
    "final_error": "|e| at the final tick (max over channels)",
    "bound": "the verified block's settling-time bound (max over the batch; inf where not applicable)",
}


class TuneSpecError(ValueError):
    """A study config error naming the field, the value and the rule."""

    def __init__(self, field: str, value: Any, rule: str):
        self.field, self.value, self.rule = field, value, rule
        super().__init__(f"{field} = {value!r}: {rule}")


class _Strict(BaseModel):
    # no NaN or +-inf in any float field; a study file is also validated without coercion
    # (:func:`load_tune_spec`)
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


_PATH = r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)+$"


class GainRange(_Strict):
    """One searched gain: the scenario parameter at ``path`` (a dotted path into the scenario
    file, as in a case's overrides, e.g. ``controller.params.k1``) takes values in
    ``[low, high]``, sampled log-uniformly (``log = true``) or uniformly. A vector parameter
    gets the value in every entry, or in entry ``index`` only (the others keep the scenario's
    values). ``name`` is the label in reports (default: the path)."""

    name: str = ""
    path: str = Field(pattern=_PATH)
    low: float
    high: float
    log: bool = False
    index: int | None = Field(default=None, ge=0)

    @model_validator(mode="after")
    def _check(self):
        label = self.label
        if not (math.isfinite(self.low) and math.isfinite(self.high)):
            raise ValueError(f"gains[{label}]: low = {self.low!r}, high = {self.high!r}: must be finite")
        if not self.high > self.low:
            raise ValueError(f"gains[{label}].high = {self.high!r}: the range is empty; must be > low = {self.low!r}")
        if self.log and not self.low > 0:
            raise ValueError(f"gains[{label}].low = {self.low!r}: a log-scale range must have low > 0")
        return self

    @property
    def label(self) -> str:
        return self.name or (self.path if self.index is None else f"{self.path}[{self.index}]")


class Objective(_Strict):
    """Minimise (or maximise) a measured metric (:data:`METRICS`), worst run of the batch."""

    metric: Literal["settling", "u_peak", "iae", "energy", "chattering", "final_error", "bound"]
    direction: Literal["minimize", "maximize"] = "minimize"
    band: float | None = Field(default=None, gt=0)  # for "settling" (default: the study's band)
    # for "bound": whose guarantee, about which signal, with which hypotheses waived
    block: Literal["controller", "observer"] = "controller"
    signal: str | None = None
    waive: list[str] = Field(default_factory=list)

    @property
    def guarantee_signal(self) -> str:
        if self.signal:
            return self.signal
        return "e" if self.block == "controller" else "d_hat error"

    @property
    def label(self) -> str:
        if self.metric == "bound":
            return f"{self.block} bound"
        if self.metric == "settling" and self.band is not None:
            return f"settling ({self.band:g})"
        return self.metric


_BLOCK = Literal["controller", "observer"]


class _ConstraintBase(_Strict):
    label: str = ""
    block: _BLOCK = "controller"
    signal: str | None = None  # the guarantee's signal (default: "e" for the controller, "d_hat error" for an observer)

    @property
    def guarantee_signal(self) -> str:
        if self.signal:
            return self.signal
        return "e" if self.block == "controller" else "d_hat error"


class HypothesisConstraint(_ConstraintBase):
    kind: Literal["hypothesis"]
    name: str = Field(min_length=1)


class HypothesesConstraint(_ConstraintBase):
    kind: Literal["hypotheses"]
    waive: list[str] = Field(default_factory=list)


class BoundConstraint(_ConstraintBase):
    kind: Literal["bound"]
    max: float = Field(gt=0)
    over: Literal["nominal", "batch"] = "batch"
    waive: list[str] = Field(default_factory=list)


class SettlingWithinBound(_ConstraintBase):
    kind: Literal["settling_within_bound"]
    band: float | None = Field(default=None, gt=0)
    waive: list[str] = Field(default_factory=list)


class MetricConstraint(_Strict):
    kind: Literal["metric"]
    label: str = ""
    metric: Literal["settling", "u_peak", "iae", "energy", "chattering", "final_error"]
    max: float
    band: float | None = Field(default=None, gt=0)


class ActuatorConstraint(_Strict):
    kind: Literal["actuator"]
    label: str = ""
    limit: float = Field(gt=0)


Constraint = Annotated[
    HypothesisConstraint | HypothesesConstraint | BoundConstraint | SettlingWithinBound | MetricConstraint | ActuatorConstraint,
    Field(discriminator="kind"),
]
CONSTRAINT_KINDS = ("hypothesis", "hypotheses", "bound", "settling_within_bound", "metric", "actuator")
_CONSTRAINT_MODELS = (HypothesisConstraint, HypothesesConstraint, BoundConstraint, SettlingWithinBound, MetricConstraint, ActuatorConstraint)


class Budget(_Strict):
    """``trials`` in all (a resumed study counts the ones on disk); ``batch`` trials are asked
    of the sampler at a time and evaluated together (in parallel on Ray); ``sampler`` is
    Optuna's TPE (default; multi-objective too), NSGA-II or random search, seeded from the
    spec's ``seed`` and the trial number; the first ``startup_trials`` are random."""

    trials: int = Field(ge=1, le=100_000)
    batch: int = Field(default=1, ge=1, le=1024)
    sampler: Literal["tpe", "nsga2", "random"] = "tpe"
    startup_trials: int = Field(default=10, ge=0)


class VerifyStep(_Strict):
    """The verify campaign run on the chosen gains (:mod:`timebound.verify`), on the scenario
    file the study writes. ``bound = "theorem"`` verifies the block's own guarantee,
    ``"tuned"`` the bound the study constrained (the chosen trial's ``bound`` constraint value,
    as a constant: for a study that waives a hypothesis), ``"none"`` no bound, a number: that
    constant (e.g. a time the paper claims); ``bound_name`` says where a constant comes from."""

    runs: int = Field(default=1000, ge=1)
    seed: int | None = Field(default=None, ge=0)
    band: float | None = Field(default=None, gt=0)
    chunk_size: int = Field(default=250, ge=1)
    initial: InitialSpec | None = None
    disturbance: DisturbanceSpec = Field(default_factory=DisturbanceSpec)
    bound: Literal["theorem", "tuned", "none"] | Annotated[float, Field(gt=0)] = "theorem"
    bound_name: str = ""
    block: _BLOCK = "controller"
    signal: str = "e"
    t1: float | None = Field(default=None, gt=0)


class TuneSpec(_Strict):
    """One tuning study (see the module docstring)."""

    name: str = Field(default="tune", pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    scenario: str = Field(min_length=1)
    case: str | None = None
    overrides: dict[str, Any] = Field(default_factory=dict)
    seed: int = Field(default=0, ge=0)
    runs: int = Field(default=8, ge=1, le=100_000)
    band: float = Field(default=1e-3, gt=0)
    t1: float | None = Field(default=None, gt=0)
    dt: float | None = Field(default=None, gt=0)
    Ts: float | None = Field(default=None, gt=0)
    backend: Literal["auto", "xla", "native"] = "auto"
    initial: InitialSpec = Field(default_factory=lambda: InitialSpec(kind="nominal"))
    gains: list[GainRange] = Field(min_length=1)
    objectives: list[Objective] = Field(min_length=1)
    constraints: list[Constraint] = Field(default_factory=list)
    context: ContextSpec = Field(default_factory=ContextSpec)
    budget: Budget
    verify: VerifyStep | None = Field(default_factory=VerifyStep)

    @model_validator(mode="after")
    def _check(self):
        labels = [g.label for g in self.gains]
        dup = sorted({x for x in labels if labels.count(x) > 1})
        if dup:
            raise ValueError(f"gains: name {dup[0]!r} is used twice; every gain needs its own name")
        targets = [(g.path, g.index) for g in self.gains]
        for g in self.gains:
            if (g.path, None) in targets and g.index is not None:
                raise ValueError(f"gains[{g.label}].index = {g.index}: {g.path} is also searched as a whole")
            if g.path in self.overrides:
                raise ValueError(f"gains[{g.label}].path = {g.path!r}: also set in overrides; a searched gain is set by the study")
        if len({o.label for o in self.objectives}) != len(self.objectives):
            raise ValueError("objectives: the same metric is named twice")
        return self

    def fingerprint(self) -> str:
        """SHA-256 of the canonical JSON of everything that changes a trial (keys sorted;
        the verify step and the trial count are left out, so a study can be extended)."""
        data = self.model_dump(mode="json", exclude={"verify", "description"})
        data["budget"].pop("trials")
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()

    @property
    def bands(self) -> tuple[float, ...]:
        """Every band a metric or constraint reads (the study's ``band`` first)."""
        out = [self.band]
        for item in [*self.objectives, *self.constraints]:
            b = getattr(item, "band", None)
            if b is not None and b not in out:
                out.append(b)
        return tuple(out)

    def with_(self, **changes) -> TuneSpec:
        data = self.model_dump()
        data.update(changes)
        return parse_tune_spec(data)


def _first_error(exc: pydantic.ValidationError) -> TuneSpecError:
    err = exc.errors()[0]
    loc = [str(p) for p in err["loc"]]
    # a constraint of an unknown kind: name the allowed ones
    if err["type"] == "union_tag_invalid" or (loc and loc[0] == "constraints" and err["type"] == "union_tag_not_found"):
        field = ".".join(loc[:2]) + ".kind"
        return TuneSpecError(field, err.get("input", {}).get("kind") if isinstance(err.get("input"), dict) else err.get("input"),
                             f"unknown constraint kind; known: {list(CONSTRAINT_KINDS)}")
    from ..scenarios.registry import shown_field, validation_error

    if err["type"] != "value_error":
        field, value, rule = validation_error(exc, TuneSpec)
        if len(loc) > 2 and loc[0] == "constraints" and loc[2] in CONSTRAINT_KINDS:  # the union's tag, not a field
            field = ".".join([*loc[:2], *loc[3:]])
        return TuneSpecError(field, value, rule)
    msg = err["msg"].removeprefix("Value error, ")
    field = shown_field(tuple(err["loc"])) if loc else "<spec>"
    value = err.get("input")
    return TuneSpecError(field, value if not isinstance(value, dict) else "...", msg) if loc else _ValueOnly(msg)


class _ValueOnly(TuneSpecError):
    """A cross-field rule whose message already names the field and value."""

    def __init__(self, msg: str):
        ValueError.__init__(self, msg)
        self.field, self.value, self.rule = "<spec>", None, msg


def parse_tune_spec(data: Any, source: str = "<data>", *, base_dir: Path | None = None, strict: bool = False) -> TuneSpec:
    """Validate a mapping as a :class:`TuneSpec`; raises :class:`TuneSpecError` only. A
    relative scenario path ending in ``.toml`` is taken relative to ``base_dir``.
    ``strict=True`` (a file's content) accepts no coercion (``"2"`` is not an integer,
    ``"yes"`` not a boolean; an integer is accepted where a float is expected)."""
    if not isinstance(data, dict):
        raise TuneSpecError(source, type(data).__name__, "a tuning study must be a table")
    data = dict(data)
    scen = data.get("scenario")
    if base_dir is not None and isinstance(scen, str) and scen.endswith(".toml") and not Path(scen).is_absolute():
        data["scenario"] = str((base_dir / scen).resolve())
    try:
        return TuneSpec.model_validate(data, strict=strict)
    except pydantic.ValidationError as exc:
        raise _first_error(exc) from None


def load_tune_spec(path) -> TuneSpec:
    """Read a study TOML file (see the module docstring)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise TuneSpecError("spec", str(p), f"cannot be read ({exc.strerror or exc})") from None
    try:
        data = tomllib.loads(raw.decode("utf-8-sig"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise TuneSpecError("spec", str(p), f"invalid TOML: {exc}") from None
    return parse_tune_spec(data, str(p), base_dir=p.resolve().parent, strict=True)


def schema_markdown() -> str:
    """The study-file reference page (``docs/study-schema.md``), from the models above."""
    from ..scenarios.catalogue import model_tables_markdown

    intro = (
        "A tuning study is one TOML file, run by `timebound tune STUDY.toml` (resumable: its `--out` folder holds "
        "the Optuna study, bound to this study's spec, seed, scenario and code version). Its top-level keys are "
        "the fields of `TuneSpec`, with `[[gains]]`, `[[objectives]]`, `[[constraints]]` entries and the "
        "`[initial]`, `[context]`, `[budget]`, `[verify]` tables below. A constraint's `kind` selects its table; "
        "the metrics are `settling`, `u_peak`, `iae`, `energy`, `chattering`, `final_error` and `bound`.\n\n"
        "The file is read strictly, as scenario files are: unknown keys are errors that list the accepted ones; "
        "no value is coerced (`trials = \"2\"`, `log = \"yes\"` are errors; an integer is accepted where a "
        "number is expected); every number must be finite. An error names the field, the value and the rule, "
        "and the command exits 2 with nothing computed."
    )
    tables = [
        ("TuneSpec", TuneSpec, "the top level of the file"),
        ("GainRange", GainRange, "each `[[gains]]`"),
        ("Objective", Objective, "each `[[objectives]]`"),
        *[(m.__name__, m, f"a `[[constraints]]` entry with `kind = \"{k}\"`") for k, m in zip(CONSTRAINT_KINDS, _CONSTRAINT_MODELS)],
        ("Budget", Budget, "`[budget]`"),
        ("ContextSpec", ContextSpec, "`[context]`: bounds the blocks' guarantees may need"),
        ("VerifyStep", VerifyStep, "`[verify]`: the campaign run on the chosen gains"),
        ("InitialSpec", InitialSpec, "`[initial]` (and `[verify.initial]`): the initial states of a trial's batch"),
        ("DisturbanceSpec", DisturbanceSpec, "`[verify.disturbance]`"),
    ]
    return model_tables_markdown("Study file schema", "timebound.tune.spec", intro, tables)
