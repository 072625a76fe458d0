"""The installed distribution is one namespace, ``mr_cosim``, and lists every package folder."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import tomllib

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIRS = {
    "mr_cosim": "mr_cosim",
    "mr_cosim.components": "components",
    "mr_cosim.fmus": "fmus",
    "mr_cosim.orchestrator": "orchestrator",
}


def _declared() -> tuple[dict[str, str], list[str]]:
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    return tool["package-dir"], tool["packages"]


def test_package_list_matches_the_folders():
    package_dir, packages = _declared()
    assert package_dir == PACKAGE_DIRS
    found = set()
    for name, folder in PACKAGE_DIRS.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder).parts
            found.add(".".join([name, *rel]))
    assert sorted(found) == sorted(packages), "pyproject's [tool.setuptools] packages is out of step"


@pytest.mark.timeout(300)
def test_wheel_installs_one_top_level_name(tmp_path):
    """``pip install .`` puts only ``mr_cosim`` into site-packages (no ``components``, ``fmus``…)."""
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(tmp_path),
            str(ROOT),
        ],
        check=True,
        timeout=280,
        capture_output=True,
    )
    wheel = next(tmp_path.glob("mr_cosim-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith((".dist-info", ".data"))}
    assert tops == {"mr_cosim"}
    for expected in (
        "mr_cosim/components/damper/mr_damper.py",
        "mr_cosim/fmus/native/fmi2_status_shim.c",
        "mr_cosim/orchestrator/native/step_kernel.c",
        "mr_cosim/data/damper_rd8041.json",
        "mr_cosim/api.py",
    ):
        assert expected in names
