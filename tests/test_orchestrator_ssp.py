"""``cosim export --ssp``: the SSP package runs in libcosim and matches our Jacobi run."""

from __future__ import annotations

import argparse
import zipfile
from xml.etree import ElementTree as ET

import numpy as np
import pytest

# libcosimpy is a declared test dependency: a missing or broken install fails here, never skips
from libcosimpy.CosimExecution import CosimExecution
from orchestrator_toys.build import build_toys
from orchestrator_toys.scenarios import two_mass, write

from mr_cosim.commands import export as export_cmd
from mr_cosim.orchestrator.runner import prepare, run_prepared
from mr_cosim.orchestrator.ssp import NS


@pytest.fixture(scope="module")
def toys(tmp_path_factory):
    paths = build_toys(tmp_path_factory.getbasetemp() / "orchestrator_toys")
    return next(iter(paths.values())).parent


def _scenario() -> dict:
    # non-stiff variant (Jacobi is stable); both masses start displaced together so the coupling
    # force at t0 is zero (libcosim does not propagate initial outputs, its issue #609)
    data = two_mass({"name": "jacobi"}, stop_time=0.2)
    data["components"]["spring"]["parameters"] = {"k": 2000.0, "c": 5.0}
    data["components"]["m2"]["parameters"]["x0"] = 0.01
    data["components"]["ctl"] = {"fmu": "ToyController.fmu", "step": 0.01, "parameters": {"gain": 200.0}}
    data["connections"] += [{"from": "m2.x", "to": "ctl.y"}]
    data["recording"] = {}  # every output
    return data


def test_ssp_package_structure(toys, tmp_path, capsys):
    path = write(toys, "ssp_struct", _scenario())
    out = tmp_path / "two.ssp"
    assert export_cmd.main(argparse.Namespace(scenario=path, overrides=[], ssp=out)) == 0
    with zipfile.ZipFile(out) as z:
        names = set(z.namelist())
        ssd = ET.fromstring(z.read("SystemStructure.ssd"))
    assert {
        "SystemStructure.ssd",
        "resources/ToyMass.fmu",
        "resources/ToySpring.fmu",
        "resources/ToyController.fmu",
    } <= names
    comps = {c.get("name"): c for c in ssd.iter(f"{{{NS['ssd']}}}Component")}
    assert comps["m1"].get("source") == comps["m2"].get("source") == "resources/ToyMass.fmu"
    hint = comps["ctl"].find(f".//{{{NS['osp']}}}StepSizeHint")
    assert float(hint.get("value")) == pytest.approx(0.01)
    algo = ssd.find(f".//{{{NS['osp']}}}FixedStepAlgorithm")
    assert float(algo.get("baseStepSize")) == pytest.approx(0.001)
    assert len(list(ssd.iter(f"{{{NS['ssd']}}}Connection"))) == 7
    k = [p for p in comps["spring"].iter(f"{{{NS['ssv']}}}Parameter") if p.get("name") == "k"][0]
    assert float(k.find(f"{{{NS['ssv']}}}Real").get("value")) == 2000.0


def test_exported_ssp_runs_in_libcosim_and_matches_our_run(toys, tmp_path):
    from libcosimpy.CosimEnums import CosimVariableType  # noqa: F401
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    path = write(toys, "ssp_run", _scenario())
    prep = prepare(path)
    ours, _ = run_prepared(prep, None, progress=False)
    out = tmp_path / "two.ssp"
    assert export_cmd.main(argparse.Namespace(scenario=path, overrides=[], ssp=out)) == 0
    ex = CosimExecution.from_ssp_file(str(out))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    idx = {n: ex.slave_index_from_instance_name(n) for n in ("m1", "m2", "ctl")}
    vr = {n: prep.infos[n].variables[v].valueReference for n, v in (("m1", "x"), ("m2", "x"), ("ctl", "n"))}
    x1, x2, n = [], [], []
    for _ in range(prep.scenario.n_steps()):
        assert ex.step()
        x1.append(obs.last_real_values(idx["m1"], [vr["m1"]])[0])
        x2.append(obs.last_real_values(idx["m2"], [vr["m2"]])[0])
        n.append(obs.last_integer_values(idx["ctl"], [vr["ctl"]])[0])
    f = ours.frame.iloc[1:]
    scale = np.abs(f["m1.x"]).max()
    assert np.max(np.abs(np.array(x1) - f["m1.x"])) < 1e-12 * scale
    assert np.max(np.abs(np.array(x2) - f["m2.x"])) < 1e-12 * scale
    # same decimation (stepped every 10 ms); libcosim publishes a slow simulator's outputs at the
    # end of its 10 ms step, we publish them right after the step is taken (ZOH from the sample)
    ours_n = f["ctl.n"].to_numpy().astype(int)
    assert np.array_equal(np.array(n)[9:], ours_n[:-9])
    assert np.all(np.array(n)[:9] == 0)
