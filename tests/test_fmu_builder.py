"""The FMU builder: content-hash rebuilds, unique vendored module names, the ``cosim build``
command, the modelDescription fix-up and the exact state codec."""

from __future__ import annotations

import math
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmu_support.harness import FMI_OK, Instance

from mr_cosim.cli import main as cosim_main
from mr_cosim.fmus import builder
from mr_cosim.fmus.model_description import fix_model_description
from mr_cosim.fmus.registry import spec
from mr_cosim.fmus.state_codec import state_from_bytes, state_to_bytes
from mr_cosim.fmus.variables import FmuVariable, input_, output


def _slave_module(path: Path) -> str:
    with zipfile.ZipFile(path) as z:
        return z.read("resources/slavemodule.txt").decode().strip()


def test_rebuilds_only_when_content_changes(tmp_path, monkeypatch):
    first = builder.build_fmu("SprungBody", tmp_path)
    assert first.rebuilt and first.path.is_file()
    mtime = first.path.stat().st_mtime_ns
    again = builder.build_fmu("SprungBody", tmp_path)
    assert not again.rebuilt and again.content_hash == first.content_hash
    assert again.path.stat().st_mtime_ns == mtime  # untouched

    changed = tmp_path / "shim_changed.c"
    changed.write_text(builder.SHIM_SOURCE.read_text() + "\n/* changed */\n")
    monkeypatch.setattr(builder, "SHIM_SOURCE", changed)
    third = builder.build_fmu("SprungBody", tmp_path)
    assert third.rebuilt and third.content_hash != first.content_hash
    assert _slave_module(third.path) != f"{'mrcosim_sprungbody_' + first.content_hash[:10]}_slave"


def test_hash_covers_shipped_data_files(tmp_path, monkeypatch):
    data = tmp_path / "data"
    shutil.copytree(builder.DATA_DIR, data)
    monkeypatch.setattr(builder, "DATA_DIR", data)
    fmu = spec("MRDamper")
    before = builder.content_hash(fmu)
    files = sorted(data.glob("damper_*.json"))
    assert files, "the damper data file is shipped in mr_cosim/data"
    files[0].write_text(files[0].read_text() + " ")
    assert builder.content_hash(fmu) != before
    assert builder.content_hash(spec("SprungBody")) == builder.content_hash(spec("SprungBody"))


def test_two_builds_of_one_fmu_load_side_by_side(tmp_path, monkeypatch):
    """Different builds get different vendored package names, so both run in one process."""
    old = builder.build_fmu("SprungBody", tmp_path / "old").path
    changed = tmp_path / "shim_changed.c"
    changed.write_text(builder.SHIM_SOURCE.read_text() + "\n/* another build */\n")
    monkeypatch.setattr(builder, "SHIM_SOURCE", changed)
    new = builder.build_fmu("SprungBody", tmp_path / "new").path
    assert _slave_module(old) != _slave_module(new)
    a, b = Instance(old, "old"), Instance(new, "new")
    try:
        for inst in (a, b):
            assert inst.initialise({"Z_s0": 0.01}) == FMI_OK
            assert inst.step(1e-3) == FMI_OK
        assert np.array_equal(a.get(["Z_s", "Zdot_s"]), b.get(["Z_s", "Zdot_s"]))
    finally:
        a.free()
        b.free()


def test_vendoring_rewrites_imports_and_rejects_bare_package_imports():
    src = (
        "from mr_cosim.components.vehicle.quarter_car import X\n    from mr_cosim.fmus import y\n"
        "from mr_cosim import datafiles\nfrom pythonfmu import Fmi2Slave\nimport numpy as np\n"
    )
    out = builder._rewrite_imports(src, "vend")
    assert "from vend.components.vehicle.quarter_car import X" in out and "    from vend.fmus import y" in out
    assert "from vend import datafiles" in out and "from vend.pythonfmu import Fmi2Slave" in out
    assert "import numpy as np" in out
    with pytest.raises(ValueError, match="from mr_cosim"):
        builder._rewrite_imports("import mr_cosim.components.vehicle.quarter_car\n", "vend")


def test_requirements_use_project_version_ranges():
    _, third = builder.project_closure("mr_cosim.fmus.sprung_body_fmu")
    assert "numpy" in third and "scipy" in third
    reqs = builder.requirements_for(third)
    assert any(r.startswith("numpy") and ">=1.26" in r for r in reqs)  # pyproject range


