"""Signal inputs: FMU inputs driven from columns of CSV or Parquet files.

A master-level input manipulator (libcosim's term): before the macro step at each communication
point ``t_n = t_start + n h`` the master writes the signal's value at ``t_n`` into the input, and
holds it over the step, as every input is held.  ``linear`` interpolates between rows, ``hold``
keeps the last row at or before ``t``.  A time that appears on two consecutive rows is an event
(the FMI cross-check convention): the first row is the left limit, the second holds from that
time on, so at ``t_n`` equal to the event time the second row applies (as fmpy's
``Input.apply(..., after_event=True)``).  Before the first row (a settle phase) the first value is
held; the data must cover ``[start_time, stop_time]``.

Every file is checked before anything runs: missing file or column, non-monotonic time, a time
given more than twice, NaN/inf, non-numeric cells, integer/boolean inputs with other values,
a run longer than the data, a unit that differs from the FMU's.  Each problem is one
:class:`~mr_cosim.orchestrator.errors.Issue` naming the file, the row (CSV: the line in the file) and the column.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mr_cosim.orchestrator.errors import Issue, ScenarioError
from mr_cosim.orchestrator.model_info import NUMERIC_TYPES, FmuInfo, file_sha256
from mr_cosim.orchestrator.observers import StepHook
from mr_cosim.orchestrator.scenario import Scenario, SignalInputSpec

CSV_SUFFIXES = (".csv",)
PARQUET_SUFFIXES = (".parquet", ".pq")
#: Times closer than this (relative to the data's time scale) are the same instant (as fmpy's
#: ``math.isclose`` at input events).
TIME_RTOL = 1e-9
#: Relative tolerance (of the run length) for the data's first/last time against start/stop time.
COVERAGE_RTOL = 1e-9


class _FileProblem(Exception):
    """One problem in a signal file (becomes an Issue of the input that reads it)."""


@dataclass(frozen=True)
class Signal:
    """One checked signal input: model times [s] and values, ready to sample."""

    target: str
    fmi_type: str
    file: Path
    column: str
    time_s: np.ndarray
    values: np.ndarray
    interpolation: str
    unit: str | None
    sha256: str

    def at(self, t: Any) -> np.ndarray:
        """Values at times ``t`` [s] (right limit at events; first/last value held outside)."""
        tt, vv = self.time_s, self.values
        t = np.atleast_1d(np.asarray(t, dtype=float))
        # last row with time <= t, a row time within TIME_RTOL (of the data's time scale) counting as
        # reached: a communication point t_init + n h that rounds just below a row's (event) time
        eps = TIME_RTOL * max(abs(float(tt[0])), abs(float(tt[-1])), float(tt[-1] - tt[0]))
        last = np.searchsorted(tt, t + eps, side="right") - 1
        if self.interpolation == "hold" or len(tt) < 2:
            return vv[np.clip(last, 0, len(tt) - 1)]
        before, after = t < tt[0], last >= len(tt) - 1
        i = np.clip(last, 0, len(tt) - 2)
        t0, t1 = tt[i], tt[i + 1]
        w0 = (t1 - t) / np.where(t1 > t0, t1 - t0, 1.0)
        out = w0 * vv[i] + (1.0 - w0) * vv[i + 1]  # fmpy's Input.interpolate form
        return np.where(before, vv[0], np.where(after, vv[-1], out))

    def describe(self) -> dict[str, Any]:
        return {
            "to": self.target,
            "file": str(self.file),
            "sha256": self.sha256,
            "column": self.column,
            "rows": int(len(self.time_s)),
            "first_time_s": float(self.time_s[0]),
            "last_time_s": float(self.time_s[-1]),
            "interpolation": self.interpolation,
            "unit": self.unit,
            "type": self.fmi_type,
        }


@dataclass
class SignalInputs:
    """The checked signal inputs of a scenario, in ``scenario.inputs`` order."""

    signals: list[Signal]

    def __len__(self) -> int:
        return len(self.signals)

    def table(self, times: np.ndarray) -> np.ndarray:
        """``(len(times), len(signals))`` values, sampled once for the whole run."""
        out = np.empty((len(times), len(self.signals)))
        for j, s in enumerate(self.signals):
            out[:, j] = s.at(times)
        return out

    def describe(self) -> list[dict[str, Any]]:
        return [s.describe() for s in self.signals]

    def feed(self, t_init: float, h: float, block: int = 4096) -> SignalFeed:
        return SignalFeed(self, t_init, h, block)


class SignalFeed:
    """Values at the communication points ``t_init + n h`` (the master's times), sampled ``block``
    points at a time: ``row(n)`` is the vector of every signal at point ``n``."""

    def __init__(self, inputs: SignalInputs, t_init: float, h: float, block: int = 4096):
        self.inputs, self.t_init, self.h, self.block = inputs, t_init, h, block
        self._start, self._rows = 0, inputs.table(t_init + np.arange(block) * h)

    def row(self, n: int) -> np.ndarray:
        j = n - self._start
        if not 0 <= j < self.block:
            self._start = n
            self._rows = self.inputs.table(self.t_init + (n + np.arange(self.block)) * self.h)
            j = 0
        return self._rows[j]


class SignalHook(StepHook):
    """The stepping loop's pre-step hook (:mod:`mr_cosim.orchestrator.observers`) that writes every
    signal input's value at ``t_n = t_init + n h`` into its slot of the signal vector before macro
    step ``n``; the value is held over the step (zero-order hold at the communication points, as
    fmpy's ``Input.apply`` sets it before each ``doStep``).  Runs in both stepping loops."""

    def __init__(self, feed: SignalFeed, y: np.ndarray, slots: np.ndarray) -> None:
        self.feed, self.y, self.slots = feed, y, np.asarray(slots, dtype=np.intp)

    def before_step(self, n: int, t: float) -> None:
        self.y[self.slots] = self.feed.row(n)


# -- targets (no file access) ------------------------------------------------------------


def variable_unit(var: Any) -> str | None:
    """Unit an fmpy ModelVariable declares (its own or its declared type's), or None."""
    unit = getattr(var, "unit", None)
    if not unit and getattr(var, "declaredType", None) is not None:
        unit = getattr(var.declaredType, "unit", None)
    return unit or None


def target_issues(scenario: Scenario, infos: dict[str, FmuInfo], connected: set[tuple[str, str]]) -> list[Issue]:
    """Each ``inputs[i].to`` must be a numeric input, driven by nothing else, in the FMU's unit."""
    from mr_cosim.orchestrator.checks import did_you_mean

    issues: list[Issue] = []
    seen: dict[tuple[str, str], int] = {}
    for i, spec in enumerate(scenario.inputs):
        where = f"$.inputs[{i}].to"
        comp, var = spec.target
        if comp not in infos:
            issues.append(Issue(where, f"unknown component '{comp}'{did_you_mean(comp, list(infos))}"))
            continue
        if var not in infos[comp].variables:
            issues.append(
                Issue(
                    where,
                    f"component '{comp}' has no variable '{var}'"
                    f"{did_you_mean(var, [v.name for v in infos[comp].inputs])}",
                )
            )
            continue
        v = infos[comp].variables[var]
        if v.causality != "input":
            issues.append(Issue(where, f"'{spec.to}' has causality '{v.causality}'; expected an input"))
            continue
        if v.type not in NUMERIC_TYPES:
            issues.append(Issue(where, f"'{spec.to}' is {v.type}; expected a Real, Integer or Boolean input"))
            continue
        if (comp, var) in connected:
            issues.append(Issue(where, f"'{spec.to}' is also driven by a connection"))
        if var in scenario.components[comp].parameters:
            issues.append(Issue(where, f"'{spec.to}' is also given a constant in components.{comp}.parameters"))
        if (comp, var) in seen:
            issues.append(Issue(where, f"'{spec.to}' is already driven by inputs[{seen[(comp, var)]}]"))
        seen.setdefault((comp, var), i)
        if v.type != "Real" and spec.interpolation == "linear":
            issues.append(
                Issue(
                    f"$.inputs[{i}].interpolation",
                    f"'{spec.to}' is {v.type}; expected 'hold' (only Real inputs interpolate)",
                )
            )
        declared = variable_unit(v)
        if spec.unit is not None and declared is not None and spec.unit != declared:
            issues.append(
                Issue(
                    f"$.inputs[{i}].unit",
                    f"'{spec.unit}' differs from the unit '{declared}' that "
                    f"{comp} declares for '{var}'; expected '{declared}' (scale/offset convert)",
                )
            )
    return issues


def unit_notes(scenario: Scenario, infos: dict[str, FmuInfo]) -> list[str]:
    """What ``cosim validate`` says about each signal input (unit assumed, interpolation)."""
    notes = []
    for spec in scenario.inputs:
        comp, var = spec.target
        v = infos[comp].variables[var]
        declared = variable_unit(v)
        unit = spec.unit or declared
        assumed = "" if spec.unit or not declared else " (unit not stated: the FMU's unit assumed)"
        notes.append(
            f"input '{spec.to}' from {spec.file} column '{spec.column or var}'"
            f" [{unit or 'no unit'}], {_interpolation(spec, v.type)}{assumed}"
        )
    return notes


def _interpolation(spec: SignalInputSpec, fmi_type: str) -> str:
    return spec.interpolation or ("linear" if fmi_type == "Real" else "hold")


# -- files --------------------------------------------------------------------------------


def _read_table(path: Path, columns: list[str]) -> tuple[dict[str, np.ndarray], Callable[[int], str]]:
    """Raw columns of a CSV/Parquet file and a function naming data row i (CSV: its line)."""
    import pandas as pd

    from mr_cosim.orchestrator.checks import did_you_mean

    suffix = path.suffix.lower()
    if suffix not in CSV_SUFFIXES + PARQUET_SUFFIXES:
        raise _FileProblem(f"{path.name}: unsupported file type '{suffix}'; expected .csv, .parquet or .pq")
    if not path.is_file():
        raise _FileProblem(f"signal file not found: {path} (paths are relative to the scenario file)")
    try:
        if suffix in CSV_SUFFIXES:
            frame = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
            label = lambda i: f"line {i + 2}"  # noqa: E731 - header is line 1
        else:
            frame = pd.read_parquet(path)
            label = lambda i: f"row {i + 1}"  # noqa: E731
    except Exception as err:  # noqa: BLE001 - any unreadable file is reported, never a traceback
        raise _FileProblem(f"{path.name}: cannot read the file: {str(err).strip().splitlines()[0]}") from None
    frame.columns = [str(c).strip() for c in frame.columns]
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        c = missing[0]
        raise _FileProblem(
            f"{path.name}: no column '{c}'{did_you_mean(c, list(frame.columns))} "
            f"(columns: {', '.join(frame.columns[:12])})"
        )
    if len(frame) == 0:
        raise _FileProblem(f"{path.name}: the file has no data rows")
    return {c: frame[c].to_numpy() for c in columns}, label


def _numeric(raw: np.ndarray, path: Path, column: str, label: Callable[[int], str]) -> np.ndarray:
    """Floats of a raw column; the first non-numeric, empty, NaN or infinite cell is an error."""
    if raw.dtype.kind in "fiub":
        values = raw.astype(float)
    else:
        values = np.empty(len(raw))
        for i, cell in enumerate(raw):
            text = "" if cell is None else str(cell).strip()
            low = text.lower()
            if low in ("true", "false"):
                values[i] = 1.0 if low == "true" else 0.0
                continue
            if text == "":
                raise _FileProblem(f"{path.name}, {label(i)}, column '{column}': empty cell; expected a number")
            try:
                values[i] = float(text)
            except ValueError:
                raise _FileProblem(f"{path.name}, {label(i)}, column '{column}': '{text}' is not a number") from None
    bad = np.flatnonzero(~np.isfinite(values))
    if len(bad):
        i = int(bad[0])
        kind = "NaN" if math.isnan(values[i]) else "infinite"
        more = f" ({len(bad) - 1} more)" if len(bad) > 1 else ""
        raise _FileProblem(
            f"{path.name}, {label(i)}, column '{column}': value is {kind}{more}; expected a finite number"
        )
    return values


def _check_time(t: np.ndarray, path: Path, column: str, label: Callable[[int], str]) -> None:
    d = np.diff(t)
    back = np.flatnonzero(d < 0)
    if len(back):
        i = int(back[0]) + 1
        raise _FileProblem(
            f"{path.name}, {label(i)}, column '{column}': time {t[i]!r} is before the "
            f"previous row's {t[i - 1]!r}; expected non-decreasing time"
        )
    same = d == 0
    triple = np.flatnonzero(same[1:] & same[:-1]) if len(same) > 1 else np.zeros(0, dtype=int)
    if len(triple):
        i = int(triple[0]) + 2
        raise _FileProblem(
            f"{path.name}, {label(i)}, column '{column}': time {t[i]!r} appears more than "
            "twice; expected each time at most twice (a repeated time is an event)"
        )


def load_signal_inputs(scenario: Scenario, scenario_file: str | Path | None, infos: dict[str, FmuInfo]) -> SignalInputs:
    """Read and check every signal file (targets already checked by :func:`target_issues`)."""
    base = Path(scenario_file).resolve().parent if scenario_file else Path.cwd()
    h = scenario.step
    tol = COVERAGE_RTOL * max(scenario.stop_time - scenario.start_time, h) + 1e-12
    issues: list[Issue] = []
    signals: list[Signal] = []
    cache: dict[tuple[Path, tuple[str, ...]], tuple[dict[str, np.ndarray], Callable[[int], str]]] = {}
    wanted: dict[Path, set[str]] = {}
    for spec in scenario.inputs:  # one read per file, with every column any input needs
        p = _resolve(spec.file, base)
        wanted.setdefault(p, set()).update({spec.time_column, spec.column or spec.target[1]})
    for i, spec in enumerate(scenario.inputs):
        where = f"$.inputs[{i}]"
        comp, var = spec.target
        v = infos[comp].variables[var]
        column = spec.column or var
        path = _resolve(spec.file, base)
        try:
            key = (path, tuple(sorted(wanted[path])))
            if key not in cache:
                try:
                    cache[key] = _read_table(path, sorted(wanted[path]))
                except _FileProblem:  # name the columns of *this* input when one is missing
                    cache[key] = _read_table(path, [spec.time_column, column])
            raw, label = cache[key]
            t_file = _numeric(raw[spec.time_column], path, spec.time_column, label)
            _check_time(t_file, path, spec.time_column, label)
            values = _numeric(raw[column], path, column, label) * spec.scale + spec.offset
            t = spec.time_scale * t_file + spec.time_shift
            if v.type in ("Integer", "Enumeration", "Boolean"):
                bad = (
                    np.flatnonzero(values != np.round(values))
                    if v.type != "Boolean"
                    else np.flatnonzero((values != 0.0) & (values != 1.0))
                )
                if len(bad):
                    j = int(bad[0])
                    want = "0/1 or true/false" if v.type == "Boolean" else "an integer"
                    raise _FileProblem(
                        f"{path.name}, {label(j)}, column '{column}': {values[j]!r} for the "
                        f"{v.type} input '{spec.to}'; expected {want}"
                    )
            if t[0] > scenario.start_time + tol:
                raise _FileProblem(
                    f"{path.name}, {label(0)}, column '{spec.time_column}': the data start at "
                    f"t = {t[0]!r} s, after start_time = {scenario.start_time!r} s"
                )
            if t[-1] < scenario.stop_time - tol:
                raise _FileProblem(
                    f"{path.name}, {label(len(t) - 1)}, column '{spec.time_column}': the run "
                    f"(stop_time = {scenario.stop_time!r} s) is longer than the data "
                    f"(last time {t[-1]!r} s)"
                )
        except _FileProblem as problem:
            issues.append(Issue(where, str(problem)))
            continue
        signals.append(
            Signal(
                target=spec.to,
                fmi_type=v.type,
                file=path,
                column=column,
                time_s=t,
                values=values,
                interpolation=_interpolation(spec, v.type),
                unit=spec.unit or variable_unit(v),
                sha256=file_sha256(path),
            )
        )
    if issues:
        raise ScenarioError(scenario_file, issues)
    return SignalInputs(signals)


def _resolve(file: str, base: Path) -> Path:
    p = Path(file)
    return p if p.is_absolute() else (base / p).resolve()
