"""Coupling graphs: stepping order, direct-feedthrough (algebraic) loops, iterative groups.

Component graph: an edge a → b for every connection ``a.y -> b.u``.  Gauss–Seidel needs an order
in which each component steps after the components whose fresh outputs it needs.  Cycles of the
component graph are broken in tiers, and only inside strongly connected components:

1. edges into a *slower* component (it samples the faster outputs at the start of its step),
2. edges into an input without direct feedthrough (the consumer integrates it; the start-of-step
   value suffices), per the FMU's ModelStructure or the scenario's ``feedthrough`` override,
3. connections the scenario lists in ``break_connections``.

A cycle that survives all three is an algebraic loop (every input on it feeds an output on it
instantaneously); it is reported with the connections that form it.
"""

from __future__ import annotations

import graphlib
import heapq
from dataclasses import dataclass

import numpy as np

from mr_cosim.orchestrator.model_info import FmuInfo
from mr_cosim.orchestrator.scenario import Connection, Scenario


@dataclass(frozen=True)
class Edge:
    src: str
    dst: str
    connection: Connection
    into_slower: bool
    feedthrough: bool
    broken: bool


class AlgebraicLoopError(ValueError):
    """A direct-feedthrough cycle that no ordering resolves."""

    def __init__(self, cycle: list[str], connections: list[str]):
        self.cycle = cycle
        self.connections = connections
        super().__init__(
            "direct-feedthrough (algebraic) loop through "
            + " -> ".join(cycle)
            + f" via {connections}; break it with algorithm.break_connections, mark a component "
            '"feedthrough": false if its outputs are states, or use the iterative algorithm'
        )


def _norm(label: str) -> str:
    return label.replace(" ", "").replace("→", "->")


def coupling_edges(scenario: Scenario, infos: dict[str, FmuInfo], breaks: list[str] = ()) -> list[Edge]:
    broken = {_norm(b) for b in breaks}
    out = []
    for con in scenario.connections:
        (a, _y), (b, u) = con.source, con.target
        ft = input_feeds_coupling(scenario, infos, b, u)
        out.append(Edge(a, b, con, scenario.ratio(b) > scenario.ratio(a), ft, _norm(con.label()) in broken))
    return out


def input_feeds_coupling(scenario: Scenario, infos: dict[str, FmuInfo], component: str, input_name: str) -> bool:
    """Does ``component.input_name`` reach, at the same instant, an output that is connected?

    Outputs that are only recorded (e.g. an acceleration) do not couple the system, so their
    direct dependence on the input does not matter for ordering.  The scenario's
    ``feedthrough`` override wins.
    """
    override = scenario.components[component].feedthrough
    if override is not None:
        return override
    info = infos[component]
    rate = scenario.ratio(component)
    # outputs read only by slower components do not count: those edges are delayed anyway
    used = {
        c.source[1] for c in scenario.connections if c.source[0] == component and scenario.ratio(c.target[0]) <= rate
    }
    return any(info.has_feedthrough(o, input_name) for o in used)


def strongly_connected(nodes: list[str], edges: list[tuple[str, str]]) -> list[list[str]]:
    """Strongly connected components (scipy.sparse.csgraph), each in ``nodes`` order."""
    from scipy.sparse import csr_matrix  # (imported here: keeps the CLI's start-up fast)
    from scipy.sparse.csgraph import connected_components

    idx = {n: i for i, n in enumerate(nodes)}
    n = len(nodes)
    if edges:
        rows = [idx[a] for a, _ in edges]
        cols = [idx[b] for _, b in edges]
        mat = csr_matrix((np.ones(len(edges)), (rows, cols)), shape=(n, n))
    else:
        mat = csr_matrix((n, n))
    _, labels = connected_components(mat, directed=True, connection="strong")
    groups: dict[int, list[str]] = {}
    for node in nodes:
        groups.setdefault(int(labels[idx[node]]), []).append(node)
    return list(groups.values())


