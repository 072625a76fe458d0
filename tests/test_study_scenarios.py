"""Every scenario in scenarios/ (recursively) matches the published schema and runs at a shortened
stop time; the study generator reproduces the committed study files; sweep files expand."""
from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import numpy as np
import pandas as pd
import pytest

from mr_cosim import sweeps as sw

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = ROOT / "scenarios" / "scenario.schema.json"
SCENARIOS = sorted(p for p in (ROOT / "scenarios").rglob("*.json") if p != SCHEMA)
SWEEPS = sorted((ROOT / "sweeps").glob("*.json"))
#: Shortened stop time [s]: long enough for several 10 ms controller steps, short enough for CI.
STOP_S = 0.05


def _rel(p: Path) -> str:
    return str(p.relative_to(ROOT))


@pytest.fixture(scope="module")
def coarse_pluts(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Coarse P-LUTs (same soils, a few loads/slips) so off-road scenarios start in seconds.

    The full thesis grid is generated (1-2 min per soil) on the first full-length run instead."""
    from mr_cosim.components.terrain.plut import generate_plut
    from mr_cosim.components.terrain.soil import get_soil
    from mr_cosim.datafiles import save_plut

    d = tmp_path_factory.mktemp("pluts")
    loads = np.concatenate([np.linspace(100.0, 10_000.0, 34)])
    slips = np.linspace(-0.5, 0.99, 16)
    out = {}
    for name in ("dry_sand", "upland_sandy_loam"):
        table = generate_plut(get_soil(name), loads_N=loads, slips=slips, workers=1, progress=False)
        out[name] = save_plut(d / f"plut_{name}.npz", table)
    return out


@pytest.mark.parametrize("path", SCENARIOS, ids=_rel)
def test_scenario_matches_schema(path: Path) -> None:
    schema = json.loads(SCHEMA.read_text())
    jsonschema.validate(json.loads(path.read_text()), schema)


def _overrides(data: dict, pluts: dict[str, Path]) -> list[str]:
    overrides = [f"stop_time={STOP_S}"]
    for name, comp in data["components"].items():
        params = comp.get("parameters", {})
        if comp["fmu"] == "TyreSoil" or (comp["fmu"] == "QuarterCarNMPCController"
                                         and params.get("prediction") == "off_road"):
            soil = params.get("soil", "dry_sand")
            overrides.append(f"{name}.plut_file={json.dumps(str(pluts[soil]))}")
    if data.get("initialisation", {}).get("settle"):
        overrides.append("initialisation.settle.duration=0.01")
    return overrides


def _expected_cost(data: dict) -> int:
    """Rough set-up cost rank of a shortened run (the NMPC FMUs build their controller first), so
    the two workers start the slow cases first and finish together (longest first)."""
    fmus = {(c["fmu"], c.get("parameters", {}).get("prediction")) for c in data["components"].values()}
    if ("QuarterCarNMPCController", "off_road") in fmus or any(f == "FullCarNMPCController" for f, _ in fmus):
        return 3
    if any(f == "QuarterCarNMPCController" for f, _ in fmus):
        return 2
    return 1 if any(f == "TyreSoil" for f, _ in fmus) else 0


@pytest.fixture(scope="module")
def shortened_runs(coarse_pluts: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """Every scenario at STOP_S, run as one sweep on 2 Dask workers (the cosim sweep machinery;
    halves the wall time of ~60 short runs whose cost is mostly FMU set-up), slow cases first,
    each case given the FMU paths resolved here (no per-case source hash)."""
    from distributed import Client

    out = tmp_path_factory.mktemp("shortened")
    docs = {p: json.loads(p.read_text()) for p in SCENARIOS}
    order = sorted(SCENARIOS, key=lambda p: -_expected_cost(docs[p]))
    cases = [sw.Case(f"case_{i:03d}", _rel(p), p, tuple(_overrides(docs[p], coarse_pluts)), {})
             for i, p in enumerate(order)]
    from mr_cosim.fmus.builder import ensure_built

    starting = sw.start_local_cluster(2)  # workers start (and preload) while the FMUs are resolved
    fmu_paths = {n: str(p) for n, p in ensure_built(sorted(sw.builtin_fmu_names(cases))).items()}
    cluster = starting.result()
    try:
        with Client(cluster) as client:
            outcomes = sw.run_cases_dask(cases, out, client, retries=0, fmu_paths=fmu_paths)
    finally:
        cluster.close()
    return out, {oc.case.label: oc for oc in outcomes}


@pytest.mark.parametrize("path", SCENARIOS, ids=_rel)
def test_scenario_runs_shortened(path: Path, shortened_runs: tuple[Path, dict]) -> None:
    out, outcomes = shortened_runs
    oc = outcomes[_rel(path)]
    assert oc.status == "complete", oc.error
    data = json.loads(path.read_text())
    frame = pd.read_parquet(out / "cases" / oc.case.case_id / "results.parquet")
    interval = data.get("recording", {}).get("interval") or data["step"]
    assert len(frame) == round(STOP_S / interval) + 1
    assert frame["time"].iloc[-1] == pytest.approx(STOP_S)
    assert np.isfinite(frame.drop(columns="time").to_numpy(dtype=float)).all()
    assert oc.payload["simulated_time_s"] == pytest.approx(STOP_S)


def test_study_generator_matches_committed_files() -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_studies", ROOT / "scenarios" / "studies" / "make_studies.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for path, doc in mod.study_files().items():
        assert json.loads(path.read_text()) == json.loads(json.dumps(doc)), f"{path} is stale: run make_studies.py"


@pytest.mark.parametrize("path", SWEEPS, ids=_rel)
def test_sweep_files_expand_to_existing_scenarios(path: Path) -> None:
    cases = sw.expand_cases(sw.load_sweep(path), path)
    assert cases and all(c.scenario.is_file() for c in cases)
    assert len({c.label for c in cases}) == len(cases)
