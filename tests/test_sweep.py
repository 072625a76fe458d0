"""cosim sweep: sweep-file validation, case expansion, Dask execution with retries and a killed worker,
identical per-case results to serial runs."""

from __future__ import annotations

import json
import math
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mr_cosim import sweeps as sw
from mr_cosim.cli import main as cli_main

REPO = Path(__file__).resolve().parents[1]
QC_SCENARIO = REPO / "scenarios" / "quarter_car_bump.json"

TOY_SOURCE = textwrap.dedent('''
    """Toy FMU for sweep tests: y' = rate; mode 1 kills its process, 2 raises, 3 fails once (marker file)."""
    import os

    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String


    class ToyCase(Fmi2Slave):
        author = "mr-cosim tests"
        description = "integrator whose step can kill the process, raise, or fail the first time"

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.rate = 1.0
            self.mode = 0
            self.marker = ""
            self.y = 0.0
            self.register_variable(Real("rate", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
            self.register_variable(Integer("mode", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
            self.register_variable(String("marker", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
            self.register_variable(Real("y", causality=Fmi2Causality.output))

        def do_step(self, current_time, step_size):
            if current_time > 0.02:
                if self.mode == 1:
                    os._exit(17)
                if self.mode == 2:
                    raise RuntimeError("toy model blew up")
                if self.mode == 3 and not os.path.exists(self.marker):
                    open(self.marker, "w").close()
                    raise RuntimeError("first attempt fails")
            self.y += self.rate * step_size
            return True
''')

STOP_S = 0.05


@pytest.fixture(scope="module")
def toy_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from pythonfmu import FmuBuilder

    d = tmp_path_factory.mktemp("sweep_toy")
    (d / "ToyCase.py").write_text(TOY_SOURCE)
    FmuBuilder.build_FMU(d / "ToyCase.py", dest=d)
    scenario = {
        "name": "toy",
        "stop_time": STOP_S,
        "step": 0.001,
        "components": {"toy": {"fmu": "ToyCase.fmu", "parameters": {"rate": 1.0}}},
        "algorithm": {"name": "jacobi"},
        "kpis": [{"name": "y_final", "kind": "final", "signal": "toy.y"}],
    }
    (d / "toy.json").write_text(json.dumps(scenario))
    return d


def write_sweep(path: Path, doc: dict) -> Path:
    path.write_text(json.dumps(doc))
    return path


def test_bad_sweep_file_names_file_and_json_path(tmp_path: Path) -> None:
    f = write_sweep(tmp_path / "bad.json", {"scenario": "x.json", "grid": {"a.b": {"start": 0, "stop": 1}}})
    with pytest.raises(sw.SweepError) as info:
        sw.load_sweep(f)
    text = str(info.value)
    assert str(f) in text and "$.grid.a.b" in text and "exactly one of 'num' or 'step'" in text
    f = write_sweep(tmp_path / "bad2.json", {"scenario": "x.json", "grid": {"a.b": [1]}, "retry": 2})
    with pytest.raises(sw.SweepError, match=r"\$\.retry: unknown key"):
        sw.load_sweep(f)
    f = write_sweep(tmp_path / "bad3.json", {"grid": {"a.b": [1]}})
    with pytest.raises(sw.SweepError, match="base 'scenario'"):
        sw.load_sweep(f)
    f = write_sweep(tmp_path / "bad4.json", {"scenario": "x.json", "grid": {"a.b": {"start": 0, "stop": 1, "num": 0}}})
    with pytest.raises(sw.SweepError) as info:  # only the range branch of list | range is reported
        sw.load_sweep(f)
    assert [i.json_path for i in info.value.issues] == ["$.grid.a.b.num"]
    f = write_sweep(
        tmp_path / "bad5.json",
        {
            "scenario": "x.json",
            "grid": {"a.b": [1]},
            "findings": [
                {"claim": "c", "kpi": "kpi1", "better": "higher", "mode": "gain", "cases": ["A"], "than": ["B", "B0"]}
            ],
        },
    )
    with pytest.raises(sw.SweepError, match=r"\$\.findings\[0\].*mode 'gain' needs cases = \[case, its baseline\]"):
        sw.load_sweep(f)
    assert cli_main(["sweep", str(tmp_path / "missing.json")]) == 2
    f = write_sweep(tmp_path / "nofile.json", {"scenario": "nope.json", "grid": {"a.b": [1]}})
    with pytest.raises(sw.ScenarioError, match=r"case_000 \(a.b=1\) \$: cannot read the scenario file"):
        sw.prepare_resources(sw.expand_cases(sw.load_sweep(f), f))


