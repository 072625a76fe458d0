"""Scenario model (pydantic v2): what to simulate, how, and what to record.

A scenario is a JSON file. Its JSON Schema is generated from these models
(:func:`scenario_json_schema`) and published as ``scenarios/scenario.schema.json``.

Format (times in s)::

    {
      "name": "two masses",
      "start_time": 0.0, "stop_time": 2.0, "step": 0.001,
      "components": {
        "m1": {"fmu": "toys/Mass.fmu", "parameters": {"m": 1.0}},
        "ctl": {"fmu": "Controller", "step": 0.01}
      },
      "connections": [{"from": "m1.x", "to": "ctl.y"}, {"from": "ctl.u", "to": "m1.F"}],
      "inputs": [{"to": "m1.F_ext", "file": "force.csv", "column": "F", "unit": "N"}],
      "algorithm": {"name": "iterative", "acceleration": "iqn-ils"},
      "initialisation": {"settle": {"duration": 1.0}},
      "recording": {"signals": ["m1.x", "ctl.u"], "interval": 0.001},
      "kpis": [{"name": "x_rms", "kind": "rms", "signal": "m1.x"}],
      "plots": [{"signals": ["m1.x"], "fft": true}]
    }

``fmu`` is either a path ending in ``.fmu`` (relative to the scenario file) or the name of a
built-in FMU that the caller's resolver turns into a path.  Connections are a list of
``{"from": "component.output", "to": "component.input"}`` objects.
"""

from __future__ import annotations

import copy
import json
import math
import re
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from mr_cosim.orchestrator.errors import Issue, ScenarioError

_NAME = r"^[A-Za-z_][A-Za-z0-9_]*$"
_SIGNAL = r"^[A-Za-z_][A-Za-z0-9_]*\.[^\s]+$"
#: Relative tolerance used when checking that a step is an integer multiple of the base step.
_RATIO_RTOL = 1e-9

ParamValue = bool | int | float | str


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True)


class ComponentSpec(_Strict):
    """One FMU instance."""

    fmu: str = Field(description="Built-in FMU name, or a path to a .fmu relative to the scenario file.")
    parameters: dict[str, ParamValue] = Field(
        default_factory=dict,
        description="Start values set before initialisation: parameters, or constant values of inputs.",
    )
    step: float | None = Field(
        default=None,
        gt=0,
        description="Communication step [s]; an integer multiple of the scenario's base step (default: the base step).",
    )
    feedthrough: bool | None = Field(
        default=None,
        description="Override the ModelStructure: false = no output depends directly on an input "
        "(outputs are states), true = every output depends on every input. null = read the FMU.",
    )
    description: str | None = None


class Connection(_Strict):
    """``from`` an output of one component ``to`` an input of another (``"comp.variable"``)."""

    from_: str = Field(alias="from", pattern=_SIGNAL, description="Source: component.output")
    to: str = Field(pattern=_SIGNAL, description="Destination: component.input")

    @property
    def source(self) -> tuple[str, str]:
        comp, var = self.from_.split(".", 1)
        return comp, var

    @property
    def target(self) -> tuple[str, str]:
        comp, var = self.to.split(".", 1)
        return comp, var

    def label(self) -> str:
        return f"{self.from_} -> {self.to}"


