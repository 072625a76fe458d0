"""Checks of a scenario against its FMUs' model descriptions, before any FMU is instantiated.

Reports unknown components/variables (with a difflib "did you mean"), output→output and
input→input connections, type and causality mismatches, inputs connected twice, unconnected
inputs, parameters that are not settable, and iterative groups whose FMUs cannot save state.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from mr_cosim.orchestrator.errors import Issue, ScenarioError
from mr_cosim.orchestrator.model_info import NUMERIC_TYPES, FmuInfo, load_fmu_info
from mr_cosim.orchestrator.scenario import GaussSeidelSpec, IterativeSpec, Scenario

#: Turns a built-in FMU name into a path to a built .fmu (e.g. the FMU engineer's builder).
Resolver = Callable[[str], Path]

_SETTABLE = ("parameter", "input")
_SETTABLE_VARIABILITY = ("fixed", "tunable", "discrete", "continuous")


def did_you_mean(word: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(word, choices, n=3, cutoff=0.5)
    return f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""


def resolve_fmu_path(fmu: str, scenario_dir: Path, resolver: Resolver | None) -> Path:
    """A ``.fmu`` path relative to the scenario directory, or a built-in name via ``resolver``."""
    if fmu.lower().endswith(".fmu"):
        p = Path(fmu)
        return p if p.is_absolute() else (scenario_dir / p).resolve()
    if resolver is None:
        raise LookupError(f"'{fmu}' is not a .fmu path and no built-in FMU resolver is available")
    return Path(resolver(fmu))


def load_component_infos(
    scenario: Scenario, scenario_file: str | Path | None, resolver: Resolver | None = None
) -> dict[str, FmuInfo]:
    """Model descriptions of every component; unreadable or unknown FMUs are reported together."""
    base = Path(scenario_file).resolve().parent if scenario_file else Path.cwd()
    infos: dict[str, FmuInfo] = {}
    issues: list[Issue] = []
    cache: dict[Path, FmuInfo] = {}
    for name, comp in scenario.components.items():
        where = f"$.components.{name}.fmu"
        try:
            path = resolve_fmu_path(comp.fmu, base, resolver)
        except (LookupError, KeyError, ValueError) as err:
            msg = err.args[0] if err.args else str(err)
            issues.append(Issue(where, f"{msg}"))
            continue
        if not path.is_file():
            issues.append(Issue(where, f"FMU file not found: {path} (paths are relative to the scenario file)"))
            continue
        try:
            infos[name] = cache[path] if path in cache else load_fmu_info(path)
            cache[path] = infos[name]
        except Exception as err:  # noqa: BLE001 - any unreadable FMU is a scenario problem
            issues.append(Issue(where, f"cannot read the FMU {path.name}: {err}"))
    if issues:
        raise ScenarioError(scenario_file, issues)
    return infos


def _variable_issue(infos: dict[str, FmuInfo], comp: str, var: str, where: str) -> Issue | None:
    if comp not in infos:
        return Issue(where, f"unknown component '{comp}'{did_you_mean(comp, list(infos))}")
    if var not in infos[comp].variables:
        return Issue(
            where, f"component '{comp}' has no variable '{var}'{did_you_mean(var, list(infos[comp].variables))}"
        )
    return None


def _value_type_ok(fmi_type: str, value: object) -> bool:
    if fmi_type == "Real":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if fmi_type in ("Integer", "Enumeration"):
        return isinstance(value, int) and not isinstance(value, bool)
    if fmi_type == "Boolean":
        return isinstance(value, bool)
    return isinstance(value, str)


def settable_before_init(v) -> bool:  # noqa: ANN001 - fmpy ModelVariable
    """May a start value be set before initialisation (FMI 2.0 §3.2.3, the table of fmi2SetXXX
    calls in "instantiated" mode)? Parameters and inputs, and any non-constant variable with
    ``initial="exact"`` (e.g. an output whose start value is its initial value)."""
    if v.variability == "constant":
        return False
    if v.causality in _SETTABLE:
        return True
    return v.initial == "exact" and v.causality in ("output", "local")


def _bound(v, key: str) -> float | None:  # noqa: ANN001
    raw = getattr(v, key, None)
    if raw is None and v.declaredType is not None:
        raw = getattr(v.declaredType, key, None)
    try:
        return None if raw is None else float(raw)
    except (TypeError, ValueError):
        return None


def _range_problem(v, value: object) -> str | None:  # noqa: ANN001
    """The declared min/max (or Enumeration items) that ``value`` violates, as a message."""
    if v.type == "Enumeration" and v.declaredType is not None and v.declaredType.items:
        items = {int(it.value): it.name for it in v.declaredType.items}
        if int(value) not in items:
            listed = ", ".join(f"{k} ({n})" for k, n in sorted(items.items()))
            return f"{value!r} is not an item of the enumeration {v.declaredType.name}; expected one of {listed}"
        return None
    if v.type not in ("Real", "Integer", "Enumeration"):
        return None
    lo, hi = _bound(v, "min"), _bound(v, "max")
    x = float(value)
    if (lo is not None and x < lo) or (hi is not None and x > hi):
        span = f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
        unit = f" {v.unit}" if getattr(v, "unit", None) else ""
        return f"{value!r} is outside the declared range {span}{unit} of '{v.name}'"
    return None


@dataclass
class _Findings:
    """What the checks found: problems (the scenario cannot run) and warnings."""

    issues: list[Issue] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def check_scenario(scenario: Scenario, infos: dict[str, FmuInfo], scenario_file: str | Path | None = None) -> list[str]:
    """Raise :class:`ScenarioError` listing every inconsistency; return warnings (strings)."""
    found = _Findings()
    for name, info in infos.items():
        found.warnings += [f"component '{name}': {w}" for w in info.validation_warnings]
    _check_parameters(scenario, infos, found)
    connected = _check_connections(scenario, infos, found)
    _check_inputs(scenario, infos, connected, found)
    _check_signals_used(scenario, infos, found)
    _check_algorithm(scenario, infos, found)
    if found.issues:
        raise ScenarioError(scenario_file, found.issues)
    return found.warnings


def _parameter_issue(name: str, info: FmuInfo, pname: str, value: object) -> Issue | None:
    """A start value the FMU cannot take: unknown, not settable, wrong type or out of range."""
    where = f"$.components.{name}.parameters.{pname}"
    if pname not in info.variables:
        return Issue(where, f"component '{name}' has no variable '{pname}'{did_you_mean(pname, list(info.variables))}")
    v = info.variables[pname]
    if not settable_before_init(v):
        return Issue(
            where,
            f"'{pname}' has causality '{v.causality}', variability '{v.variability}' and initial "
            f"'{v.initial}'; expected a parameter, an input or a variable with initial=\"exact\" "
            "(FMI 2.0 §3.2.3)",
        )
    if not _value_type_ok(v.type, value):
        return Issue(where, f"'{pname}' is of type {v.type}; got {value!r}")
    bad = _range_problem(v, value)
    return Issue(where, bad) if bad else None


def _check_parameters(scenario: Scenario, infos: dict[str, FmuInfo], found: _Findings) -> None:
    for name, comp in scenario.components.items():
        info = infos[name]
        found.issues += [x for x in (_parameter_issue(name, info, p, v) for p, v in comp.parameters.items()) if x]
        if (
            comp.step is not None
            and comp.step != scenario.step
            and not info.md.coSimulation.canHandleVariableCommunicationStepSize
            and info.md.coSimulation.fixedInternalStepSize not in (None, comp.step)
        ):
            found.warnings.append(
                f"component '{name}': fixedInternalStepSize "
                f"{info.md.coSimulation.fixedInternalStepSize} differs from step {comp.step}"
            )


def _connection_issues(con, vs, vd, base: str) -> list[Issue]:  # noqa: ANN001 - Connection, ModelVariables
    """Causality and type problems of one connection between known variables."""
    out = []
    if vs.causality != "output":
        hint = " (an input cannot drive another variable)" if vs.causality == "input" else ""
        out.append(Issue(f"{base}.from", f"'{con.from_}' has causality '{vs.causality}'; expected an output{hint}"))
    if vd.causality != "input":
        kind = "output→output connection" if vd.causality == "output" else f"causality '{vd.causality}'"
        out.append(Issue(f"{base}.to", f"'{con.to}' is not an input ({kind}); expected an input"))
    if vs.type != vd.type:
        out.append(Issue(base, f"type mismatch: '{con.from_}' is {vs.type} but '{con.to}' is {vd.type}"))
    elif vs.type not in NUMERIC_TYPES:
        out.append(Issue(base, f"{vs.type} connections are not supported; expected Real, Integer or Boolean"))
    return out


def _check_connections(scenario: Scenario, infos: dict[str, FmuInfo], found: _Findings) -> dict[tuple[str, str], int]:
    """Check every connection; returns the connected inputs (component, variable) -> connection index."""
    connected: dict[tuple[str, str], int] = {}
    for i, con in enumerate(scenario.connections):
        base = f"$.connections[{i}]"
        src, dst = con.source, con.target
        unknown = [
            x for x in (_variable_issue(infos, *src, f"{base}.from"), _variable_issue(infos, *dst, f"{base}.to")) if x
        ]
        found.issues += unknown
        if unknown:
            continue
        found.issues += _connection_issues(con, infos[src[0]].variables[src[1]], infos[dst[0]].variables[dst[1]], base)
        if src[0] == dst[0]:
            found.warnings.append(f"connection {con.label()} feeds a component back to itself")
        if dst in connected:
            found.issues.append(Issue(f"{base}.to", f"'{con.to}' is already driven by connection [{connected[dst]}]"))
        else:
            connected[dst] = i
    return connected


def _check_inputs(
    scenario: Scenario, infos: dict[str, FmuInfo], connected: dict[tuple[str, str], int], found: _Findings
) -> None:
    """Signal-input targets, and unconnected inputs: they keep the FMU's start value (FMI
    cross-check rule); an error where the FMU declares none."""
    from mr_cosim.orchestrator.signals import target_issues  # (files are read later, by load_signal_inputs)

    found.issues += target_issues(scenario, infos, set(connected))
    driven = set(connected) | {s.target for s in scenario.inputs}
    for name, info in infos.items():
        given = scenario.components[name].parameters
        for v in info.inputs:
            if (name, v.name) not in driven and v.name not in given and v.start is None:
                found.issues.append(
                    Issue(
                        f"$.components.{name}",
                        f"input '{name}.{v.name}' is not connected and "
                        "the FMU declares no start value; connect it, drive it from a file "
                        "(inputs) or give it a constant value in parameters",
                    )
                )


def _check_signals_used(scenario: Scenario, infos: dict[str, FmuInfo], found: _Findings) -> None:
    """Recorded signals exist and have a recordable type; KPI and plot signals are recorded and numeric."""
    rec = scenario.recording.signals or []
    for i, sig in enumerate(rec):
        c, v = sig.split(".", 1)
        bad = _variable_issue(infos, c, v, f"$.recording.signals[{i}]")
        if bad:
            found.issues.append(bad)
        elif infos[c].variables[v].type not in NUMERIC_TYPES + ("String",):
            found.issues.append(
                Issue(
                    f"$.recording.signals[{i}]",
                    f"'{sig}' is {infos[c].variables[v].type}; "
                    "expected a Real, Integer, Boolean, Enumeration or String variable",
                )
            )
    recorded = set(rec) if rec else {f"{n}.{o.name}" for n, i in infos.items() for o in i.outputs}
    uses = [(f"$.kpis[{i}].signal", k.signal, "a KPI") for i, k in enumerate(scenario.kpis)]
    uses += [
        (f"$.plots[{i}].signals[{j}]", s, "a plot")
        for i, p in enumerate(scenario.plots or [])
        for j, s in enumerate(p.signals)
    ]
    for where, sig, user in uses:
        c, v = sig.split(".", 1)
        bad = _variable_issue(infos, c, v, where)
        if bad:
            found.issues.append(bad)
        elif sig not in recorded:
            found.issues.append(Issue(where, f"'{sig}' is not recorded; add it to recording.signals"))
        elif infos[c].variables[v].type not in NUMERIC_TYPES:
            found.issues.append(Issue(where, f"'{sig}' is {infos[c].variables[v].type}; {user} needs a numeric signal"))


def _unknown_components(listed: list[str], infos: dict[str, FmuInfo], names: list[str], where: str) -> list[Issue]:
    return [
        Issue(f"{where}[{j}]", f"unknown component '{n}'{did_you_mean(n, names)}")
        for j, n in enumerate(listed)
        if n not in infos
    ]


def _check_algorithm(scenario: Scenario, infos: dict[str, FmuInfo], found: _Findings) -> None:
    """Algorithm options that name components or connections."""
    alg = scenario.algorithm
    names = list(scenario.components)
    if isinstance(alg, GaussSeidelSpec):
        if alg.order is not None:
            unknown = _unknown_components(alg.order, infos, names, "$.algorithm.order")
            found.issues += unknown
            if sorted(alg.order) != sorted(names) and not unknown:
                found.issues.append(Issue("$.algorithm.order", f"must list every component exactly once: {names}"))
        labels = [c.label() for c in scenario.connections]
        for j, b in enumerate(alg.break_connections):
            if _norm(b) not in {_norm(x) for x in labels}:
                found.issues.append(
                    Issue(
                        f"$.algorithm.break_connections[{j}]",
                        f"'{b}' is not a connection of the scenario{did_you_mean(b, labels)}",
                    )
                )
    if not isinstance(alg, IterativeSpec):
        return
    if alg.group is not None:
        found.issues += _unknown_components(alg.group, infos, names, "$.algorithm.group")
        members = [(j, n) for j, n in enumerate(alg.group) if n in infos]
        for j, n in members:
            if not infos[n].can_get_set_state:
                found.issues.append(
                    Issue(
                        f"$.algorithm.group[{j}]",
                        f"component '{n}' cannot get/set its FMU state "
                        "(canGetAndSetFMUstate=false); it cannot be re-stepped",
                    )
                )
        if len({scenario.ratio(n) for _, n in members}) > 1:
            found.issues.append(Issue("$.algorithm.group", "every group member must have the same communication step"))
    found.issues += _unknown_components(alg.unblended, infos, names, "$.algorithm.unblended")


def start_value_inputs(scenario: Scenario, infos: dict[str, FmuInfo]) -> list[str]:
    """Inputs that are neither connected, driven from a file nor given a value: each keeps the
    start value its FMU declares (what ``cosim validate`` reports)."""
    driven = {c.target for c in scenario.connections} | {s.target for s in scenario.inputs}
    out = []
    for name, info in infos.items():
        given = scenario.components[name].parameters
        for v in info.inputs:
            if (name, v.name) not in driven and v.name not in given and v.start is not None:
                unit = getattr(v, "unit", None) or ""
                out.append(
                    f"input '{name}.{v.name}' is not connected: it keeps the FMU's start value "
                    f"{v.start}{(' ' + unit) if unit else ''}"
                )
    return out


def _norm(label: str) -> str:
    return label.replace(" ", "").replace("→", "->")
