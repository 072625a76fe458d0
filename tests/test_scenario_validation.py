"""Scenario schema, overrides and the checks made before any FMU runs (``cosim validate``)."""

from __future__ import annotations

import argparse
import copy
import json
from pathlib import Path

import jsonschema
import pytest
from orchestrator_toys.build import build_toys
from orchestrator_toys.scenarios import two_mass, write

from mr_cosim.commands import validate as validate_cmd
from mr_cosim.orchestrator.errors import ScenarioError
from mr_cosim.orchestrator.runner import prepare
from mr_cosim.orchestrator.scenario import apply_overrides, load_scenario, scenario_from_dict, schema_text

ROOT = Path(__file__).resolve().parent.parent
SCHEMA = ROOT / "scenarios" / "scenario.schema.json"


@pytest.fixture(scope="module")
def toys(tmp_path_factory):
    paths = build_toys(tmp_path_factory.getbasetemp() / "orchestrator_toys")
    return next(iter(paths.values())).parent


REGENERATE = (
    "regenerate: python -c 'from mr_cosim.orchestrator.scenario import schema_text; "
    'open("scenarios/scenario.schema.json","w").write(schema_text())\''
)


def _shape(schema: dict) -> dict:
    """What a scenario author sees of a JSON schema: per object (top level and each ``$defs``
    entry) its keys, which are required, whether others are allowed, and each key's
    ``type``/``enum``/``const``/``$ref`` targets and bounds. Wording (titles, descriptions) and the
    way a pydantic version spells the same constraint (e.g. ``anyOf`` order) are left out."""

    def leaves(node) -> set:
        out = set()
        if isinstance(node, dict):
            for key in ("type", "const", "$ref", "minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"):
                if key in node:
                    out.add((key, json.dumps(node[key], sort_keys=True)))
            if "enum" in node:
                out.add(("enum", json.dumps(sorted(map(str, node["enum"])))))
            for key in ("anyOf", "oneOf", "allOf"):
                for sub in node.get(key, []):
                    out |= leaves(sub)
            for key in ("items", "additionalProperties"):
                if isinstance(node.get(key), dict):
                    out |= {(f"{key}.{k}", v) for k, v in leaves(node[key])}
        return out

    def obj(node: dict) -> dict:
        return {
            "keys": {k: sorted(leaves(v)) for k, v in node.get("properties", {}).items()},
            "required": sorted(node.get("required", [])),
            "extra": node.get("additionalProperties", True) is not False,
        }

    return {"": obj(schema), **{name: obj(d) for name, d in schema.get("$defs", {}).items()}}


def test_published_schema_is_up_to_date():
    """The committed schema says what the scenario model accepts today (compared by its content:
    pydantic 2.5-3, which pyproject allows, word and order the same schema differently)."""
    published, generated = json.loads(SCHEMA.read_text()), json.loads(schema_text())
    jsonschema.Draft202012Validator.check_schema(published)
    assert published["$id"] == generated["$id"] and published["$schema"] == generated["$schema"]
    want, got = _shape(generated), _shape(published)
    assert set(got) == set(want), f"object types differ: {sorted(set(got) ^ set(want))}; {REGENERATE}"
    for name in want:
        assert got[name] == want[name], f"{name or 'top level'} differs; {REGENERATE}"


def test_schema_comparison_sees_a_stale_schema():
    """The comparison above fails when a key, a bound or a requirement changes."""
    schema = json.loads(schema_text())
    base = _shape(schema)
    for mutate in (
        lambda d: d["properties"].pop("step"),
        lambda d: d["required"].append("recording"),
        lambda d: d["$defs"]["KpiSpec"]["properties"].update({"new": {"type": "number"}}),
        lambda d: d["properties"]["step"].update({"exclusiveMinimum": 1.0}),
    ):
        stale = copy.deepcopy(schema)
        mutate(stale)
        assert _shape(stale) != base


def test_shipped_scenarios_match_the_schema():
    schema = json.loads(SCHEMA.read_text())
    files = [p for p in (ROOT / "scenarios").rglob("*.json") if p != SCHEMA]
    assert len(files) >= 2
    for path in files:
        data = json.loads(path.read_text())
        jsonschema.validate(data, schema)
        scenario_from_dict(data, path)
    jsonschema.validate(two_mass(), schema)


def test_schema_rejects_what_the_model_rejects():
    schema = json.loads(SCHEMA.read_text())
    bad = two_mass()
    bad["components"]["m1"]["stepp"] = 0.001
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, schema)
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(bad, "s.json")
    assert "s.json: $.components.m1.stepp: unknown key" in str(err.value)


@pytest.mark.parametrize(
    "path, value, expected",
    [
        (("step",), -1.0, "$.step: Input should be greater than 0"),
        (("stop_time",), "soon", "$.stop_time: Input should be a valid number"),
        (("algorithm", "name"), "newton", "$.algorithm: Input tag 'newton'"),
        (("algorithm", "max_iterations"), 0, None),
        (("connections", 0, "from"), "m1x", "$.connections[0].from: expected 'component.variable'"),
        (("components", "m2", "step"), 0.0015, "not an integer multiple of the base step"),
    ],
)
def test_schema_errors_name_file_path_and_expectation(path, value, expected):
    data = two_mass({"name": "iterative"} if path[0] == "algorithm" else None)
    node = data
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(data, "scen.json")
    text = str(err.value)
    assert text.startswith("scen.json: $")
    if expected:
        assert expected in text
    assert err.value.exit_code == 2