class SignalInputSpec(_Strict):
    """An input driven by a column of a CSV or Parquet file (applied at every communication point).

    Model time ``t = time_scale * t_file + time_shift``; value ``scale * column + offset``.
    """

    to: str = Field(pattern=_SIGNAL, description="Driven input: component.input")
    file: str = Field(description="CSV (.csv) or Parquet (.parquet/.pq) file, relative to the scenario file.")
    column: str | None = Field(default=None, description="Value column; default: the input's variable name.")
    time_column: str = Field(
        default="time",
        description="Time column [s] (non-decreasing; a time repeated "
        "once is an event: the second row holds from that time on).",
    )
    interpolation: Literal["linear", "hold"] | None = Field(
        default=None,
        description="Between rows: 'linear', or 'hold' the last row (zero-order hold). "
        "Default: linear for Real inputs, hold for Integer/Boolean/Enumeration inputs (which must hold).",
    )
    time_shift: float = Field(default=0.0, description="Added to the scaled file time [s].")
    time_scale: float = Field(default=1.0, gt=0, description="File time unit in seconds (e.g. 0.001 for ms).")
    scale: float = Field(default=1.0, description="Factor applied to the column values.")
    offset: float = Field(default=0.0, description="Added to the scaled values (in the input's unit).")
    unit: str | None = Field(
        default=None,
        description="Unit of the scaled values; must equal the unit the FMU declares for the "
        "input (no conversion). Not stated: the FMU's unit is assumed (cosim validate says so).",
    )

    @property
    def target(self) -> tuple[str, str]:
        comp, var = self.to.split(".", 1)
        return comp, var


class JacobiSpec(_Strict):
    """Every due component takes its inputs from the outputs at the start of the step."""

    name: Literal["jacobi"]


class GaussSeidelSpec(_Strict):
    """Components step one after another, each seeing the outputs of those before it."""

    name: Literal["gauss_seidel"]
    order: list[str] | None = Field(
        default=None, description="Explicit stepping order (component names); default: from the ModelStructure."
    )
    break_connections: list[str] = Field(
        default_factory=list,
        description="Connections ('a.y -> b.u') read with the previous step's value to break "
        "direct-feedthrough cycles.",
    )


class IterativeSpec(_Strict):
    """Re-step a strongly coupled group from saved FMU states until the interface converges."""

    name: Literal["iterative"]
    group: list[str] | None = Field(
        default=None,
        description="Components iterated together (must support fmi2Get/SetFMUstate); default: "
        "the base-rate members of the coupling cycles.",
    )
    acceleration: Literal["none", "aitken", "iqn-ils"] = Field(
        default="iqn-ils", description="Fixed-point acceleration of the interface update."
    )
    rtol: float = Field(default=1e-6, gt=0, description="Relative interface tolerance.")
    atol: float = Field(default=1e-9, gt=0, description="Absolute interface tolerance (in the signals' units).")
    max_iterations: int = Field(default=20, ge=1, description="Iteration cap per macro step.")
    relaxation: float = Field(default=0.5, gt=0, le=1, description="Initial/fixed under-relaxation factor.")
    reuse_steps: int = Field(default=2, ge=0, description="IQN-ILS: macro steps whose secant pairs are reused.")
    input_blend: float = Field(
        default=0.5,
        ge=0.5,
        le=1.0,
        description="Group members step with inputs blend*end + (1-blend)*start of step (1 = implicit "
        "end-of-step value, 0.5 = trapezoidal); end-of-step values are set again before outputs are read.",
    )
    unblended: list[str] = Field(
        default_factory=list,
        description="Group members that always get end-of-step inputs (quasi-static FMUs whose outputs "
        "are algebraic in their held inputs, e.g. a sinkage lookup).",
    )
    predictor: Literal["constant", "linear", "quadratic"] = Field(
        default="linear",
        description="Initial interface guess: hold, or extrapolate the last two "
        "(linear) or three (quadratic) steps' start values.",
    )
    bracket: bool = Field(
        default=True,
        description="A step unconverged after max_iterations is bracketed (regula falsi on the interface "
        "value with the largest residual, up to max_iterations + 8 more sweeps) before on_nonconvergence applies.",
    )
    on_nonconvergence: Literal["accept", "fail"] = Field(
        default="accept",
        description="After max_iterations: accept the last iterate (counted and reported) or stop the run.",
    )


AlgorithmSpec = Annotated[JacobiSpec | GaussSeidelSpec | IterativeSpec, Field(discriminator="name")]


class SettleSpec(_Strict):
    """Run the coupled system before ``start_time`` so it reaches static equilibrium."""

    duration: float = Field(gt=0, description="Settle time [s] run before start_time (not recorded).")


