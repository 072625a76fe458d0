"""Every scenario in scenarios/ (recursively) passes ``cosim validate``'s checks and runs at a
shortened stop time; the study generator reproduces the committed study files; sweep files expand.

(That each file matches the published JSON schema is ``test_scenario_validation``'s job; running
cases on Dask is ``test_sweep``'s.)"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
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


def _overrides(data: dict, pluts: dict[str, Path]) -> list[str]:
    overrides = [f"stop_time={STOP_S}"]
    for name, comp in data["components"].items():
        params = comp.get("parameters", {})
        if comp["fmu"] in ("TyreSoil", "TractionController") or (
            comp["fmu"] == "QuarterCarNMPCController" and params.get("prediction") == "off_road"
        ):
            soil = params.get("soil", "dry_sand")
            overrides.append(f"{name}.plut_file={json.dumps(str(pluts[soil]))}")
    if data.get("initialisation", {}).get("settle"):
        overrides.append("initialisation.settle.duration=0.01")
    return overrides


@pytest.fixture(scope="module")
def resolver() -> object:
    """Built-in FMU name -> built FMU (built once per test process, as ``cosim run`` does)."""
    from mr_cosim.fmus.builder import ensure_built

    cases = [sw.Case(f"case_{i:03d}", _rel(p), p, (), {}) for i, p in enumerate(SCENARIOS)]
    paths = {n: str(p) for n, p in ensure_built(sorted(sw.builtin_fmu_names(cases))).items()}
    return sw.fmu_resolver(paths)


@pytest.mark.parametrize("path", SCENARIOS, ids=_rel)
def test_scenario_validates_and_runs_shortened(path: Path, coarse_pluts: dict[str, Path], resolver) -> None:
    """``cosim validate``'s checks (schema, FMUs, wiring, KPI kinds), then STOP_S of simulation:
    every recorded sample on the time grid, finite, the KPIs computable."""
    from mr_cosim.commands.run import kpi_registry
    from mr_cosim.orchestrator.kpi import compute_kpis
    from mr_cosim.orchestrator.master import simulate
    from mr_cosim.orchestrator.runner import prepare

    data = json.loads(path.read_text())
    registry = kpi_registry()
    prep = prepare(path, _overrides(data, coarse_pluts), resolver, registry)
    result = simulate(prep.scenario, prep.infos, progress=False)
    assert result.complete, result.error
    frame = result.frame
    interval = data.get("recording", {}).get("interval") or data["step"]
    n = round(STOP_S / interval) + 1
    assert len(frame) == n
    np.testing.assert_allclose(frame["time"].to_numpy(), np.arange(n) * interval, rtol=0, atol=1e-9 * STOP_S)
    assert np.isfinite(frame.drop(columns="time").to_numpy(dtype=float)).all()
    assert result.simulated_time_s == pytest.approx(STOP_S)
    if prep.scenario.kpis:
        kpis = compute_kpis(frame, prep.scenario, registry)
        assert set(kpis) == {k.name for k in prep.scenario.kpis}
        for spec in prep.scenario.kpis:  # only a settling time can need more than STOP_S of run
            value = kpis[spec.name]
            assert (isinstance(value, float) and np.isfinite(value)) or spec.kind == "settling_time", (spec.name, value)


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
