"""Iterative (strong) coupling: re-step a coupled group from saved FMU states until converged.

Per macro step of the group: save every member's state (fmi2GetFMUstate), guess the interface
values ``x`` (the members' outputs that other members read) at the end of the step, step the
members with inputs built from ``x``, read the new outputs ``H(x)``, and repeat from the saved
states with an accelerated update (:mod:`mr_cosim.orchestrator.algorithms.acceleration`) until
``|H(x) - x| <= atol + rtol * |x|_nominal`` for every interface value.  The converged step is an
implicit (end-of-step) coupling, stable for stiff couplings where Jacobi diverges.
``input_blend`` < 1 steps the members with the blend of start- and end-of-step input values
(0.5: trapezoidal, second order for FMUs that hold inputs over a step) and then sets the
end-of-step values before reading the outputs, so outputs with direct feedthrough are those at
t + h (FMI 2.0 requires such outputs to follow the inputs set after fmi2DoStep).  Inputs from
same-rate components stepped before the group are blended too; slower components' outputs are
held (ZOH).  Components outside the group step Gauss–Seidel around it.

The first guess of ``x`` is the ``predictor``: the start-of-step values (constant), or their
linear or quadratic extrapolation from the last two or three macro steps; a step whose first
residual is already within tolerance takes one sweep and never restores a state.

After ``max_iterations`` the iterate with the smallest residual is stepped once more and
accepted, counted and reported (``on_nonconvergence: accept``), or the run stops with a
:class:`SimulationError` naming the worst interface variable (``fail``).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from mr_cosim.orchestrator.algorithms.acceleration import IQNILS, Aitken, Relaxation
from mr_cosim.orchestrator.algorithms.base import MasterAlgorithm
from mr_cosim.orchestrator.algorithms.fused import FusedMember, GenericMember
from mr_cosim.orchestrator.algorithms.plan import GroupPlan, MemberPlan, StepPlan
from mr_cosim.orchestrator.errors import Issue, ScenarioError, SimulationError
from mr_cosim.orchestrator.fmu_instance import double_view
from mr_cosim.orchestrator.graph import AlgebraicLoopError, coupling_edges, default_group, stepping_order

_GROUP = "<group>"
#: Sweeps after which a step still unconverged restarts without the IQN-ILS pairs kept from
#: earlier steps (a step that can use them converges in 2-3).
RETRY_AFTER = 8
#: Sweeps the bracketing fallback spends looking for a sign change of the residual before its
#: regula falsi (which has the iteration budget on top).
BRACKET_SEARCH = 8


class _GroupUnit:
    def __init__(self, ratio: int):
        self.ratio = ratio
        self.name = _GROUP


class Iterative(MasterAlgorithm):
    name = "iterative"

    def __init__(self, system, n_steps: int):  # noqa: ANN001
        super().__init__(system, n_steps)
        spec = self.spec = system.scenario.algorithm
        group = self._group(system, spec)
        self._outer_order(system, group)
        inter = self._inner_order(system, group)
        self._blend_plans(system, spec, set(group))
        # the members' checkpoints through the raw fmi2Get/FreeFMUstate (save_checkpoint and
        # discard_checkpoint inlined), when every member has them
        self._raw_checkpoints = None
        if all(m._get_state is not None and m._free_state is not None for m in self.members):
            self._raw_checkpoints = [
                (m._get_state, m.c, m._checkpoint_ref, m._free_state, m._checkpoint, m) for m in self.members
            ]
        m_if = len(inter)
        if spec.acceleration == "iqn-ils":
            self.accel: Relaxation = IQNILS(spec.relaxation, spec.reuse_steps, max(m_if, 1))
        elif spec.acceleration == "aitken":
            self.accel = Aitken(spec.relaxation)
        else:
            self.accel = Relaxation(spec.relaxation)
        self.nominal = [0.0] * len(inter)  # largest |x| seen per interface value
        self.x_prev: list[float] | None = None  # interface values at the start of the last step
        self.x_prev2: list[float] | None = None  # ... and of the one before
        self.interface_names = [_slot_name(system, s) for s in inter]

    def _group(self, system, spec) -> list[str]:  # noqa: ANN001
        """The iterated components: the scenario's group, or every base-rate member of a coupling cycle."""
        group = list(spec.group) if spec.group is not None else default_group(system.scenario, system.infos)
        bad = [g for g in group if not system.infos[g].can_get_set_state]
        if bad:
            raise ScenarioError(
                None,
                [
                    Issue(
                        "$.algorithm.group",
                        f"components {bad} cannot get/set their "
                        "FMU state (canGetAndSetFMUstate=false); list a group explicitly",
                    )
                ],
            )
        self.group_names = group
        if not group:
            self.stats.notes.append("no coupling cycle found: iterative scheme reduces to Gauss-Seidel")
        return group

    def _outer_order(self, system, group: list[str]) -> None:  # noqa: ANN001
        """Stepping order of the units, the group collapsed into one node."""
        gset = set(group)
        edges = []
        for e in coupling_edges(system.scenario, system.infos):
            src = _GROUP if e.src in gset else e.src
            dst = _GROUP if e.dst in gset else e.dst
            if src != dst:
                edges.append(replace(e, src=src, dst=dst))
        names = [i.name for i in self.instances]
        unit_names = [n for n in names if n not in gset] + ([_GROUP] if group else [])
        ratios = {i.name: i.ratio for i in self.instances}
        if group:
            ratios[_GROUP] = system.by_name[group[0]].ratio
        order, self.dropped = stepping_order(unit_names, edges, ratios)
        self.group_unit = _GroupUnit(system.by_name[group[0]].ratio) if group else None
        units = [self.group_unit if n == _GROUP else system.by_name[n] for n in order]
        self.order = order
        self._due = self.due(units)

    def _inner_order(self, system, group: list[str]) -> list[int]:  # noqa: ANN001
        """A Gauss-Seidel sweep over the members; returns the interface unknowns: the member
        outputs read *before* they are produced in the sweep (the backward edges)."""
        gset = set(group)
        inner_edges = [e for e in coupling_edges(system.scenario, system.infos) if e.src in gset and e.dst in gset]
        try:
            inner, _ = stepping_order(group, inner_edges)
        except AlgebraicLoopError:
            inner = list(group)  # direct-feedthrough loop: iterate it in declaration order
        self.inner_order = inner
        self.members = [system.by_name[g] for g in inner]
        rank = {g: i for i, g in enumerate(inner)}
        back: set[int] = set()
        for m in inner:
            for _inp, s_ in system.input_sources[m]:
                src = _owner(system, s_)
                if src in gset and rank[src] >= rank[m]:
                    back.add(s_)
        inter = sorted(back)
        self.cidx = np.array(inter, dtype=np.intp)
        self.ny = len(self.y)
        self.y_start = np.zeros(self.ny)
        self.cidx_list = [int(s_) for s_ in inter]
        return inter

    def _blend_plans(self, system, spec, gset: set[str]) -> None:  # noqa: ANN001
        """Per member: which input values are blended ``(1 - b) * start + b * end`` (sources in the
        group, or same-rate components stepped before it, whose start and end values are both known),
        whether its feed-through outputs need the end-of-step inputs set again, and its sweeper."""
        scenario, blend = system.scenario, spec.input_blend
        g_ratio = self.group_unit.ratio if gset else 0
        upstream = set(self.order[: self.order.index(_GROUP)]) if gset else set()
        blend_sources = gset | {u for u in upstream if system.by_name[u].ratio == g_ratio}
        self.plans = []  # per member: per input port (positions blended, their source slots) or None
        self.refresh = []  # per member: must the end-of-step inputs be set before reading outputs?
        for m in self.members:
            plan, blended = [], set()
            for kind, port in m.inputs:
                pos = []
                if kind == "Real" and blend < 1.0 and m.name not in spec.unblended:
                    for j, inp in enumerate(port.names):
                        if _owner(system, int(port.index[j])) in blend_sources:
                            pos.append(j)
                            blended.add(inp)
                plan.append((np.array(pos, dtype=np.intp), port.index[pos].copy()) if pos else (None, None))
            self.plans.append(plan if blended else None)
            override = scenario.components[m.name].feedthrough
            used = {c.source[1] for c in scenario.connections if c.source[0] == m.name}
            self.refresh.append(any(m.info.has_feedthrough(o, inp, override) for o in used for inp in blended))
        # the hot path works on Python floats: y read/written through a ctypes view of it
        self.yc = double_view(self.y)
        self.blend_slots = sorted(
            {
                int(s_)
                for plan in self.plans
                if plan is not None
                for pos, src in plan
                if pos is not None
                for s_ in src.tolist()
            }
        )
        blend_pos = {s_: i for i, s_ in enumerate(self.blend_slots)}
        self.sweepers = [
            FusedMember(m, plan, refresh, self.yc, blend, blend_pos)
            if FusedMember.eligible(m)
            else GenericMember(m, plan, refresh, self.y, self.y_start, blend)
            for m, plan, refresh in zip(self.members, self.plans, self.refresh)
        ]
        self._need_y_start = any(isinstance(s_, GenericMember) for s_ in self.sweepers)
        self.w0ys: list[float] = []  # (1 - blend) * start-of-step value per blended source slot

    def step(self, n: int, t: float) -> None:
        y = self.y
        k = 1
        due = self._due[n % self.period]
        if self.group_unit is not None and self.group_unit in due:
            # start-of-step values, before any unit steps
            if self._need_y_start:
                self.y_start[:] = y
            yc, w0 = self.yc, 1.0 - self.spec.input_blend
            self.w0ys = [w0 * yc[s_] for s_ in self.blend_slots]
        for unit in due:
            if unit is self.group_unit:
                k = self.step_group(n, t)
            else:
                unit.set_inputs(y)
                unit.do_step(t)
                unit.get_outputs(y)
        self.record_iterations(n, k)

    def step_group(
        self, n: int, t: float, first: tuple[list[float], list[float], list[float], list[float]] | None = None
    ) -> int:
        """One macro step of the group; interface vectors are Python float lists (tiny), the
        same IEEE operations as elementwise numpy, so results do not depend on the choice.

        ``first``: ``(x_n, scale, x, hx)`` of a first sweep already made from checkpoints saved
        this step (by the compiled loop, :mod:`mr_cosim.orchestrator.native_loop`, which does the part up
        to the first residual exactly as here, with :attr:`nominal` updated); the step continues
        from there.  Returns the number of sweeps.
        """
        spec = self.spec
        yc, cidx = self.yc, self.cidx_list
        members = self.members
        x_prev, x_prev2 = self.x_prev, self.x_prev2
        if first is None:
            x_n = [yc[i] for i in cidx]
            nominal = self.nominal = [a if a >= b else b for a, b in zip(self.nominal, map(abs, x_n))]
            atol, rtol = spec.atol, spec.rtol
            scale = [atol + rtol * a for a in nominal]
            if spec.predictor == "quadratic" and x_prev2 is not None:
                # parabola through the last three values
                x = [3.0 * (a - b) + c for a, b, c in zip(x_n, x_prev, x_prev2)]
            elif spec.predictor != "constant" and x_prev is not None:
                x = [2.0 * a - b for a, b in zip(x_n, x_prev)]
            else:
                x = list(x_n)
        else:
            x_n, scale, x, hx = first
        accel_started = False
        res = math.inf
        scaled: list[float] = []
        best_res, best_x, best_scaled = math.inf, x, scaled
        converged = False
        k = 0
        try:
            if first is not None:
                pass  # the checkpoints are saved, the first sweep is done
            elif self._raw_checkpoints is None:
                for m in members:
                    m.save_checkpoint()
            else:
                for get_state, c, ref, _free, _ckpt, m in self._raw_checkpoints:
                    status = get_state(c, ref)
                    if status > 1:
                        m._fail("fmi2GetFMUstate", status, m.time)
            x_first, limit = x, spec.max_iterations
            history: list[tuple[list[float], list[float]]] = []
            while k < limit:
                k += 1
                if k > 1 or first is None:
                    hx = self.sweep(x, t, k > 1)
                history.append((x, hx))
                scaled = [abs(a - b) / c for a, b, c in zip(hx, x, scale)]  # |r| / s
                res = _max_finite(scaled)
                if not math.isfinite(res):
                    break  # the master's finiteness check names the variable
                if res < best_res:
                    best_res, best_x, best_scaled = res, x, scaled
                if res <= 1.0:
                    converged = True
                    break
                if k == RETRY_AFTER and limit == spec.max_iterations and self.accel.drop_kept():
                    # the secant pairs kept from earlier steps describe another operating point
                    # (a contact or stick-slip switch): restart this step from its first guess
                    # without them, with a full iteration budget
                    x, limit = x_first, k + spec.max_iterations
                    self.accel.start_step(np.array(scale))
                    accel_started = True
                    self.stats.reuse_restarts += 1
                    continue
                if not accel_started:  # a step converging in its first pass needs no update state
                    self.accel.start_step(np.array(scale))
                    accel_started = True
                xa, hxa = np.array(x), np.array(hx)
                x = self.accel.update(xa, hxa, hxa - xa).tolist()
            if not converged and spec.bracket and math.isfinite(res):
                sweeps, x_last, res_last, scaled_last = self._bracket(history, t, scale)
                if sweeps:  # the FMUs now hold the state of the last bracketing sweep
                    k += sweeps
                    x, res, scaled = x_last, res_last, scaled_last
                    converged = res <= 1.0
                    if converged:
                        self.stats.bracketed_steps += 1
                    elif res < best_res:
                        best_res, best_x, best_scaled = res, x, scaled
            if not converged and math.isfinite(res) and best_x is not x:
                # fallback: re-step with the iterate that had the smallest residual
                k += 1
                self.sweep(best_x, t, True)
                res, scaled = best_res, best_scaled
        finally:
            self.free_checkpoints()
        if accel_started:
            self.accel.end_step()
        self.x_prev2 = x_prev
        self.x_prev = x_n
        if res > 1.0 and math.isfinite(res):
            st = self.stats
            st.nonconverged_steps += 1
            st.max_residual = max(st.max_residual, res)
            if len(st.first_nonconverged_times) < 10:
                st.first_nonconverged_times.append(t)
            if spec.on_nonconvergence == "fail":
                j = int(np.argmax(scaled))
                comp, var = self.interface_names[j].split(".", 1)
                raise SimulationError(
                    comp,
                    t,
                    f"interface did not converge in {spec.max_iterations} iterations (scaled residual {res:.3g})",
                    var,
                )
        return k

    def _bracket(
        self, history: list[tuple[list[float], list[float]]], t: float, scale: list[float]
    ) -> tuple[int, list[float], float, list[float]]:
        """Regula falsi (Illinois) on the interface value with the largest residual, between two
        sweeps of this step whose residuals in it have opposite signs; the other values take the
        latest outputs.  This finds the fixed point where the quasi-Newton steps stall at a
        fold of the map (a residual with a local extremum near the root).  Without such a pair it
        first steps from the best sweep towards its output, doubling the step, to find one.
        Returns ``(sweeps, x, max scaled residual, scaled residuals)`` of its last sweep
        (``(0, [], inf, [])`` when it made none).
        """
        best = min(range(len(history)), key=lambda i: self._scaled_max(history[i], scale))
        x_best, hx_best = history[best]
        j = max(range(len(scale)), key=lambda i: abs(hx_best[i] - x_best[i]) / scale[i])
        pos = [(x[j], hx[j] - x[j]) for x, hx in history if hx[j] - x[j] > 0.0]
        neg = [(x[j], hx[j] - x[j]) for x, hx in history if hx[j] - x[j] < 0.0]
        sweeps, x, res, scaled = 0, [], math.inf, []
        if not pos or not neg:
            # every residual has one sign: step from the best sweep towards its output, doubling
            # the step, until the sign changes
            xj, rj, d = x_best[j], hx_best[j] - x_best[j], hx_best[j] - x_best[j]
            while sweeps < BRACKET_SEARCH and (not pos or not neg):
                x = list(hx_best)
                x[j] = xj + d
                hx = self.sweep(x, t, True)
                sweeps += 1
                scaled = [abs(a - b) / c for a, b, c in zip(hx, x, scale)]
                res = _max_finite(scaled)
                if res <= 1.0 or not math.isfinite(res):
                    return sweeps, x, res, scaled
                r_new = hx[j] - x[j]
                (pos if r_new > 0.0 else neg).append((x[j], r_new))
                d *= 2.0
            if not pos or not neg:
                return sweeps, x, res, scaled
        (xa, ra), (xb, rb) = min(((p, q) for p in pos for q in neg), key=lambda pq: abs(pq[0][0] - pq[1][0]))
        base, side = list(hx_best), 0
        while sweeps < self.spec.max_iterations + BRACKET_SEARCH and ra != rb:
            x = list(base)
            x[j] = xb - rb * (xb - xa) / (rb - ra)
            hx = self.sweep(x, t, True)
            sweeps += 1
            scaled = [abs(a - b) / c for a, b, c in zip(hx, x, scale)]
            res = _max_finite(scaled)
            if res <= 1.0 or not math.isfinite(res):
                break
            rj = hx[j] - x[j]
            if (rj > 0.0) == (ra > 0.0):
                xa, ra = x[j], rj
                if side == -1:
                    rb *= 0.5  # Illinois: the end kept twice is weighted down
                side = -1
            else:
                xb, rb = x[j], rj
                if side == 1:
                    ra *= 0.5
                side = 1
            base = hx
        return sweeps, x, res, scaled

    @staticmethod
    def _scaled_max(pair: tuple[list[float], list[float]], scale: list[float]) -> float:
        x, hx = pair
        return _max_finite([abs(a - b) / c for a, b, c in zip(hx, x, scale)])

    def free_checkpoints(self) -> None:
        """fmi2FreeFMUstate of every member's saved checkpoint (the handle is then cleared:
        pythonfmu leaves a freed handle in place, and freeing it again would be a double free)."""
        if self._raw_checkpoints is None:
            for m in self.members:
                m.discard_checkpoint()
            return
        for _get, c, ref, free_state, ckpt, m in self._raw_checkpoints:
            if ckpt.value:
                status = free_state(c, ref)
                ckpt.value = None
                if status > 1:
                    m._fail("fmi2FreeFMUstate", status, m.time)

    #: the compiled loop's version of :meth:`sweep` while it runs (mr_cosim.orchestrator.native_loop)
    native_sweep = None

    def sweep(self, x: list[float], t: float, restore: bool) -> list[float]:
        """One Gauss–Seidel pass over the members with interface guess ``x`` (from the saved
        start-of-step checkpoints if ``restore``); returns the new interface values."""
        if self.native_sweep is not None:
            return self.native_sweep(x, t, restore)
        yc, cidx = self.yc, self.cidx_list
        if restore:
            for m in self.members:
                m.restore_checkpoint()
        for i, v in zip(cidx, x):
            yc[i] = v
        w0ys = self.w0ys
        for sweeper in self.sweepers:
            sweeper.step(t, w0ys)
        return [yc[i] for i in cidx]

    def plan(self) -> StepPlan:
        group = None
        if self.group_unit is not None:
            index = {id(inst): i for i, inst in enumerate(self.instances)}
            blend_pos = {s_: i for i, s_ in enumerate(self.blend_slots)}
            members = []
            for m, plan, refresh in zip(self.members, self.plans, self.refresh):
                ports = []
                for k, (_kind, port) in enumerate(m.inputs):
                    b = [-1] * port.n
                    if plan is not None and plan[k][0] is not None:
                        for j, s_ in zip(plan[k][0].tolist(), plan[k][1].tolist()):
                            b[j] = blend_pos[s_]
                    ports.append(tuple(b))
                members.append(MemberPlan(index[id(m)], tuple(ports), bool(refresh)))
            spec = self.spec
            group = GroupPlan(
                tuple(members),
                tuple(self.cidx_list),
                tuple(self.blend_slots),
                spec.input_blend,
                spec.predictor,
                spec.atol,
                spec.rtol,
            )
        return StepPlan(jacobi=False, period=self.period, schedule=self.schedule(self._due), group=group)

    def describe(self) -> dict:
        return {
            "name": self.name,
            "group": self.group_names,
            "order": self.order,
            "inner_order": self.inner_order,
            "interface": self.interface_names,
            "acceleration": self.spec.acceleration,
            "delayed_connections": sorted({e.connection.label() for e in self.dropped}),
        }


def _max_finite(values: list[float]) -> float:
    """max(values) (0 for none), or inf if any value is not finite (as numpy's max would be)."""
    if not values:
        return 0.0
    total = sum(values)  # the values are >= 0: a finite sum means every value is finite
    if math.isfinite(total) or all(map(math.isfinite, values)):  # (or the sum overflowed)
        return max(values)
    return math.inf


def _owner(system, slot: int) -> str:  # noqa: ANN001
    return _slot_name(system, slot).split(".", 1)[0]


def _slot_name(system, slot: int) -> str:  # noqa: ANN001
    for name, s in system.slot.items():
        if s == slot:
            return name
    raise KeyError(slot)