class InitialisationSpec(_Strict):
    """Fixed point of output→input propagation at t0, before and after exitInitializationMode."""

    max_iterations: int = Field(default=50, ge=1)
    tolerance: float = Field(default=1e-12, ge=0, description="Max change of any connected value.")
    settle: SettleSpec | None = None


class RecordingSpec(_Strict):
    signals: list[Annotated[str, Field(pattern=_SIGNAL)]] | None = Field(
        default=None, description="Recorded variables 'comp.var'; default: every output."
    )
    interval: float | None = Field(
        default=None, gt=0, description="Recording interval [s], a multiple of the base step (default: base step)."
    )
    refresh_outputs: bool = Field(
        default=True,
        description="Before each sample, set every component's connected inputs to the current values and "
        "re-read its recorded, unconnected outputs, so outputs with direct feedthrough (an acceleration) "
        "are consistent at the sampling instant. Never changes the coupling.",
    )


class KpiSpec(_Strict):
    name: str = Field(pattern=_NAME, description="Key in kpis.json.")
    kind: str = Field(description="KPI function name, looked up in the KPI hook's registry (e.g. 'rms').")
    signal: str = Field(pattern=_SIGNAL)
    options: dict[str, Any] = Field(default_factory=dict, description="Keyword arguments of the KPI function.")


class PlotSpec(_Strict):
    signals: list[Annotated[str, Field(pattern=_SIGNAL)]] = Field(min_length=1)
    title: str | None = None
    fft: bool = Field(default=True, description="Add the single-sided amplitude spectrum.")


class Scenario(_Strict):
    """A co-simulation scenario."""

    schema_ref: str | None = Field(default=None, alias="$schema")
    name: str = "scenario"
    description: str | None = None
    start_time: float = 0.0
    stop_time: float
    step: float = Field(gt=0, description="Base communication step [s]; every component step is a multiple.")
    components: dict[Annotated[str, Field(pattern=_NAME)], ComponentSpec] = Field(min_length=1)
    connections: list[Connection] = Field(default_factory=list)
    inputs: list[SignalInputSpec] = Field(
        default_factory=list, description="Inputs driven from CSV/Parquet columns (time-varying signals)."
    )
    algorithm: AlgorithmSpec = Field(default_factory=lambda: GaussSeidelSpec(name="gauss_seidel"))
    initialisation: InitialisationSpec = Field(default_factory=InitialisationSpec)
    recording: RecordingSpec = Field(default_factory=RecordingSpec)
    kpis: list[KpiSpec] = Field(default_factory=list)
    fmu_debug_logging: bool = Field(
        default=False,
        description="Instantiate the FMUs with loggingOn=true (all their messages go to fmu.log; slower for "
        "Python-based FMUs). Warnings and errors are logged either way where the FMU reports them.",
    )
    plots: list[PlotSpec] | None = Field(
        default=None, description="PNG plots; default: one time-series + FFT plot of the recorded signals."
    )

    @field_validator("components")
    @classmethod
    def _component_names(cls, v: dict[str, ComponentSpec]) -> dict[str, ComponentSpec]:
        for name in v:
            if not re.match(_NAME, name):
                raise ValueError(f"component name '{name}' must be an identifier")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        if not self.stop_time > self.start_time:
            raise ValueError(f"stop_time ({self.stop_time}) must be greater than start_time ({self.start_time})")
        _whole_steps(self.stop_time - self.start_time, self.step, "stop_time - start_time")
        if self.initialisation.settle is not None:
            _whole_steps(self.initialisation.settle.duration, self.step, "initialisation.settle.duration")
        for name, comp in self.components.items():
            if comp.step is not None:
                _ratio(comp.step, self.step, f"components.{name}.step")
                _whole_steps(
                    self.stop_time - self.start_time, comp.step, f"stop_time - start_time (for components.{name}.step)"
                )
        if self.recording.interval is not None:
            _ratio(self.recording.interval, self.step, "recording.interval")
        return self

    # -- derived quantities -------------------------------------------------------------
    def ratio(self, component: str) -> int:
        """Communication step of ``component`` in base steps."""
        comp = self.components[component]
        return 1 if comp.step is None else _ratio(comp.step, self.step, component)

    def n_steps(self) -> int:
        """Number of base steps from start_time to stop_time (a whole number: validated)."""
        return int(round((self.stop_time - self.start_time) / self.step))

    def record_every(self) -> int:
        return 1 if self.recording.interval is None else _ratio(self.recording.interval, self.step, "interval")