def _ordered_toposort(nodes: list[str], edges: set[tuple[str, str]], ratios: dict[str, int] | None = None) -> list[str]:
    """Kahn's algorithm; ties go to slower components first (they sample at the start of their
    step), then to the declaration order of ``nodes``; raises graphlib.CycleError on cycles."""
    ratios = ratios or {}
    rank = {n: (-ratios.get(n, 1), i) for i, n in enumerate(nodes)}
    ts = graphlib.TopologicalSorter({n: set() for n in nodes})
    for a, b in edges:
        ts.add(b, a)
    ts.prepare()  # raises graphlib.CycleError with one cycle
    indeg = {n: 0 for n in nodes}
    succ: dict[str, list[str]] = {n: [] for n in nodes}
    for a, b in edges:
        indeg[b] += 1
        succ[a].append(b)
    heap = [(rank[n], n) for n in nodes if indeg[n] == 0]
    heapq.heapify(heap)
    order = []
    while heap:
        _, n = heapq.heappop(heap)
        order.append(n)
        for m in succ[n]:
            indeg[m] -= 1
            if indeg[m] == 0:
                heapq.heappush(heap, (rank[m], m))
    return order


def stepping_order(
    nodes: list[str], edges: list[Edge], ratios: dict[str, int] | None = None
) -> tuple[list[str], list[Edge]]:
    """Order ``nodes`` for sequential stepping; returns the order and the edges dropped to get it.

    ``ratios``: communication step of each node in base steps (slower nodes first on ties).
    """
    dropped: list[Edge] = [e for e in edges if e.broken]
    live = [e for e in edges if not e.broken and e.src != e.dst]
    for tier in ("into_slower", "no_feedthrough"):
        sccs = [set(s) for s in strongly_connected(nodes, [(e.src, e.dst) for e in live]) if len(s) > 1]
        if not sccs:
            break
        keep = []
        for e in live:
            inside = any(e.src in s and e.dst in s for s in sccs)
            drop = inside and (e.into_slower if tier == "into_slower" else not e.feedthrough)
            (dropped if drop else keep).append(e)
        live = keep
    try:
        order = _ordered_toposort(nodes, {(e.src, e.dst) for e in live}, ratios)
    except graphlib.CycleError as err:
        cycle = list(err.args[1])
        pairs = set(zip(cycle[1:], cycle[:-1])) | set(zip(cycle[:-1], cycle[1:]))
        cons = sorted({e.connection.label() for e in live if (e.src, e.dst) in pairs})
        raise AlgebraicLoopError(list(reversed(cycle)), cons) from None
    return order, dropped


def algebraic_loops(scenario: Scenario, infos: dict[str, FmuInfo]) -> list[list[str]]:
    """Variable-level direct-feedthrough cycles (each as a list of 'comp.var' names)."""
    nodes: list[str] = []
    edges: list[tuple[str, str]] = []
    seen: set[str] = set()

    def add(n: str) -> None:
        if n not in seen:
            seen.add(n)
            nodes.append(n)

    for con in scenario.connections:
        add(con.from_)
        add(con.to)
        edges.append((con.from_, con.to))
    for name, info in infos.items():
        override = scenario.components[name].feedthrough
        for inp in info.inputs:
            for out in info.outputs:
                a, b = f"{name}.{inp.name}", f"{name}.{out.name}"
                if a in seen and b in seen and info.has_feedthrough(out.name, inp.name, override):
                    edges.append((a, b))
    return [s for s in strongly_connected(nodes, edges) if len(s) > 1]


def default_group(scenario: Scenario, infos: dict[str, FmuInfo]) -> list[str]:
    """Base-rate components on coupling cycles (candidates for the iterative scheme)."""
    fast = [n for n in scenario.components if scenario.ratio(n) == 1]
    fast_set = set(fast)
    edges = [
        (c.source[0], c.target[0])
        for c in scenario.connections
        if c.source[0] in fast_set and c.target[0] in fast_set and c.source[0] != c.target[0]
    ]
    members = {n for s in strongly_connected(fast, edges) if len(s) > 1 for n in s}
    return [n for n in scenario.components if n in members]
