"""Fused per-member step of the iterative scheme's sweep: set inputs, fmi2DoStep, get outputs.

The interface vectors of a coupled group are tiny (a few values), where numpy's per-call cost
dominates.  :class:`FusedMember` therefore does one member's part of a Gauss–Seidel pass with
Python floats: it reads the signal vector through a ctypes view (``yc[s]`` is a Python float),
writes the input values into the port buffers through ctypes views of them (the same memory
:class:`mr_cosim.orchestrator.fmu_instance.FmuInstance` sets from, so its change detection stays valid),
and calls the raw C functions with preconverted arguments bound once.  The values are computed
with the same IEEE operations as the vectorised path (``blend * y[s] + (1 - blend) * y_start[s]``
for blended inputs, ``y[s]`` otherwise), so results are bit-identical.

Members with a non-Real or large input port, or a Real output port not read in place, use
:class:`GenericMember` (the :class:`FmuInstance` methods).
"""

from __future__ import annotations

import ctypes

import numpy as np

from mr_cosim.orchestrator.fmu_instance import FmuInstance, double_view

#: input ports up to this many values are set element by element
SMALL_PORT = FmuInstance.SMALL_PORT


class GenericMember:
    """One member's sweep step through the :class:`FmuInstance` methods (any port kinds)."""

    def __init__(
        self, inst: FmuInstance, plan: list | None, refresh: bool, y: np.ndarray, y_start: np.ndarray, blend: float
    ):
        self.inst, self.plan, self.refresh = inst, plan, refresh
        self.y, self.y_start, self.blend = y, y_start, blend

    def step(self, t: float, w0ys: list[float]) -> None:
        m, y = self.inst, self.y
        if self.plan is None:
            m.set_inputs(y)
        else:
            m.set_inputs_blended(y, self.y_start, self.blend, self.plan)
        m.do_step(t, no_set_prior=False)
        if self.refresh:
            m.set_inputs(y)  # end-of-step inputs: feedthrough outputs consistent at t + h
        m.get_outputs(y)


class FusedMember:
    """One member's sweep step with Python floats and raw C calls (see the module docstring).

    ``blend_pos`` maps a blended source slot to its position in the per-step list ``w0ys`` of
    ``(1 - blend) * y_start[slot]`` values the caller computes once per macro step.
    """

    def __init__(
        self,
        inst: FmuInstance,
        plan: list | None,
        refresh: bool,
        yc: ctypes.Array,
        blend: float,
        blend_pos: dict[int, int],
    ):
        self.inst = inst
        self.c = inst.c
        self.yc = yc
        self.blend = blend
        self.refresh = refresh
        self.do_step_fn = inst._do_step
        self.h = inst.step_size
        self.ports = []  # (setter, vr, cn, ptr, cbuf, plain [(j, slot)], mixed [(j, slot, w0ys pos)], kind)
        self.all_items = []  # per port: every (j, slot), for the end-of-step refresh
        for k, (setter, port) in enumerate(inst._in_fast):
            pos = set() if plan is None or plan[k][0] is None else set(plan[k][0].tolist())
            slots = port.index.tolist()
            plain = [(j, s) for j, s in enumerate(slots) if j not in pos]
            mixed = [(j, s, blend_pos[s]) for j, s in enumerate(slots) if j in pos]
            self.ports.append((setter, port.vr, port.cn, port.ptr, double_view(port.buf), plain, mixed, port.kind))
            self.all_items.append(list(enumerate(slots)))
        self.outs = [(getter, port.vr, port.cn, port.direct, port.kind) for getter, port in inst._out_fast]

    @staticmethod
    def eligible(inst: FmuInstance) -> bool:
        """Small Real input ports only, every output port read in place."""
        return all(p.is_real and p.n <= SMALL_PORT for _s, p in inst._in_fast) and all(
            p.direct is not None for _g, p in inst._out_fast
        )

    def step(self, t: float, w0ys: list[float]) -> None:
        c, yc, blend, inst = self.c, self.yc, self.blend, self.inst
        for setter, vr, cn, ptr, cbuf, plain, mixed, kind in self.ports:
            for j, s in plain:
                cbuf[j] = yc[s]
            for j, s, b in mixed:
                cbuf[j] = blend * yc[s] + w0ys[b]
            status = setter(c, vr, cn, ptr)
            if status > 1:
                inst._fail(f"fmi2Set{kind}", status, inst.time)
        inst.time = t
        status = self.do_step_fn(c, t, self.h, False)
        if status > 1:
            inst._fail("fmi2DoStep", status, t)
        inst.time = t + self.h
        if self.refresh:  # end-of-step inputs: feedthrough outputs consistent at t + h
            for (setter, vr, cn, ptr, cbuf, _p, _m, kind), items in zip(self.ports, self.all_items):
                for j, s in items:
                    cbuf[j] = yc[s]
                status = setter(c, vr, cn, ptr)
                if status > 1:
                    inst._fail(f"fmi2Set{kind}", status, inst.time)
        for getter, vr, cn, direct, kind in self.outs:
            status = getter(c, vr, cn, direct)
            if status > 1:
                inst._fail(f"fmi2Get{kind}", status, inst.time)
