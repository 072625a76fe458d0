"""Records chosen signals every ``every`` base steps into preallocated numpy arrays."""

from __future__ import annotations

import numpy as np
import pandas as pd

from mr_cosim.orchestrator.model_info import NUMERIC_TYPES
from mr_cosim.orchestrator.observers import Observer, RecordProgram


class Recorder(Observer):
    """Signals are 'comp.var'.  Outputs are copied from the signal vector with one ``np.take``;
    other variables (locals, parameters) are read with one batched fmi2Get per FMU and type.
    An :class:`~mr_cosim.orchestrator.observers.Observer` whose :meth:`record_program` the compiled loop runs."""

    def __init__(self, system, signals: list[str], n_steps: int, every: int, t0: float, h: float):  # noqa: ANN001
        self.signals = list(signals)
        self.every = every
        self.t0, self.h = t0, h
        n_rows = n_steps // every + 1
        self.time = np.full(n_rows, np.nan)
        self.data = np.full((n_rows, len(signals)), np.nan)
        self._rows = np.zeros(1, dtype=np.int64)  # (shared with the compiled loop)
        connected = {c.from_ for c in system.scenario.connections}
        refresh = system.scenario.recording.refresh_outputs
        observed = {s for s in signals if s in system.slot and s not in connected} if refresh else set()
        in_y = [(j, system.slot[s]) for j, s in enumerate(signals) if s in system.slot and s not in observed]
        self.cols_y = np.array([j for j, _ in in_y], dtype=np.intp)
        self.idx_y = np.array([s for _, s in in_y], dtype=np.intp)
        self.extra = []  # (instance, fmi type, vrs, columns)
        groups: dict[tuple[str, str], list[tuple[int, int]]] = {}
        for j, s in enumerate(signals):
            if s in system.slot and s not in observed:
                continue
            comp, var = s.split(".", 1)
            v = system.infos[comp].variables[var]
            if v.type not in NUMERIC_TYPES and v.type != "String":
                raise ValueError(f"cannot record {s}: type {v.type}")
            groups.setdefault((comp, v.type), []).append((j, v.valueReference))
        self.refresh = sorted(
            {c for (c, _t) in groups if any(f"{c}.{v}" in observed for v in [x.name for x in system.infos[c].outputs])}
        )
        #: String columns (as FMPy's String columns): one Python list of values per column
        self.text: dict[int, list] = {}
        for (comp, typ), items in groups.items():
            inst = system.by_name[comp]
            cols = np.array([j for j, _ in items], dtype=np.intp)
            if typ == "String":  # (kind "String" keeps the run on the Python recorder)
                self.extra.append((inst, "String", [vr for _, vr in items], cols))
                self.text.update({int(j): [None] * n_rows for j in cols})
                continue
            kind, port = inst.make_port(typ, [vr for _, vr in items])
            self.extra.append((inst, kind, port, cols))
        self.refresh_instances = [system.by_name[c] for c in self.refresh]
        self._y = system.y
        #: the signals held in y are the first columns (the usual case): one take into the row
        self._cols_leading = bool(np.array_equal(self.cols_y, np.arange(len(self.cols_y))))

    @property
    def rows(self) -> int:
        """Rows recorded so far."""
        return int(self._rows[0])

    def observe(self, m: int, t: float) -> None:
        self.record(m)

    def record_program(self) -> RecordProgram | None:
        if self.text:  # String columns are Python objects: the compiled loop calls observe() instead
            return None
        return RecordProgram(
            self.time,
            self.data,
            self._rows,
            self.t0,
            self.h,
            self.cols_y,
            self.idx_y,
            list(self.refresh_instances),
            list(self.extra),
        )

    def record(self, n: int) -> None:
        i = int(self._rows[0])
        if i >= len(self.time):
            return
        self.time[i] = self.t0 + n * self.h
        row = self.data[i]
        if self._cols_leading:
            self._y.take(self.idx_y, out=row[: len(self.idx_y)])
        else:
            row[self.cols_y] = self._y[self.idx_y]
        for inst in self.refresh_instances:  # outputs consistent with the inputs as they are now
            inst.set_inputs_if_changed(self._y)
        for inst, kind, port, cols in self.extra:
            if kind == "String":
                for j, value in zip(cols, inst.get_strings(port)):
                    self.text[int(j)][i] = value
                continue
            row[cols] = inst.read_port(kind, port)
        self._rows[0] = i + 1

    def frame(self) -> pd.DataFrame:
        df = pd.DataFrame(self.data[: self.rows], columns=self.signals)
        for j, values in self.text.items():
            df[self.signals[j]] = pd.Series(values[: self.rows], dtype=object)
        df.insert(0, "time", self.time[: self.rows])
        return df
