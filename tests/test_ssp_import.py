"""``cosim run system.ssp`` / ``cosim validate system.ssp``: SSP 1.0 packages as scenarios.

Proved on our own export (round trip: the imported package reproduces the JSON scenario's
Jacobi run bit for bit) and on a package we did not export: a SystemStructure.ssd written by
hand after the SSP 1.0 standard's examples (inline and .ssv parameter sets, a .ssm parameter
mapping with a linear transformation, OSP step annotations), run by us and by libcosim.
"""

from __future__ import annotations

import argparse
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from orchestrator_toys.build import build_edge_toys
from orchestrator_toys.scenarios import write

from mr_cosim.commands import export as export_cmd
from mr_cosim.commands import run as run_cmd
from mr_cosim.commands import validate as validate_cmd
from mr_cosim.orchestrator.errors import ScenarioError
from mr_cosim.orchestrator.ssp_import import scenario_dict_from_ssp


def _no_builtin(name):
    raise LookupError(name)


@pytest.fixture(scope="module")
def toys(tmp_path_factory):
    return build_edge_toys(tmp_path_factory.getbasetemp() / "orchestrator_toys")["ToyMass2"].parent


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("COSIM_SSP_CACHE", str(tmp_path / "ssp_cache"))


def _run(path, out, overrides=()) -> int:
    args = argparse.Namespace(scenario=Path(path), overrides=list(overrides), out=out, no_plots=True, no_progress=True)
    return run_cmd.main(args, resolver=_no_builtin)


def _two_body(step: float = 0.001, stop: float = 0.5) -> dict:
    """Body on a spring-damper on a wheel on a tyre spring (stable with Jacobi at 1 ms)."""
    return {
        "stop_time": stop,
        "step": step,
        "algorithm": {"name": "jacobi"},
        "components": {
            "body": {"fmu": "ToyMass2.fmu", "parameters": {"m": 400.0, "x0": 0.05, "F2": 0.0}},
            "wheel": {"fmu": "ToyMass2.fmu", "parameters": {"m": 40.0}},
            "susp": {"fmu": "ToySpring.fmu", "parameters": {"k": 15e3, "c": 1000.0}},
            "tyre": {"fmu": "ToySpring.fmu", "parameters": {"k": 150e3, "x1": 0.0, "v1": 0.0}},
        },
        "connections": [
            {"from": "wheel.x", "to": "susp.x1"},
            {"from": "wheel.v", "to": "susp.v1"},
            {"from": "body.x", "to": "susp.x2"},
            {"from": "body.v", "to": "susp.v2"},
            {"from": "susp.F2", "to": "body.F1"},
            {"from": "susp.F1", "to": "wheel.F1"},
            {"from": "wheel.x", "to": "tyre.x2"},
            {"from": "wheel.v", "to": "tyre.v2"},
            {"from": "tyre.F2", "to": "wheel.F2"},
        ],
        "recording": {"signals": ["body.x", "wheel.x", "susp.F1"], "refresh_outputs": False},
    }


def test_round_trip_of_our_export_reproduces_the_json_run(toys, tmp_path, capsys):
    path = write(toys, "ssp_round", _two_body())
    ssp = tmp_path / "two_body.ssp"
    assert export_cmd.main(argparse.Namespace(scenario=path, overrides=[], ssp=ssp), resolver=_no_builtin) == 0
    assert _run(path, tmp_path / "json") == 0
    # the export carries no recording section: ask for the same signals
    overrides = ['recording={"signals": ["body.x", "wheel.x", "susp.F1"], "refresh_outputs": false}']
    assert _run(ssp, tmp_path / "ssp", overrides) == 0
    a = pd.read_parquet(tmp_path / "json" / "results.parquet")
    b = pd.read_parquet(tmp_path / "ssp" / "results.parquet")
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    args = argparse.Namespace(scenario=ssp, overrides=[], no_init=False)
    assert validate_cmd.main(args, resolver=_no_builtin) == 0
    assert "valid (4 components, 9 connections, algorithm jacobi" in capsys.readouterr().out


SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="QuarterTruck"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
    xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">
  <ssd:System name="QuarterTruck" description="hand-written after the SSP 1.0 examples">
    <ssd:Elements>
      <ssd:Component name="chassis" source="resources/ToyMass2.fmu" type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
          <ssd:Connector name="F1" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="x" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="v" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="chassis">
                <ssv:Parameters>
                  <ssv:Parameter name="m"><ssv:Real value="400"/></ssv:Parameter>
                  <ssv:Parameter name="F2"><ssv:Real value="-3924"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="wheel" source="resources/ToyMass2.fmu">
        <ssd:Connectors>
          <ssd:Connector name="F1" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="F2" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="x" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="v" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="resources/wheel.ssv"/>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="suspension" source="resources/ToySpring.fmu">
        <ssd:Connectors>
          <ssd:Connector name="x1" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="v1" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="x2" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="v2" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="F1" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="F2" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="resources/suspension.ssv">
            <ssd:ParameterMapping source="resources/suspension.ssm"/>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
        <ssd:Annotations>
          <ssc:Annotation type="com.opensimulationplatform"><osp:StepSizeHint value="0.001"/></ssc:Annotation>
        </ssd:Annotations>
      </ssd:Component>
      <ssd:Component name="ground" source="resources/ToySpring.fmu">
        <ssd:Connectors>
          <ssd:Connector name="x2" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="v2" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="F2" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="wheel" startConnector="x" endElement="suspension" endConnector="x1"/>
      <ssd:Connection startElement="wheel" startConnector="v" endElement="suspension" endConnector="v1"/>
      <ssd:Connection startElement="chassis" startConnector="x" endElement="suspension" endConnector="x2"/>
      <ssd:Connection startElement="chassis" startConnector="v" endElement="suspension" endConnector="v2"/>
      <ssd:Connection startElement="suspension" startConnector="F2" endElement="chassis" endConnector="F1"/>
      <ssd:Connection startElement="suspension" startConnector="F1" endElement="wheel" endConnector="F1"/>
      <ssd:Connection startElement="wheel" startConnector="x" endElement="ground" endConnector="x2"/>
      <ssd:Connection startElement="wheel" startConnector="v" endElement="ground" endConnector="v2"/>
      <ssd:Connection startElement="ground" startConnector="F2" endElement="wheel" endConnector="F2"/>
    </ssd:Connections>
    <ssd:ParameterBindings>
      <ssd:ParameterBinding>
        <ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="system">
            <ssv:Parameters>
              <ssv:Parameter name="ground.k"><ssv:Real value="150000"/></ssv:Parameter>
            </ssv:Parameters>
          </ssv:ParameterSet>
        </ssd:ParameterValues>
      </ssd:ParameterBinding>
    </ssd:ParameterBindings>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="0.5">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="0.001"/></osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"""

WHEEL_SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="wheel">
  <ssv:Parameters><ssv:Parameter name="m"><ssv:Real value="40"/></ssv:Parameter></ssv:Parameters>
</ssv:ParameterSet>
"""

# stiffness given in kN/m and renamed by the mapping (SSP 1.0 ParameterMapping, LinearTransformation)
SUSPENSION_SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="susp">
  <ssv:Parameters>
    <ssv:Parameter name="stiffness_kN_per_m"><ssv:Real value="15"/></ssv:Parameter>
    <ssv:Parameter name="c"><ssv:Real value="1000"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""

SUSPENSION_SSM = """<?xml version="1.0" encoding="UTF-8"?>
<ssm:ParameterMapping xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0">
  <ssm:MappingEntry source="stiffness_kN_per_m" target="k">
    <ssc:LinearTransformation factor="1000" offset="0"/>
  </ssm:MappingEntry>
</ssm:ParameterMapping>
"""


def _hand_written(toys: Path, path: Path, ssd: str = SSD) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", ssd)
        z.writestr("resources/wheel.ssv", WHEEL_SSV)
        z.writestr("resources/suspension.ssv", SUSPENSION_SSV)
        z.writestr("resources/suspension.ssm", SUSPENSION_SSM)
        z.write(toys / "ToyMass2.fmu", "resources/ToyMass2.fmu")
        z.write(toys / "ToySpring.fmu", "resources/ToySpring.fmu")
    return path


def test_hand_written_package_is_read_as_the_standard_says(toys, tmp_path):
    data = scenario_dict_from_ssp(_hand_written(toys, tmp_path / "qt.ssp"))
    c = data["components"]
    assert c["chassis"]["parameters"] == {"m": 400.0, "F2": -3924.0}  # its weight, on an unconnected input
    assert c["wheel"]["parameters"] == {"m": 40.0}
    assert c["suspension"]["parameters"] == {"k": 15000.0, "c": 1000.0}  # mapped and scaled
    assert c["suspension"]["step"] == 0.001 and c["ground"]["parameters"]["k"] == 150000.0
    assert c["ground"]["parameters"]["x1"] == 0.0  # unconnected inputs keep their start values
    assert (data["step"], data["stop_time"], data["algorithm"]) == (0.001, 0.5, {"name": "jacobi"})
    assert len(data["connections"]) == 9


_MAPPED = """<ssd:ParameterBinding source="resources/suspension.ssv">
            <ssd:ParameterMapping source="resources/suspension.ssm"/>
          </ssd:ParameterBinding>"""
