"""Records chosen signals every ``every`` base steps into preallocated numpy arrays."""
from __future__ import annotations

import numpy as np
import pandas as pd

from orchestrator.model_info import NUMERIC_TYPES


class Recorder:
    """Signals are 'comp.var'.  Outputs are copied from the signal vector with one ``np.take``;
    other variables (locals, parameters) are read with one batched fmi2Get per FMU and type."""

    def __init__(self, system, signals: list[str], n_steps: int, every: int, t0: float, h: float):  # noqa: ANN001
        self.signals = list(signals)
        self.every = every
        self.t0, self.h = t0, h
        n_rows = n_steps // every + 1
        self.time = np.full(n_rows, np.nan)
        self.data = np.full((n_rows, len(signals)), np.nan)
        self.rows = 0
        in_y = [(j, system.slot[s]) for j, s in enumerate(signals) if s in system.slot]
        self.cols_y = np.array([j for j, _ in in_y], dtype=np.intp)
        self.idx_y = np.array([s for _, s in in_y], dtype=np.intp)
        self.extra = []  # (instance, fmi type, vrs, columns)
        groups: dict[tuple[str, str], list[tuple[int, int]]] = {}
        for j, s in enumerate(signals):
            if s in system.slot:
                continue
            comp, var = s.split(".", 1)
            v = system.infos[comp].variables[var]
            if v.type not in NUMERIC_TYPES:
                raise ValueError(f"cannot record {s}: type {v.type}")
            groups.setdefault((comp, v.type), []).append((j, v.valueReference))
        for (comp, typ), items in groups.items():
            self.extra.append((system.by_name[comp], typ, [vr for _, vr in items],
                               np.array([j for j, _ in items], dtype=np.intp)))
        self._y = system.y

    def maybe_record(self, n: int) -> None:
        if n % self.every == 0:
            self.record(n)

    def record(self, n: int) -> None:
        i = self.rows
        if i >= len(self.time):
            return
        self.time[i] = self.t0 + n * self.h
        row = self.data[i]
        row[self.cols_y] = self._y[self.idx_y]
        for inst, typ, vrs, cols in self.extra:
            row[cols] = inst.get_values(typ, vrs)
        self.rows = i + 1

    def frame(self) -> pd.DataFrame:
        df = pd.DataFrame(self.data[: self.rows], columns=self.signals)
        df.insert(0, "time", self.time[: self.rows])
        return df
