"""FMI cross-check runs: every FMU of a folder in the cross-check layout, run by this master.

Layout (as in the modelica/fmi-cross-check repository), per model ``<Name>``, in one folder:
``<Name>.fmu``, ``<Name>_ref.opt`` (``StartTime``, ``StopTime``, ``StepSize``, ``RelTol``),
``<Name>_ref.csv`` (reference result), optionally ``<Name>_in.csv`` (input signals: the first
column is the time, every other column drives the input of that name).  Each run writes
``<Name>_out.csv`` (``"time"`` and the reference's variables, round-trip precision) and is
compared with the reference by fmpy's cross-check rule (:func:`fmpy.cross_check.validate_result`:
the result spans the run, has every reference variable, and no variable has more than 10 % of its
samples outside the reference's band).  Inputs of the FMU that the ``_in.csv`` does not drive
keep their start values.  A model that cannot be read, loaded, initialised or run is a failed
row with the reason; it never stops the others.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mr_cosim.orchestrator.errors import ScenarioError

#: Number of output intervals when ``StepSize`` is 0 (the cross-check's "tool default").
DEFAULT_INTERVALS = 500


@dataclass
class CrossCheckCase:
    """One model of the folder and the outcome of its run."""

    name: str
    fmu: Path
    passed: bool = False
    reason: str = ""
    out_csv: Path | None = None
    n_inputs: int = 0
    n_steps: int = 0
    #: per compared variable: fraction of its samples outside the reference band
    outliers: dict[str, float] = field(default_factory=dict)

    @property
    def worst(self) -> tuple[str, float] | None:
        return max(self.outliers.items(), key=lambda kv: kv[1]) if self.outliers else None


def find_models(folder: Path) -> list[Path]:
    """Every ``*.fmu`` under ``folder`` (recursively), sorted by path."""
    return sorted(p for p in folder.rglob("*.fmu") if p.is_file())


def _structured(columns: dict[str, np.ndarray]) -> np.ndarray:
    names = list(columns)
    out = np.zeros(len(next(iter(columns.values()))), dtype=[(n, np.float64) for n in names])
    for n in names:
        out[n] = columns[n]
    return out


def _csv_columns(path: Path) -> list[str]:
    with open(path, encoding="utf-8") as f:
        header = f.readline()
    return [c.strip().strip('"') for c in header.strip().split(",")]


def _identifier(name: str) -> str:
    out = "".join(c if c.isalnum() or c == "_" else "_" for c in name)
    return out if out and not out[0].isdigit() else f"m_{out}"


def run_case(fmu: Path, out_dir: Path | None = None) -> CrossCheckCase:
    """Run one model of the cross-check layout; never raises for a problem of the model."""
    name = fmu.stem
    case = CrossCheckCase(name, fmu)
    try:
        _run(case, fmu, out_dir)
    except _CaseFailed as err:
        case.reason = str(err)
    except ScenarioError as err:
        first = err.issues[0] if err.issues else None
        case.reason = f"{first.message} ({first.json_path})" if first else str(err)
    except Exception as err:  # noqa: BLE001 - an FMU that cannot load/instantiate is a failed row
        text = str(err).strip().splitlines()
        case.reason = f"{type(err).__name__}: {text[0] if text else ''}"
    return case


def _experiment(opt: Path) -> tuple[float, float, float, str]:
    """``(start, stop, step, note)`` from ``_ref.opt``; a step that does not divide the run becomes
    the nearest smaller one that does (a fixed-step master ends exactly at StopTime only then)."""
    from fmpy.util import read_ref_opt_file

    try:
        opts = read_ref_opt_file(str(opt))
    except Exception as err:  # noqa: BLE001 - fmpy raises a plain Exception
        raise _CaseFailed(f"{opt.name}: {err}") from None
    t0, t1, step = opts["StartTime"], opts["StopTime"], opts["StepSize"]
    if not (math.isfinite(t0) and math.isfinite(t1) and math.isfinite(step)):
        raise _CaseFailed(f"{opt.name}: StartTime/StopTime/StepSize must be finite")
    note = ""
    if step <= 0:
        step = (t1 - t0) / DEFAULT_INTERVALS
    n_float = (t1 - t0) / step
    if not math.isclose(n_float, round(n_float), rel_tol=1e-9):
        step = (t1 - t0) / math.ceil(n_float)
        note = f"; step {step:.6g} s (StepSize does not divide the run)"
    return t0, t1, step, note


def _scenario(
    case: CrossCheckCase, fmu: Path, ref: Path, inp: Path, reference: Any, t0: float, t1: float, step: float
) -> tuple[Any, dict, str, list[str]]:
    """The one-component Jacobi scenario of a model, its inputs from ``_in.csv``; returns
    ``(scenario, infos, component, reference columns)``."""
    from mr_cosim.orchestrator.checks import check_scenario, load_component_infos
    from mr_cosim.orchestrator.scenario import scenario_from_dict

    name, folder = fmu.stem, fmu.parent
    comp = _identifier(name)
    data: dict = {
        "name": f"cross-check {name}",
        "start_time": t0,
        "stop_time": t1,
        "step": step,
        "components": {comp: {"fmu": str(fmu.resolve())}},
        "algorithm": {"name": "jacobi"},
        "inputs": [],
    }
    infos = load_component_infos(scenario_from_dict(data, ref), folder / f"{name}.json")
    info = infos[comp]
    wanted = [c for c in reference.dtype.names[1:]]
    data["recording"] = {"signals": [f"{comp}.{c}" for c in wanted if c in info.variables]}
    if inp.is_file():
        columns = _csv_columns(inp)
        inputs = {v.name for v in info.inputs}
        data["inputs"] = [
            {"to": f"{comp}.{c}", "file": str(inp.resolve()), "column": c, "time_column": columns[0]}
            for c in columns[1:]
            if c in inputs
        ]
        case.n_inputs = len(data["inputs"])
    if not data["recording"]["signals"]:
        raise _CaseFailed(f"none of the variables of {ref.name} is in the FMU")
    scenario = scenario_from_dict(data, ref)
    check_scenario(scenario, infos, folder / f"{name}.json")
    return scenario, infos, comp, wanted


def _run(case: CrossCheckCase, fmu: Path, out_dir: Path | None) -> None:
    from fmpy.cross_check import validate_result, validate_signal
    from fmpy.util import read_csv, write_csv

    from mr_cosim.orchestrator.master import simulate
    from mr_cosim.orchestrator.signals import load_signal_inputs

    name, folder = fmu.stem, fmu.parent
    opt, ref, inp = (folder / f"{name}{s}" for s in ("_ref.opt", "_ref.csv", "_in.csv"))
    if not opt.is_file():
        raise _CaseFailed(f"no {opt.name}")
    if not ref.is_file():
        raise _CaseFailed(f"no {ref.name}")
    t0, t1, step, note = _experiment(opt)
    try:
        reference = read_csv(str(ref))
    except Exception as err:  # noqa: BLE001
        raise _CaseFailed(f"{ref.name}: cannot read: {err}") from None
    scenario, infos, comp, wanted = _scenario(case, fmu, ref, inp, reference, t0, t1, step)
    signals = load_signal_inputs(scenario, folder / f"{name}.json", infos)
    result = simulate(scenario, infos, progress=False, signal_inputs=signals)
    case.n_steps = int(result.statistics.get("macro_steps", 0))
    frame = result.frame
    time_s = frame["time"].to_numpy().copy()
    if len(time_s) and math.isclose(time_s[-1], t1, rel_tol=1e-9, abs_tol=1e-12):
        time_s[-1] = t1  # the last point is the stop time (t0 + n h rounds to within an ulp)
    cols = {"time": time_s}
    for c in wanted:
        if f"{comp}.{c}" in frame:
            cols[c] = frame[f"{comp}.{c}"].to_numpy(dtype=float)
    out = _structured(cols)
    target = (out_dir or folder) / f"{name}_out.csv"
    target.parent.mkdir(parents=True, exist_ok=True)
    write_csv(str(target), out)
    case.out_csv = target
    if not result.complete:
        raise _CaseFailed(f"run stopped: {result.error}")
    for c in cols:
        if c == "time":
            continue
        *_, i_out = validate_signal(
            t=out["time"],
            y=out[c],
            t_ref=reference[reference.dtype.names[0]].copy(),
            y_ref=reference[c],
            t_start=t0,
            t_stop=t1,
        )
        case.outliers[c] = float(np.sum(i_out)) / max(len(i_out), 1)
    problem = validate_result(result=out, reference=reference, t_start=t0, t_stop=t1)
    if problem:
        raise _CaseFailed(str(problem))
    case.passed = True
    worst = case.worst
    case.reason = (f"max {100 * worst[1]:.1f} % outside the band ({worst[0]})" if worst else "ok") + note


class _CaseFailed(Exception):
    pass


def run_folder(folder: Path, out_dir: Path | None = None) -> list[CrossCheckCase]:
    """Run every model under ``folder``; ``out_dir`` mirrors the folder layout (default: in place)."""
    cases = []
    for fmu in find_models(folder):
        target = None if out_dir is None else out_dir / fmu.parent.relative_to(folder)
        cases.append(run_case(fmu, target))
    return cases


def table(cases: list[CrossCheckCase], folder: Path) -> str:
    """A plain-text pass/fail table, one row per model."""
    rows = [("model", "inputs", "steps", "result", "detail")]
    for c in cases:
        rel = c.fmu.relative_to(folder).with_suffix("").as_posix() if c.fmu.is_relative_to(folder) else c.name
        rows.append((rel, str(c.n_inputs), str(c.n_steps), "pass" if c.passed else "FAIL", c.reason))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = ["  ".join(r[i].ljust(widths[i]) for i in range(4)) + "  " + r[4] for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths) + "  " + "-" * 6)
    return "\n".join(lines)
