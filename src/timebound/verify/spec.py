"""A verify campaign as data: which scenario, how many runs, how initial conditions,
disturbances and gains are sampled, which band and which bound.

A campaign is a :class:`VerifySpec` (pydantic, frozen). It is written as a TOML file
(top-level keys are the fields below, with ``[initial]``, ``[disturbance]``, ``[bound]``
tables and ``[[gains]]`` entries) or built in Python. Everything that changes a run's
result is in the spec, so a spec and its seed fix the summary bit for bit.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import pydantic
from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = ["InitialSpec", "DisturbanceSpec", "GainSpec", "BoundSpec", "ContextSpec", "VerifySpec", "load_verify_spec", "VerifySpecError",
           "schema_markdown"]


class VerifySpecError(ValueError):
    """A campaign config error naming the field, the value and the rule."""

    def __init__(self, field: str, value: Any, rule: str):
        self.field, self.value, self.rule = field, value, rule
        super().__init__(f"{field} = {value!r}: {rule}")


class _Strict(BaseModel):
    # a campaign file is validated strictly (no "16" for 16, no true for 1) and every float
    # field refuses NaN and +-inf; see :func:`load_verify_spec`
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class InitialSpec(_Strict):
    """Initial conditions ``x0 = center + dx`` with ``dx`` nonzero on ``components`` only.

    * ``kind = "box"``: ``dx_i`` uniform in ``[-half_width_i, half_width_i]``;
    * ``kind = "ball"``: ``dx`` uniform in the Euclidean ball of ``radius``;
    * ``kind = "log_radii"``: ``n_radii`` log-spaced radii from ``radius_min`` to
      ``radius_max`` (run ``k`` takes radius number ``k mod n_radii``), each with a direction
      uniform on the unit sphere; with ``relative = true`` the radii are multiples of the
      nominal error ``||(initial_state - center)[components]||``;
    * ``kind = "nominal"``: every run starts at the scenario's ``initial_state``.

    ``center = "reference"`` is the reference state at ``t0`` (``[r, r', ..., r^(k-1)]`` for
    a plant whose state is its tracked output and ``k - 1`` of its derivatives, as for
    manipulators and integrator chains), ``"initial"`` the scenario's ``initial_state``,
    or an explicit vector. ``components = "position"`` perturbs the tracked output only.
    """

    kind: Literal["box", "ball", "log_radii", "nominal"] = "box"
    components: Literal["position", "full"] | list[int] = "position"
    center: Literal["reference", "initial"] | list[float] = "reference"
    half_width: float | list[float] | None = Field(default=None)
    radius: float | None = Field(default=None, gt=0)
    radius_min: float | None = Field(default=None, gt=0)
    radius_max: float | None = Field(default=None, gt=0)
    relative: bool = True
    n_radii: int = Field(default=13, ge=1)

    @model_validator(mode="after")
    def _check(self):
        if self.kind == "box":
            if self.half_width is None:
                raise ValueError("initial.half_width is required for kind = 'box'")
            hw = self.half_width if isinstance(self.half_width, list) else [self.half_width]
            if any(not h > 0 for h in hw):
                raise ValueError(f"initial.half_width = {self.half_width!r}: every half width must be > 0")
        if self.kind == "ball" and self.radius is None:
            raise ValueError("initial.radius is required for kind = 'ball'")
        if self.kind == "log_radii":
            if self.radius_min is None or self.radius_max is None:
                raise ValueError("initial.radius_min and initial.radius_max are required for kind = 'log_radii'")
            if not self.radius_max >= self.radius_min:
                raise ValueError(f"initial.radius_max = {self.radius_max!r}: must be >= radius_min = {self.radius_min!r}")
        return self


class DisturbanceSpec(_Strict):
    """Disturbances sampled per run, ``|w| <= amplitude`` and ``|w'| <= rate`` per channel.

    * ``kind = "scenario"``: the scenario's own disturbance (not sampled);
    * ``kind = "none"``: no disturbance;
    * ``kind = "constant"``: a bias uniform in ``[-amplitude, amplitude]``;
    * ``kind = "multisine"``: ``n_tones`` sinusoids per channel with log-uniform frequencies
      in ``[omega_min, omega_max]``, uniform phases and random weights, scaled so that the
      sum of amplitudes is ``min(amplitude, rate / mean frequency)`` -- the tighter of the
      two bounds is reached by the envelope (see :class:`BoundedMultiSine`).

    ``mode = "add"`` adds the sample to the scenario's disturbance; ``"replace"`` (default)
    replaces it.
    """

    kind: Literal["scenario", "none", "constant", "multisine"] = "scenario"
    amplitude: float | list[float] = 0.0
    rate: float | list[float] | None = None
    n_tones: int = Field(default=4, ge=1)
    omega_min: float = Field(default=0.1, gt=0)
    omega_max: float = Field(default=50.0, gt=0)
    mode: Literal["replace", "add"] = "replace"

    @model_validator(mode="after")
    def _check(self):
        amp = self.amplitude if isinstance(self.amplitude, list) else [self.amplitude]
        if any(a < 0 for a in amp):
            raise ValueError(f"disturbance.amplitude = {self.amplitude!r}: must be >= 0")
        if self.kind == "multisine":
            if self.rate is None:
                raise ValueError("disturbance.rate (bound on |dw/dt|) is required for kind = 'multisine'")
            rate = self.rate if isinstance(self.rate, list) else [self.rate]
            if any(r < 0 for r in rate):
                raise ValueError(f"disturbance.rate = {self.rate!r}: must be >= 0")
            if not self.omega_max >= self.omega_min:
                raise ValueError(f"disturbance.omega_max = {self.omega_max!r}: must be >= omega_min = {self.omega_min!r}")
        return self


class GainSpec(_Strict):
    """Multiply the array leaf at ``path`` (attribute path from the closed loop, e.g.
    ``controller.k1``) by a per-run factor, log-uniform (``log = true``) or uniform in
    ``[low, high]``. Fields derived from that gain in a block's ``__init__`` are not
    recomputed; sample only primary gains."""

    path: str = Field(min_length=1, pattern=r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")
    low: float = Field(gt=0)
    high: float = Field(gt=0)
    log: bool = True

    @model_validator(mode="after")
    def _check(self):
        if not self.high >= self.low:
            raise ValueError(f"gains[{self.path}].high = {self.high!r}: must be >= low = {self.low!r}")
        return self


class BoundSpec(_Strict):
    """The theoretical bound per run: ``"auto"`` asks the verified block for its own theorem
    (``block.settling_guarantee``, see :mod:`timebound.verify.providers`; ``block`` is the
    loop's ``"controller"`` or ``"observer"``), ``"constant"`` uses ``value`` (e.g. a
    predefined time ``Tc``), ``"none"`` records no bound."""

    kind: Literal["auto", "constant", "none"] = "auto"
    block: Literal["controller", "observer"] = "controller"
    value: float | None = Field(default=None, gt=0)
    name: str = ""

    @model_validator(mode="after")
    def _check(self):
        if self.kind == "constant" and self.value is None:
            raise ValueError("bound.value is required for kind = 'constant'")
        return self


_Nonnegative = Annotated[float, Field(ge=0)]


class ContextSpec(_Strict):
    """What the blocks' guarantees may need that the loop does not say in closed form
    (:class:`~timebound.guarantee.GuaranteeContext`): ``disturbance_bound`` and
    ``disturbance_rate_bound`` bound ``sup_t ||w(t)||_2`` and ``sup_t ||w'(t)||_2`` of the
    exogenous disturbance; ``lumped_bound`` and ``lumped_rate_bound`` (one value, or one per
    channel) bound the lumped disturbance an observer estimates and its rate (``sup|varpi|``
    of wang2024's FTDO, ``L >= sup|D'|`` of auv2019's Lemma 3). A bound the disturbance blocks
    give in closed form (:meth:`~timebound.signals.AbstractDisturbance.amplitude_bound`) is
    used instead of the declared one (:func:`~timebound.verify.providers.context_for`)."""

    disturbance_bound: _Nonnegative | None = None
    disturbance_rate_bound: _Nonnegative | None = None
    lumped_bound: _Nonnegative | list[_Nonnegative] | None = None
    lumped_rate_bound: _Nonnegative | list[_Nonnegative] | None = None


class VerifySpec(_Strict):
    """One verify campaign (see the module docstring).

    ``signal`` is the quantity whose settling is verified: ``"e"`` (default) the tracking
    error ``position - reference``, tracked online by the simulator at every tick; any other
    name is a recorded signal of the closed loop (e.g. a controller's sliding variable
    ``"S"``), then every tick is saved and the last exit from each band is taken from the
    saved ticks (the same tick resolution, more memory per chunk). The verified block's
    guarantee is asked for that signal (a reaching-time theorem bounds ``S``, not ``e``).
    """

    name: str = Field(default="verify", pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    scenario: str = Field(min_length=1)
    case: str | None = None
    overrides: dict[str, Any] = Field(default_factory=dict)
    runs: int = Field(ge=1)
    seed: int = Field(default=0, ge=0)
    chunk_size: int = Field(default=256, ge=1)
    band: float = Field(gt=0)
    signal: str = Field(default="e", pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")
    ladder: int = Field(default=7, ge=1, le=16)
    t1: float | None = Field(default=None, gt=0)
    dt: float | None = Field(default=None, gt=0)
    Ts: float | None = Field(default=None, gt=0)
    initial: InitialSpec = Field(default_factory=lambda: InitialSpec(kind="nominal"))
    disturbance: DisturbanceSpec = Field(default_factory=DisturbanceSpec)
    gains: list[GainSpec] = Field(default_factory=list)
    bound: BoundSpec = Field(default_factory=BoundSpec)
    explain_max: int = Field(default=64, ge=0)
    refine: int = Field(default=4, ge=2)
    context: ContextSpec = Field(default_factory=ContextSpec)

    @property
    def bands(self) -> tuple[float, ...]:
        """The settling bands tracked online: ``band * 10^j`` for ``j < ladder``. The first is
        the verified band; the coarser ones give the error floor a run reaches (used to
        explain violations)."""
        return tuple(self.band * 10.0**j for j in range(self.ladder))

    @property
    def n_chunks(self) -> int:
        return -(-self.runs // self.chunk_size)

    def fingerprint(self) -> str:
        """SHA-256 of the canonical JSON of the spec (keys sorted)."""
        data = self.model_dump(mode="json")
        if data["bound"]["block"] == "controller":  # the default: fingerprints of earlier campaigns stay valid
            del data["bound"]["block"]
        if data["context"] == ContextSpec().model_dump(mode="json"):  # likewise
            del data["context"]
        text = json.dumps(data, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def with_(self, **changes) -> VerifySpec:
        """A copy with some fields changed (validated)."""
        data = self.model_dump()
        data.update(changes)
        return parse_verify_spec(data)


def parse_verify_spec(data: Any, source: str = "<data>", *, strict: bool = False) -> VerifySpec:
    """Validate a mapping as a :class:`VerifySpec`; raises :class:`VerifySpecError` only.
    ``strict=True`` (a file's content) accepts no coercion: a string is not a number, a
    boolean not an integer; an integer is accepted where a float is expected."""
    if not isinstance(data, dict):
        raise VerifySpecError("<root>", type(data).__name__, f"{source}: a campaign must be a table")
    try:
        return VerifySpec.model_validate(data, strict=strict)
    except pydantic.ValidationError as exc:
        from ..scenarios.registry import validation_error

        raise VerifySpecError(*validation_error(exc, VerifySpec)) from None


def load_verify_spec(path: str | Path) -> VerifySpec:
    """Read a campaign TOML file."""
    p = Path(path)
    return parse_verify_spec(read_campaign_toml(p), str(p), strict=True)


def read_campaign_toml(p: Path) -> dict:
    """The table of TOML file ``p`` (UTF-8, an optional BOM), or a :class:`VerifySpecError`
    naming the file: missing, unreadable, not UTF-8, not TOML."""
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise VerifySpecError("campaign", str(p), "no such file") from None
    except OSError as exc:
        raise VerifySpecError("campaign", str(p), f"cannot be read ({exc.strerror or exc})") from None
    try:
        return tomllib.loads(raw.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise VerifySpecError("<file>", str(p), f"is not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise VerifySpecError("<file>", str(p), f"invalid TOML: {exc}") from None


def schema_markdown() -> str:
    """The campaign-file reference page (``docs/campaign-schema.md``), from the models above."""
    from ..scenarios.catalogue import model_tables_markdown

    intro = (
        "A verify campaign is one TOML file: `timebound verify CAMPAIGN.toml` runs it, `timebound falsify "
        "CAMPAIGN.toml` searches it for a counterexample (a `.toml` file with both `runs` and `scenario` at the top "
        "level is read as a campaign, any other as a scenario). Its top-level keys are the fields of `VerifySpec`, "
        "with the `[initial]`, `[disturbance]`, `[bound]` and `[context]` tables and `[[gains]]` entries below; the campaign "
        "and its seed fix every run bit for bit.\n\n"
        "The file is read strictly, as scenario files are: unknown keys are errors that list the accepted ones; "
        "no value is coerced (`runs = \"16\"`, `runs = true` and `log = \"yes\"` are errors; an integer is "
        "accepted where a number is expected); every number must be finite (`nan`, `inf` are refused). An error "
        "names the field, the value and the rule, and the command exits 2 with nothing computed."
    )
    tables = [
        ("VerifySpec", VerifySpec, "the top level of the file"),
        ("InitialSpec", InitialSpec, "`[initial]`: the initial conditions sampled per run"),
        ("DisturbanceSpec", DisturbanceSpec, "`[disturbance]`: the disturbance sampled per run"),
        ("GainSpec", GainSpec, "each `[[gains]]`: a gain multiplied by a sampled factor"),
        ("BoundSpec", BoundSpec, "`[bound]`: the bound each run is checked against"),
        ("ContextSpec", ContextSpec, "`[context]`: bounds the blocks' guarantees may need that the loop does not give"),
    ]
    return model_tables_markdown("Campaign file schema", "timebound.verify.spec", intro, tables)