def test_stop_before_start_is_rejected():
    with pytest.raises(ScenarioError, match="stop_time"):
        scenario_from_dict({**two_mass(), "start_time": 1.0, "stop_time": 0.5})


def test_overrides():
    data = two_mass()
    out = apply_overrides(data, ["m1.m=2.5", "stop_time=0.1", "algorithm.name=jacobi", "m2.x0=1e-3"])
    assert out["components"]["m1"]["parameters"]["m"] == 2.5
    assert out["components"]["m2"]["parameters"]["x0"] == 1e-3
    assert out["stop_time"] == 0.1 and out["algorithm"]["name"] == "jacobi"
    assert data["components"]["m1"]["parameters"]["m"] == 1.0  # input untouched
    with pytest.raises(ScenarioError, match="expected 'component.parameter=value'"):
        apply_overrides(data, ["m1.m"])


def _expect_issue(toys, name, data, *fragments):
    with pytest.raises(ScenarioError) as err:
        prepare(write(toys, name, data))
    text = str(err.value)
    for f in fragments:
        assert f in text, text
    return err.value


def test_unknown_variables_get_did_you_mean(toys):
    data = two_mass()
    data["connections"][0]["from"] = "m1.xx"
    data["components"]["spring"]["parameters"]["kk"] = 1.0
    data["recording"]["signals"].append("m3.x")
    err = _expect_issue(
        toys,
        "dym",
        data,
        "$.connections[0].from: component 'm1' has no variable 'xx'; did you mean 'x'",
        "$.components.spring.parameters.kk",
        "did you mean 'k'",
        "unknown component 'm3'; did you mean 'm2' or 'm1'",
    )
    assert str(err).startswith(str(toys / "dym.json"))


def test_causality_and_type_mismatches(toys):
    data = two_mass()
    data["connections"].append({"from": "m1.x", "to": "m2.x"})  # output -> output
    data["connections"].append({"from": "spring.x1", "to": "m2.x0"})  # input -> parameter
    _expect_issue(
        toys,
        "caus",
        data,
        "'m2.x' is not an input (output→output connection)",
        "'spring.x1' has causality 'input'; expected an output",
        "'m2.x0' is not an input (causality 'parameter')",
    )


def test_type_mismatch_and_double_drive(toys):
    data = {
        "stop_time": 1.0,
        "step": 0.1,
        "components": {
            "relay": {"fmu": "ToyRelay.fmu"},
            "heater": {"fmu": "ToyHeater.fmu"},
            "m": {"fmu": "ToyMass.fmu"},
        },
        "connections": [
            {"from": "heater.T", "to": "relay.x"},
            {"from": "relay.on", "to": "m.F"},
            {"from": "relay.on", "to": "heater.on"},
            {"from": "m.x", "to": "relay.x"},
        ],
    }
    _expect_issue(
        toys,
        "types",
        data,
        "type mismatch: 'relay.on' is Boolean but 'm.F' is Real",
        "'relay.x' is already driven by connection [0]",
    )


def test_unconnected_input_and_parameter_value_type(toys):
    data = two_mass()
    data["connections"] = data["connections"][:-1]
    data["components"]["m1"]["parameters"]["m"] = "heavy"
    _expect_issue(toys, "uncon", data, "$.components.m1.parameters.m: 'm' is of type Real; got 'heavy'")
    fixed = copy.deepcopy(data)
    fixed["components"]["m1"]["parameters"]["m"] = 1.0
    # the unconnected m2.F keeps the start value ToyMass declares (FMI cross-check rule), said by validate
    notes = prepare(write(toys, "uncon_ok", fixed)).notes
    assert "input 'm2.F' is not connected: it keeps the FMU's start value 0" in notes
    fixed["components"]["m2"]["parameters"]["F"] = 0.0  # a constant input is fine too
    assert prepare(write(toys, "uncon_const", fixed)).notes == []


def test_missing_fmu_and_unknown_builtin(toys):
    data = two_mass()
    data["components"]["m1"]["fmu"] = "missing/ToyMass.fmu"
    data["components"]["m2"]["fmu"] = "NoSuchBuiltin"
    with pytest.raises(ScenarioError) as err:
        prepare(
            write(toys, "missing", data),
            resolver=lambda n: (_ for _ in ()).throw(LookupError(f"unknown built-in FMU '{n}'")),
        )
    text = str(err.value)
    assert "$.components.m1.fmu: FMU file not found" in text and "missing/ToyMass.fmu" in text
    assert "$.components.m2.fmu: unknown built-in FMU 'NoSuchBuiltin'" in text


def test_iterative_group_must_support_state(toys):
    data = two_mass({"name": "iterative", "group": ["m1", "nope"]})
    _expect_issue(toys, "grp", data, "$.algorithm.group[1]: unknown component 'nope'")


def test_validate_command_exit_codes(toys, capsys):
    ok = write(toys, "val_ok", two_mass())
    args = argparse.Namespace(scenario=ok, overrides=[])
    assert validate_cmd.main(args) == 0
    assert "valid" in capsys.readouterr().out
    args = argparse.Namespace(scenario=ok, overrides=["spring.q=1"])
    assert validate_cmd.main(args) == 2
    assert "has no variable 'q'" in capsys.readouterr().err
    bad = toys / "val_bad.json"
    bad.write_text("{ not json")
    assert validate_cmd.main(argparse.Namespace(scenario=bad, overrides=[])) == 2
    assert "invalid JSON at line 1" in capsys.readouterr().err


def test_load_scenario_reports_unreadable_file(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read the scenario file"):
        load_scenario(tmp_path / "nope.json")