def test_expansion_crosses_cases_with_grid_and_scales_ranges(tmp_path: Path) -> None:
    f = write_sweep(
        tmp_path / "s.json",
        {
            "scenario": "base.json",
            "set": {"stop_time": 1.0},
            "grid": {"tyre.slope": {"start": -10, "stop": 10, "step": 5, "scale": math.pi / 180}},
            "cases": [
                {"label": "sand", "set": {"tyre.soil": "dry_sand"}},
                {"label": "loam", "scenario": "other.json", "set": {"tyre.soil": "upland_sandy_loam"}},
            ],
        },
    )
    cases = sw.expand_cases(sw.load_sweep(f), f)
    assert len(cases) == 10 and [c.case_id for c in cases][:2] == ["case_000", "case_001"]
    slopes = [c.varied["tyre.slope"] for c in cases[:5]]
    np.testing.assert_allclose(np.degrees(slopes), [-10, -5, 0, 5, 10], atol=1e-12)
    assert cases[0].scenario == (tmp_path / "base.json").resolve()
    assert cases[5].scenario == (tmp_path / "other.json").resolve()
    assert cases[7].varied["tyre.soil"] == "upland_sandy_loam" and cases[7].label.startswith("loam, tyre.slope=0")
    assert "stop_time=1.0" in cases[0].overrides and 'tyre.soil="dry_sand"' in cases[0].overrides


@pytest.mark.timeout(900)  # 7 cases, two worker restarts: 50-220 s under load averages of 15-30
def test_dask_sweep_retries_records_a_killed_worker_and_matches_serial(toy_dir: Path, tmp_path: Path) -> None:
    """2 workers: quarter-car cases identical to serial runs; toy cases y(T) = rate·T; a case that
    kills its worker process is recorded as failed (after one retry), the others all complete; a
    case that fails once succeeds on the retry; a case that always raises fails with its message."""
    qc_set = {"stop_time": 0.15, "road.start": 0.05}
    toy = str(toy_dir / "toy.json")
    f = write_sweep(
        tmp_path / "mixed.json",
        {
            "name": "mixed",
            "cases": [
                {"label": "qc soft", "scenario": str(QC_SCENARIO), "set": {**qc_set, "damper.I_cmd": 0.0}},
                {"label": "qc hard", "scenario": str(QC_SCENARIO), "set": {**qc_set, "damper.I_cmd": 1.0}},
                {"label": "toy 2", "scenario": toy, "set": {"toy.rate": 2.0}},
                {"label": "toy crash", "scenario": toy, "set": {"toy.mode": 1}},
                {"label": "toy flaky", "scenario": toy, "set": {"toy.mode": 3, "toy.marker": str(tmp_path / "marker")}},
                {"label": "toy raises", "scenario": toy, "set": {"toy.mode": 2}},
                {"label": "toy 3", "scenario": toy, "set": {"toy.rate": 3.0}},
            ],
        },
    )
    out = tmp_path / "out"
    code = cli_main(["sweep", str(f), "--out", str(out), "--workers", "2", "--no-progress"])
    assert code == 1  # some cases failed
    table = pd.read_parquet(out / "results.parquet")
    assert len(pd.read_csv(out / "results.csv")) == len(table) == 7
    st = dict(zip(table["label"], table["status"]))
    assert st == {
        "qc soft": "complete",
        "qc hard": "complete",
        "toy 2": "complete",
        "toy crash": "failed",
        "toy flaky": "complete",
        "toy raises": "failed",
        "toy 3": "complete",
    }
    row = table.set_index("label")
    assert "worker process died" in row.loc["toy crash", "error"] and row.loc["toy crash", "attempts"] == 2
    assert "stopped early" in row.loc["toy raises", "error"] and row.loc["toy raises", "attempts"] == 2
    assert row.loc["toy flaky", "attempts"] == 2 and row.loc["toy flaky", "error"] == ""
    for label, rate in (("toy 2", 2.0), ("toy 3", 3.0), ("toy flaky", 1.0)):
        assert row.loc[label, "y_final"] == pytest.approx(rate * STOP_S, rel=1e-12)
    assert math.isnan(row.loc["toy crash", "y_final"])
    assert set(row["toy.rate"].dropna()) == {2.0, 3.0}
    timing = json.loads((out / "timing.json").read_text())
    phases = [timing[k] for k in ("prepare_s", "wait_for_workers_s", "cases_s")]
    assert min(phases) >= 0.0 and sum(phases) <= timing["total_s"] and timing["mode"] == "local 2 workers"
    # both worker processes were used
    assert row.loc[row["status"] == "complete", "worker"].nunique() >= 2
    # hard damper dissipates more: energy > 0 only with current (Eq. 8.2: 12 V * ~1 A * time)
    assert row.loc["qc soft", "energy"] == 0.0 and row.loc["qc hard", "energy"] > 0.0
    # identical per-case results in series (same functions, this process)
    manifest = json.loads((out / "sweep.json").read_text())
    for c in manifest["cases"][1:2]:
        serial_dir = tmp_path / "serial" / c["case_id"]
        sw.run_case(c["scenario"], c["overrides"], str(serial_dir))
        a = pd.read_parquet(out / "cases" / c["case_id"] / "results.parquet")
        b = pd.read_parquet(serial_dir / "results.parquet")
        pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_fmu_resolver_uses_the_clients_paths_and_falls_back_to_the_builder(tmp_path: Path) -> None:
    """A path from prepare_resources is used as given when it exists here; a missing one (remote
    worker) or an unmapped name goes to cosim run's resolver; an unknown name is an error naming it."""
    given = tmp_path / "RoadSource.fmu"
    given.write_bytes(b"stand-in")
    assert sw.fmu_resolver({"RoadSource": str(given)})("RoadSource") == given
    built = sw.fmu_resolver({"RoadSource": str(tmp_path / "gone.fmu")})("RoadSource")
    assert built != given and built.suffix == ".fmu" and built.is_file()
    assert sw.fmu_resolver(None)("RoadSource") == built
    with pytest.raises(LookupError, match="NoSuchFmu"):
        sw.fmu_resolver({})("NoSuchFmu")