def test_cosim_build_command(tmp_path, capsys):
    assert cosim_main(["build", "--list"]) == 0
    listed = capsys.readouterr().out.split()
    assert {"MRDamper", "SprungBody", "Wheel", "FullCarBody", "RoadSource"} <= set(listed)
    assert cosim_main(["build", "Wheel", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "Wheel.fmu").is_file() and "Wheel" in capsys.readouterr().out
    assert cosim_main(["build", "NoSuchFmu", "--out", str(tmp_path)]) == 2
    assert "unknown FMU" in capsys.readouterr().err


def test_ensure_built_returns_paths_and_honours_the_env_folder(tmp_path, monkeypatch):
    monkeypatch.setenv(builder.BUILD_DIR_ENV, str(tmp_path / "env"))
    paths = builder.ensure_built(["Wheel"])
    assert paths == {"Wheel": (tmp_path / "env" / "Wheel.fmu").resolve()}


def test_model_description_fixup_adds_units_and_structure():
    variables = (
        input_("u", 0.0, "N", "force"),
        output("y", "m", "position"),
        output("v", "m/s", "rate", depends_on=("u",)),
    )
    xml = b"""<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0" modelName="T" guid="g">
<CoSimulation modelIdentifier="T"/><ModelVariables>
<ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
<ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
<ScalarVariable name="v" valueReference="2" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
</ModelVariables><ModelStructure><Outputs><Unknown index="2"/><Unknown index="3"/></Outputs></ModelStructure>
</fmiModelDescription>"""
    fixed = fix_model_description(xml, variables).decode()
    assert '<Unit name="m/s">' in fixed and 'unit="N"' in fixed
    assert '<Unknown index="3" dependencies="1" dependenciesKind="dependent"/>' in fixed
    assert "<InitialUnknowns>" in fixed
    assert fixed.index("<UnitDefinitions>") < fixed.index("<ModelVariables>")
    with pytest.raises(ValueError, match="undeclared"):
        fix_model_description(xml, (variables[0], variables[1], output("v", "m/s", "rate", depends_on=("w",))))


def test_variable_declarations_are_validated():
    with pytest.raises(ValueError, match="unit"):
        FmuVariable("x", "output", "position", unit="furlong")
    with pytest.raises(ValueError, match="description"):
        FmuVariable("x", "output", "", unit="m")
    with pytest.raises(ValueError, match="start"):
        FmuVariable("x", "input", "force", unit="N")


def test_state_codec_is_bit_exact_and_safe():
    state = {
        "x": np.array([0.1, 1 / 3, -2.5e-308, math.pi]),
        "n": 3,
        "flag": True,
        "none": None,
        "t": (1.0000000000000002, "a"),
        "nan": math.nan,
        "inf": -math.inf,
        "nested": [{"k": np.float64(0.7)}],
    }
    back = state_from_bytes(state_to_bytes(state))
    assert back["x"].dtype == np.float64 and np.array_equal(back["x"].view(np.uint64), state["x"].view(np.uint64))
    assert back["t"] == state["t"] and isinstance(back["t"], tuple)
    assert math.isnan(back["nan"]) and back["inf"] == -math.inf and back["nested"][0]["k"] == 0.7
    with pytest.raises(TypeError, match="unserialisable"):
        state_to_bytes({"f": object()})


def test_without_a_c_compiler_errors_surface_as_discard(tmp_path, monkeypatch):
    """Fallback when no C compiler exists: pythonfmu's binary as is; an error is then reported
    by fmi2Discard from doStep (pythonfmu cannot return fmi2Error) and logged with logging on."""
    import math

    from fmu_support.harness import FMI_DISCARD, has_status_shim

    monkeypatch.setattr(builder, "find_c_compiler", lambda: None)
    result = builder.build_fmu("SprungBody", tmp_path, force=True)
    assert not result.shim and not has_status_shim(result.path)
    inst = Instance(result.path, "noshim")
    try:
        assert inst.initialise({"m_s": -1.0}) == FMI_OK  # no shim: exitInitializationMode cannot fail ...
        assert inst.step(1e-3) == FMI_DISCARD  # ... the error surfaces at the first doStep
        assert any("parameter 'm_s'" in m for _, _, m in inst.messages)
        inst.slave.reset()
        assert inst.initialise({}) == FMI_OK
        inst.set(F_d=math.nan)
        assert inst.step(1e-3) == FMI_DISCARD
        assert any("input 'F_d'" in m for _, _, m in inst.messages)
    finally:
        inst.free()


def test_import_index_survives_a_corrupt_file_and_follows_edits(tmp_path, monkeypatch):
    """The on-disk index of parsed imports only saves work: a corrupt index is re-parsed, an entry
    of another file version is not used, and the closure is the one parsing gives."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setenv("MR_COSIM_CACHE", str(tmp_path / "mr-cosim"))
    monkeypatch.setattr(builder, "_import_index", None)
    builder._imports_cached.cache_clear()
    module = "mr_cosim.fmus.tyre_soil_fmu"
    want = builder.project_closure(module)
    index = builder.user_cache_dir("build") / builder._IMPORT_INDEX_FILE
    assert index.is_file()
    index.write_text("{not json")
    monkeypatch.setattr(builder, "_import_index", None)
    builder._imports_cached.cache_clear()
    assert builder.project_closure(module) == want
    # a stale entry (same path, another mtime) is replaced, not used
    path = builder._module_path(module)
    st = path.stat()
    names = builder._import_names(str(path), module, st.st_mtime_ns + 1, st.st_size)
    assert names == builder._parse_imports(path, module)
    assert not [
        k for k in builder._import_index if k.startswith(f"{path}|") and k.endswith(f"|{st.st_mtime_ns}|{st.st_size}")
    ]
    builder._imports_cached.cache_clear()
