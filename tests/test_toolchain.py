"""Cache folder and compiler lookup shared by the builder, the compiled loop and the P-LUT cache."""

from __future__ import annotations

from pathlib import Path

from mr_cosim import toolchain
from mr_cosim.datafiles import plut_cache_dir


def test_cache_dir_env_override(monkeypatch, tmp_path):
    monkeypatch.setenv("MR_COSIM_CACHE", str(tmp_path / "c"))
    assert toolchain.cache_dir("native") == tmp_path / "c" / "native"
    assert plut_cache_dir() == tmp_path / "c"
    assert not (tmp_path / "c").exists()  # looking up creates nothing


def test_cache_dir_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.delenv("MR_COSIM_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert toolchain.cache_dir() == tmp_path / "xdg" / "mr-cosim"


def test_compiler_lookup_prefers_cc_env(monkeypatch, tmp_path):
    fake = tmp_path / "mycc"
    fake.write_text("#!/bin/sh\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    assert Path(toolchain.find_c_compiler()) == fake
    monkeypatch.setenv("CC", "no-such-compiler-xyz")  # an explicit choice that is missing: none
    assert toolchain.find_c_compiler() is None
    monkeypatch.delenv("CC")
    monkeypatch.setenv("PATH", str(tmp_path))
    assert toolchain.find_c_compiler() is None
