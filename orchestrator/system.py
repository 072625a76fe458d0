"""The coupled system at run time: FMU instances, the signal vector and the wiring.

Every numeric output of every component owns one slot of a float64 *signal vector* ``y``;
a connection ``a.y -> b.u`` is an index into ``y`` stored with ``b``'s input port.  The
algorithms move values with those precomputed index arrays only.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import extract

from mr_cosim.orchestrator.fmu_instance import FmuInstance, LogSink
from mr_cosim.orchestrator.model_info import NUMERIC_TYPES, FmuInfo
from mr_cosim.orchestrator.scenario import Scenario

_TYPES = ("Real", "Integer", "Boolean", "Enumeration")


@dataclass
class System:
    scenario: Scenario
    infos: dict[str, FmuInfo]
    instances: list[FmuInstance]
    y: np.ndarray
    #: 'comp.var' -> slot in y (outputs only; used during setup, never in the hot loop)
    slot: dict[str, int]
    #: per instance: 'input name' -> slot in y of its source, in port order
    input_sources: dict[str, list[tuple[str, int]]]
    workdir: Path
    by_name: dict[str, FmuInstance] = field(default_factory=dict)

    @property
    def signal_slots(self) -> np.ndarray:
        """Slots of the scenario's signal inputs (``inputs`` order) in ``y``."""
        return np.array(
            [self.slot[signal_slot_name(i, s.to)] for i, s in enumerate(self.scenario.inputs)], dtype=np.intp
        )

    def close(self) -> None:
        fatal = {i.info.path for i in self.instances if i.worst_status >= 4}
        for inst in self.instances:
            inst.close(fatal=inst.info.path in fatal)
        shutil.rmtree(self.workdir, ignore_errors=True)

    def nonfinite(self) -> list[str]:
        """Names of outputs whose current value is NaN or infinite."""
        names = {i: n for n, i in self.slot.items()}
        return [names[int(i)] for i in np.flatnonzero(~np.isfinite(self.y))]


def signal_slot_name(index: int, target: str) -> str:
    """Name of the slot that carries signal input ``index`` (not a component output)."""
    return f"$inputs[{index}].{target}"


def build_system(
    scenario: Scenario,
    infos: dict[str, FmuInfo],
    log_sink: LogSink | None = None,
    logging_on: bool = True,
    needed: set[str] | None = None,
) -> System:
    """Extract, instantiate and wire every component (no FMI mode changes yet).

    ``needed``: the outputs ('comp.var') read every step besides the connected ones (the
    recorded signals); other outputs keep a slot in ``y`` but are never fetched.  ``None``:
    read every output.
    """
    if needed is not None:
        needed = set(needed) | {c.from_ for c in scenario.connections}
    workdir = Path(tempfile.mkdtemp(prefix="cosim_fmus_"))
    extracted: dict[Path, str] = {}
    slot: dict[str, int] = {}
    for name, info in infos.items():
        # per component and type, the outputs read every step get consecutive slots first, so
        # a Real port is read straight into y (FmuInstance.bind_signal_vector)
        numeric = [v for v in info.outputs if v.type in NUMERIC_TYPES]
        read = [v for v in numeric if needed is None or f"{name}.{v.name}" in needed]
        read.sort(key=lambda v: _TYPES.index(v.type))  # stable: model-description order per type
        read_names = {v.name for v in read}
        for v in read + [v for v in numeric if v.name not in read_names]:
            slot[f"{name}.{v.name}"] = len(slot)
    for i, s in enumerate(scenario.inputs):  # values written by the master at each communication point
        slot[signal_slot_name(i, s.to)] = len(slot)
    y = np.zeros(len(slot))
    instances: list[FmuInstance] = []
    sources: dict[str, list[tuple[str, int]]] = {}
    try:
        for name, info in infos.items():
            if info.path not in extracted:
                extracted[info.path] = extract(
                    str(info.path), unzipdir=str(workdir / f"{len(extracted)}_{info.path.stem}")
                )
            inst = FmuInstance(
                name,
                info,
                extracted[info.path],
                scenario.ratio(name),
                scenario.step,
                log_sink=log_sink,
                logging_on=logging_on,
            )
            instances.append(inst)
            for t in _TYPES:
                outs = [v for v in info.outputs if v.type == t and (needed is None or f"{name}.{v.name}" in needed)]
                inst.add_port(
                    "out",
                    t,
                    [v.valueReference for v in outs],
                    np.array([slot[f"{name}.{v.name}"] for v in outs], dtype=np.intp),
                    [v.name for v in outs],
                )
            # (input name, source slot): connections, then signal inputs (slots after the outputs)
            cons = [(c.target[1], slot[c.from_]) for c in scenario.connections if c.target[0] == name]
            cons += [
                (s.target[1], slot[signal_slot_name(i, s.to)])
                for i, s in enumerate(scenario.inputs)
                if s.target[0] == name
            ]
            ordered: list[tuple[str, int]] = []
            for t in _TYPES:
                mine = [c for c in cons if info.variables[c[0]].type == t]
                inst.add_port(
                    "in",
                    t,
                    [info.variables[var].valueReference for var, _ in mine],
                    np.array([s_ for _, s_ in mine], dtype=np.intp),
                    [var for var, _ in mine],
                )
                ordered += mine
            sources[name] = ordered
            inst.bind_signal_vector(y)
    except BaseException:  # (also Ctrl-C while loading: no instance or temp dir left behind)
        for inst in instances:
            inst.close()
        shutil.rmtree(workdir, ignore_errors=True)
        raise
    system = System(scenario, infos, instances, y, slot, sources, workdir)
    system.by_name = {i.name: i for i in instances}
    return system
