"""Every shipped scenario (scenarios/*.json, scenarios/**/*.json) runs on the compiled loop.

Whether the compiled loop covers a system depends on its structure only — the FMU of each
component, the connections, the recorded signals, the algorithm and its group — not on parameter
values; scenarios of one structure are checked once.  Each structure is built and bound to the
compiled loop (no FMI mode change, so controllers that build an optimiser at initialisation cost
nothing); the ones without an NMPC controller also run a few macro steps with ``native=True``.
Skipped without a C compiler (then the Python loop runs and records why).
"""

from __future__ import annotations

import ctypes
import json
from pathlib import Path

import pytest

from mr_cosim.commands.run import builtin_fmu
from mr_cosim.orchestrator import native_loop
from mr_cosim.orchestrator.algorithms import make_algorithm
from mr_cosim.orchestrator.checks import load_component_infos
from mr_cosim.orchestrator.master import recorded_signals, simulate
from mr_cosim.orchestrator.recorder import Recorder
from mr_cosim.orchestrator.scenario import load_scenario
from mr_cosim.orchestrator.system import build_system

ROOT = Path(__file__).resolve().parent.parent / "scenarios"
FILES = sorted(f for f in set(ROOT.glob("*.json")) | set(ROOT.glob("**/*.json")) if f.name != "scenario.schema.json")


def _structure(path: Path) -> tuple:
    d = json.loads(path.read_text())
    comps = tuple(
        sorted((n, c["fmu"], c.get("step"), tuple(sorted(c.get("parameters", {})))) for n, c in d["components"].items())
    )
    cons = tuple(sorted((c["from"], c["to"]) for c in d["connections"]))
    alg = {
        k: v
        for k, v in d.get("algorithm", {}).items()
        if k in ("name", "group", "unblended", "input_blend", "order", "break_connections")
    }
    rec = d.get("recording", {})
    return comps, cons, json.dumps(alg, sort_keys=True), tuple(rec.get("signals") or ()), rec.get("refresh_outputs")


def _representatives() -> dict[str, list[str]]:
    groups: dict[tuple, list[Path]] = {}
    for f in FILES:
        groups.setdefault(_structure(f), []).append(f)
    return {str(v[0].relative_to(ROOT)): [str(p.relative_to(ROOT)) for p in v] for v in groups.values()}


REPS = _representatives()


@pytest.fixture(scope="module")
def kernel():
    if native_loop.find_c_compiler() is None:
        pytest.skip("no C compiler: the Python loop runs (and says so)")
    return native_loop.load_kernel()


def test_every_shipped_scenario_is_covered():
    assert len(FILES) >= 40 and sum(len(v) for v in REPS.values()) == len(FILES)


@pytest.mark.parametrize("rep", sorted(REPS), ids=lambda r: r.replace("/", "-").removesuffix(".json"))
def test_shipped_scenario_runs_on_the_compiled_loop(kernel, rep):
    path = ROOT / rep
    steps = [c.get("step") or 0.0 for c in json.loads(path.read_text())["components"].values()]
    # a few base steps, and a whole number of the slowest component's steps (the master does not round)
    stop = max(0.003, *steps)
    sc, _raw = load_scenario(path, [f"stop_time={stop!r}"])
    infos = load_component_infos(sc, path, builtin_fmu)
    nmpc = any("Nmpc" in c.fmu or "NMPC" in c.fmu.upper() for c in sc.components.values())
    if not nmpc:  # a few steps, the compiled loop required
        r = simulate(sc, infos, progress=False, native=True)
        assert r.complete, f"{rep}: {r.error}"
        assert r.statistics["stepping_loop"] == "native"
        return
    signals = recorded_signals(sc, infos)
    system = build_system(sc, infos, needed=set(signals), logging_on=False)
    try:
        alg = make_algorithm(system, 3)
        rec = Recorder(system, signals, 3, sc.record_every(), sc.start_time, sc.step)
        clock, flag = (ctypes.c_double * 1)(0.0), ctypes.c_int32(0)
        try:
            native_loop.NativeLoop.create(system, alg, [rec], sc.start_time, sc.step, 0, clock, flag)
        except native_loop.KernelUnavailable as why:
            pytest.fail(f"{rep} (and {REPS[rep][1:]}) would fall back to the Python loop: {why}")
    finally:
        system.close()