def _whole_steps(duration: float, step: float, where: str) -> int:
    """``duration`` as a whole number of ``step``; communication points are ``t_start + n·step``.

    Like FMPy's fixed-step loop the master never steps past stop_time; instead of a shorter last
    step (which a fixed-step FMU may refuse) a duration that is not a whole number of steps is
    refused, naming the two nearest stop times."""
    k = duration / step
    n = int(round(k))
    if n < 1 or not math.isclose(k, n, rel_tol=_RATIO_RTOL, abs_tol=1e-9):
        lo, hi = max(math.floor(k + 1e-9), 1), max(math.ceil(k - 1e-9), 1)
        hint = f"{lo * step:.12g} s or {hi * step:.12g} s" if hi != lo else f"{lo * step:.12g} s"
        raise ValueError(
            f"{where} = {duration:.12g} s is {k:.6g} steps of {step} s, not a whole number "
            f"(the master does not round or step past stop_time); use {hint}, "
            "or a step that divides it"
        )
    return n


def _ratio(step: float, base: float, where: str) -> int:
    k = step / base
    n = int(round(k))
    if n < 1 or not math.isclose(k, n, rel_tol=_RATIO_RTOL, abs_tol=0.0):
        raise ValueError(f"{where} = {step} s is not an integer multiple of the base step {base} s")
    return n


# -- loading ----------------------------------------------------------------------------


def json_path(loc: tuple[Any, ...]) -> str:
    """``('components', 'body', 'step')`` → ``$.components.body.step``; list indices as ``[i]``."""
    out = "$"
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}"
    return out