_INLINE = """<ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="s"><ssv:Parameters>
            <ssv:Parameter name="k"><ssv:Real value="15000"/></ssv:Parameter>
            <ssv:Parameter name="c"><ssv:Real value="1000"/></ssv:Parameter>
          </ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>"""
_GROUND = """<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="g"><ssv:Parameters>
            <ssv:Parameter name="k"><ssv:Real value="150000"/></ssv:Parameter>
          </ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
      </ssd:Component>"""


def libcosim_subset(ssd: str) -> str:
    """The same system with only the bindings libcosim 0.0.6 applies: it ignores parameter mappings
    (.ssm: "No such variable: suspension:stiffness_kN_per_m") and system-level bindings."""
    assert _MAPPED in ssd
    ssd = ssd.replace(_MAPPED, _INLINE)
    head, tail = ssd.split('<ssd:Component name="ground"', 1)
    comp, rest = tail.split("</ssd:Component>", 1)
    ssd = (
        head
        + '<ssd:Component name="ground"'
        + comp.replace("</ssd:Connectors>", "</ssd:Connectors>" + _GROUND, 1).rstrip()
        + rest
    )
    return ssd.replace('<ssv:Parameter name="ground.k"><ssv:Real value="150000"/></ssv:Parameter>', "")


def test_libcosim_subset_is_the_same_system(toys, tmp_path):
    a = scenario_dict_from_ssp(_hand_written(toys, tmp_path / "full.ssp"))
    b = scenario_dict_from_ssp(_hand_written(toys, tmp_path / "subset.ssp", libcosim_subset(SSD)))
    for d in (a, b):
        for comp in d["components"].values():
            comp.pop("fmu")
    assert a == b


def test_hand_written_package_matches_libcosim(toys, tmp_path):
    libcosim = pytest.importorskip("libcosimpy.CosimExecution")
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    from mr_cosim.orchestrator.model_info import load_fmu_info

    log_output_level(CosimLogLevel.ERROR)
    ssp = _hand_written(toys, tmp_path / "qt.ssp")
    out = tmp_path / "ours"
    assert _run(ssp, out, ["recording.refresh_outputs=false"]) == 0
    ours = pd.read_parquet(out / "results.parquet")
    # libcosim runs the equivalent package (same FMUs, values, wiring, steps; see libcosim_subset)
    ex = libcosim.CosimExecution.from_ssp_file(str(_hand_written(toys, tmp_path / "lc.ssp", libcosim_subset(SSD))))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    vr = load_fmu_info(toys / "ToyMass2.fmu").variables["x"].valueReference
    idx = {n: ex.slave_index_from_instance_name(n) for n in ("chassis", "wheel")}
    x = {n: [] for n in idx}
    for _ in range(500):
        assert ex.step()
        for n in idx:
            x[n].append(obs.last_real_values(idx[n], [vr])[0])
    for n in idx:
        ref = np.array(x[n])
        got = ours[f"{n}.x"].to_numpy()[1:]
        scale = np.abs(ours["chassis.x"]).max()
        # the same FMUs and Jacobi steps from rest (no coupling force at t0, so libcosim's late
        # propagation of initial outputs, its issue #609, does not enter): equal to rounding
        assert np.max(np.abs(got - ref)) <= 1e-12 * scale, n
    # it settles towards the static deflection under its weight: 3924 N / (15 kN/m in series with 150 kN/m)
    static = -3924.0 * (1 / 15e3 + 1 / 150e3)
    assert ours["chassis.x"].min() < 0.5 * static < 0.0


def test_unsupported_or_broken_packages_name_the_element(toys, tmp_path):
    bad = SSD.replace(
        '<ssd:Component name="ground" source="resources/ToySpring.fmu">',
        '<ssd:Component name="ground" source="resources/Missing.fmu">',
    )
    with pytest.raises(ScenarioError) as err:
        scenario_dict_from_ssp(_hand_written(toys, tmp_path / "bad.ssp", bad))
    assert "ssd:Component[ground]: source 'resources/Missing.fmu' is not in the package" in str(err.value)
    nested = SSD.replace("<ssd:Elements>", '<ssd:Elements><ssd:System name="inner"/>', 1)
    with pytest.raises(ScenarioError, match="nested systems are not supported"):
        scenario_dict_from_ssp(_hand_written(toys, tmp_path / "nested.ssp", nested))
    (tmp_path / "not.ssp").write_text("plain text")
    with pytest.raises(ScenarioError, match="cannot open the SSP package"):
        scenario_dict_from_ssp(tmp_path / "not.ssp")
