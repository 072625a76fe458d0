"""A non-Python FMI host (tests/fmu_support/c_host.c, plain C + dlopen) runs our FMU when
libpython is preloaded, as docs/using_fmus.md describes, and fails cleanly when it is not."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmu_support.harness import built_fmus

C_HOST = Path(__file__).parent / "fmu_support" / "c_host.c"


def _libpython() -> Path | None:
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    libdir = Path(sysconfig.get_config_var("LIBDIR"))
    for name in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")):
        if name and (libdir / name).is_file():
            return libdir / name
    return None


@pytest.fixture(scope="module")
def host(tmp_path_factory: pytest.TempPathFactory):
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None or not sys.platform.startswith("linux"):
        pytest.skip("needs a C compiler on Linux")
    lib = _libpython()
    if lib is None:
        pytest.skip("this Python is not built with a shared libpython (nothing to preload)")
    tmp = tmp_path_factory.mktemp("native")
    exe = tmp / "c_host"
    subprocess.run([cc, "-O1", "-o", str(exe), str(C_HOST), "-ldl"], check=True, capture_output=True)
    fmu = built_fmus(tmp_path_factory.mktemp("fmus"))["RoadSource"]
    unzipped = tmp / "RoadSource"
    zipfile.ZipFile(fmu).extractall(unzipped)
    md = read_model_description(str(fmu))
    vr = next(v.valueReference for v in md.modelVariables if v.name == "Z_r")
    return exe, unzipped, md.guid, vr, lib


def _run(host, env_extra: dict[str, str], steps: int) -> subprocess.CompletedProcess[str]:
    exe, unzipped, guid, vr, _ = host
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")}
    env.update(env_extra)
    return subprocess.run(
        [str(exe), str(unzipped), "RoadSource", guid, str(vr), str(steps), "0.001"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_c_host_runs_the_fmu_with_libpython_preloaded(host):
    lib = host[4]
    site = [p for p in sys.path if p.endswith("site-packages")]
    res = _run(host, {"LD_PRELOAD": str(lib), "PYTHONHOME": sys.base_prefix, "PYTHONPATH": os.pathsep.join(site)}, 450)
    assert res.returncode == 0, res.stderr  # also: no crash at process exit
    t, z_r = np.loadtxt(res.stdout.splitlines()).T
    from mr_cosim.components.road.profiles import StepBump

    road = StepBump.for_speed(13.4112)  # the RoadSource defaults: thesis bump at 30 mph
    assert np.allclose(z_r, road.height(t), rtol=0, atol=1e-15)
    assert z_r[-1] == pytest.approx(0.02) and z_r[0] == 0.0


def test_c_host_without_python_runtime_fails_with_a_clear_message(host):
    res = _run(host, {}, 2)
    assert res.returncode == 3  # fmi2Instantiate returned NULL, no crash
    assert "preload" in res.stderr and "libpython" in res.stderr