def _issues_from_validation(err: ValidationError) -> list[Issue]:
    issues = []
    for e in err.errors(include_url=False):
        loc = tuple(p for p in e["loc"] if p not in ("function-after[_component_names()]",))
        # drop discriminator tags pydantic inserts into the location (e.g. 'iterative')
        clean = []
        for i, p in enumerate(loc):
            if (
                i > 0
                and loc[i - 1] == "algorithm"
                and isinstance(p, str)
                and p in ("jacobi", "gauss_seidel", "iterative")
            ):
                continue
            clean.append(p)
        msg = e["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        got = e.get("input")
        if e["type"] not in ("missing",) and not isinstance(got, (dict, list)):
            msg = f"{msg} (got {got!r})"
        if e["type"] == "string_pattern_mismatch":
            pattern = (e.get("ctx") or {}).get("pattern")
            expected = "'component.variable'" if pattern == _SIGNAL else "an identifier (letters, digits, _)"
            msg = f"expected {expected} (got {got!r})"
        if e["type"] == "extra_forbidden":
            msg = "unknown key; expected one of the documented fields (see scenarios/scenario.schema.json)"
        issues.append(Issue(json_path(tuple(clean)), msg))
    return issues


def parse_value(text: str) -> Any:
    """CLI value: JSON if it parses (numbers, true/false, lists), else the raw string."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def apply_overrides(data: dict[str, Any], overrides: list[str], file: str | Path | None = None) -> dict[str, Any]:
    """Apply ``--set`` overrides to the raw scenario dict (a deep copy is returned).

    ``comp.param=value`` sets ``components.comp.parameters.param`` when ``comp`` is a component;
    any other dotted path (``stop_time=2``, ``algorithm.name=jacobi``, ``components.body.step=0.002``)
    sets that key of the scenario.  ``algorithm.name=X`` switches the algorithm and keeps only
    the options that X has (so it works whatever the file's algorithm was).
    """
    out = copy.deepcopy(data)
    issues = []
    for item in overrides:
        if "=" not in item:
            issues.append(Issue("--set", f"'{item}': expected 'component.parameter=value' or 'key.path=value'"))
            continue
        key, raw = item.split("=", 1)
        parts = key.strip().split(".")
        value = parse_value(raw)
        comps = out.get("components")
        if len(parts) == 2 and isinstance(comps, dict) and parts[0] in comps:
            comps[parts[0]].setdefault("parameters", {})[parts[1]] = value
            continue
        if parts == ["algorithm", "name"] and isinstance(out.get("algorithm"), dict):
            # switching the algorithm: keep only the options the new one has (``iterative``'s
            # acceleration is no option of ``jacobi``), so the form the help shows works anywhere
            out["algorithm"] = _algorithm_switched(out["algorithm"], value)
            continue
        node: Any = out
        for p in parts[:-1]:
            if not isinstance(node, dict):
                break
            node = node.setdefault(p, {})
        if not isinstance(node, dict) or not parts[-1]:
            issues.append(Issue(f"--set {key}", "path does not lead to an object in the scenario"))
            continue
        node[parts[-1]] = value
    if issues:
        raise ScenarioError(file, issues)
    return out


_ALGORITHMS = {"jacobi": JacobiSpec, "gauss_seidel": GaussSeidelSpec, "iterative": IterativeSpec}


def _algorithm_switched(current: dict[str, Any], name: Any) -> dict[str, Any]:
    spec = _ALGORITHMS.get(name) if isinstance(name, str) else None
    if spec is None or current.get("name") == name:
        return {**current, "name": name}
    keys = {f.alias or k for k, f in spec.model_fields.items()}
    return {"name": name, **{k: v for k, v in current.items() if k in keys and k != "name"}}


def nonfinite_numbers(data: Any, loc: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Locations of NaN/Infinity literals (Python's json module accepts them; JSON does not)."""
    if isinstance(data, float) and not math.isfinite(data):
        return [loc]
    if isinstance(data, dict):
        return [p for k, v in data.items() for p in nonfinite_numbers(v, loc + (k,))]
    if isinstance(data, list):
        return [p for i, v in enumerate(data) for p in nonfinite_numbers(v, loc + (i,))]
    return []


def scenario_from_dict(data: Any, file: str | Path | None = None) -> Scenario:
    """Validate a raw scenario; on failure raise :class:`ScenarioError` with every issue."""
    bad = nonfinite_numbers(data)
    if bad:
        raise ScenarioError(
            file,
            [
                Issue(json_path(loc), "expected a finite number (NaN and Infinity are not valid JSON numbers)")
                for loc in bad
            ],
        )
    try:
        return Scenario.model_validate(data)
    except ValidationError as err:
        raise ScenarioError(file, _issues_from_validation(err)) from None


def load_scenario(path: str | Path, overrides: list[str] | None = None) -> tuple[Scenario, dict[str, Any]]:
    """Read, override and validate a scenario file; returns the model and the resolved raw dict."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ScenarioError(path, [Issue("$", f"cannot read the scenario file: {err.strerror}")]) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise ScenarioError(
            path, [Issue("$", f"invalid JSON at line {err.lineno}, column {err.colno}: {err.msg}")]
        ) from None
    if not isinstance(data, dict):
        raise ScenarioError(path, [Issue("$", f"expected a JSON object, got {type(data).__name__}")])
    data = apply_overrides(data, overrides or [], path)
    return scenario_from_dict(data, path), data


def scenario_json_schema() -> dict[str, Any]:
    """The published JSON Schema (draft 2020-12) of the scenario format."""
    schema = Scenario.model_json_schema(by_alias=True)
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = "https://github.com/mr-cosim/mr-cosim/scenarios/scenario.schema.json"
    schema["title"] = "mr-cosim co-simulation scenario"
    return schema


def schema_text() -> str:
    return json.dumps(scenario_json_schema(), indent=2, sort_keys=True) + "\n"