def test_local_cluster_starts_in_the_background_with_case_modules_preloaded() -> None:
    """start_local_cluster returns at once; its workers have imported the master, cosim run's
    resolver and the FMU slave modules before any case arrives (dask_setup preload)."""
    import sys

    from distributed import Client

    starting = sw.start_local_cluster(1)
    try:
        with Client(sw.cluster_from(starting, timeout_s=90)) as client:
            sw.wait_for_workers(client, 1, timeout_s=90)
            loaded = client.run(
                lambda: [
                    m
                    for m in (
                        "mr_cosim.orchestrator.runner",
                        "mr_cosim.commands.run",
                        "mr_cosim.fmus.mr_damper_fmu",
                        "mr_cosim.fmus.nmpc_quarter_car_fmu",
                    )
                    if m in sys.modules
                ]
            )
    finally:
        sw.discard_cluster(starting)
    assert list(loaded.values()) == [
        [
            "mr_cosim.orchestrator.runner",
            "mr_cosim.commands.run",
            "mr_cosim.fmus.mr_damper_fmu",
            "mr_cosim.fmus.nmpc_quarter_car_fmu",
        ]
    ]


def _in_process_cluster(n_workers: int):
    from distributed import LocalCluster

    return LocalCluster(n_workers=n_workers, processes=False, threads_per_worker=1, dashboard_address=None)


@pytest.mark.timeout(60)
def test_a_sweep_whose_workers_all_died_says_so_instead_of_waiting(tmp_path: Path, monkeypatch) -> None:
    """The only worker goes away after the first case and nothing restarts one: the sweep used to
    block in ``wait_for_workers`` forever; now the cases not run fail, naming what was awaited."""
    from distributed import Client

    monkeypatch.setattr(sw, "run_case", lambda *args, **kwargs: {"simulated_time_s": 0.0})
    cases = [sw.Case(f"case_{i:03d}", f"c{i}", tmp_path / "s.json", (), {}) for i in range(3)]
    reported = []
    with _in_process_cluster(1) as cluster, Client(cluster) as client:
        sw.wait_for_workers(client, 1, timeout_s=30)

        def progress(oc: sw.Outcome) -> None:
            reported.append(oc.case.case_id)
            if len(reported) == 1:  # the worker dies after its first case
                cluster.scale(0)
                deadline = time.monotonic() + 30
                while client.nthreads() and time.monotonic() < deadline:
                    time.sleep(0.05)
                assert not client.nthreads()

        t0 = time.monotonic()
        outcomes = sw.run_cases_dask(
            cases, tmp_path, client, retries=0, progress=progress, worker_timeout_s=2.0, poll_s=0.1
        )
        waited = time.monotonic() - t0
    assert [oc.status for oc in outcomes] == ["complete", "failed", "failed"]
    assert reported == ["case_000", "case_001", "case_002"]  # every case reported once
    for oc in outcomes[1:]:
        assert oc.error.startswith("not run: no Dask worker alive at ") and "for 2 s" in oc.error, oc.error
        assert "all workers died" in oc.error
    assert 2.0 <= waited < 30.0


@pytest.mark.timeout(60)
def test_waiting_for_workers_that_never_come_is_a_clear_error() -> None:
    from distributed import Client

    with _in_process_cluster(0) as cluster, Client(cluster) as client:
        with pytest.raises(sw.NoWorkers, match=r"waited 1 s for 2 Dask worker\(s\) at .*; 0 came up"):
            sw.wait_for_workers(client, 2, timeout_s=1.0)
        (oc,) = sw.run_cases_dask(
            [sw.Case("case_000", "c", Path("s.json"), (), {})], Path("."), client, worker_timeout_s=1.0, poll_s=0.1
        )
    assert oc.status == "failed" and oc.attempts == 0 and "no Dask worker alive" in oc.error
