"""The compiled Bouc-Wen damper step (safeguarded Newton) against the interpreted Brent path."""

from __future__ import annotations

import math
import random

import pytest

from mr_cosim import codegen
from mr_cosim.components.damper.bouc_wen_step import bouc_wen_force_function, bouc_wen_step_function
from mr_cosim.components.damper.mr_damper import MRDamper
from mr_cosim.datafiles import DAMPER_DATA_DIR, default_damper_table
from mr_cosim.fmus.mr_damper_fmu import compile_bouc_wen, load_damper_table
from mr_cosim.toolchain import find_c_compiler

needs_cc = pytest.mark.skipif(find_c_compiler() is None, reason="no C compiler")


def _tables():
    return {
        "spencer": default_damper_table("BoucWen"),
        "measured": load_damper_table(str(DAMPER_DATA_DIR / "damper_rd8041_measured.json"), "BoucWen"),
    }


def _inputs(n: int, seed: int):
    """A harsh drive: a 1.4 Hz stroke with velocity jumps of up to 1 m/s and current switching
    between the table's ends and random values (kinks of |w| and |z| every few steps)."""
    rng = random.Random(seed)
    for k in range(n):
        t = k * 1e-3
        x = 0.02 * math.sin(9.0 * t) + 0.002 * rng.gauss(0.0, 1.0)
        v = rng.choice([0.0, 1e-3, -0.5, 1.0, 0.18 * math.cos(9.0 * t), rng.gauss(0.0, 0.5)])
        yield x, v, rng.choice([0.0, 1.1, rng.uniform(0.0, 1.1)])


@pytest.mark.parametrize("name", ["spencer", "measured"])
def test_step_expression_solves_the_same_backward_euler_equation(name):
    """The SX step (evaluated by casadi, no compiler) lands on Brent's root: both solve the
    same equation to 1e-15 of the envelope, so z agrees to 1e-13 of it after rounding."""
    table = _tables()[name]
    step = bouc_wen_step_function(table, 4, 0.003)
    d = MRDamper("BoucWen", table, warn_on_clip=False)
    z_u = (table.params["A"][0] / (table.params["beta"][0] + table.params["gamma"][0])) ** (1.0 / table.params["n"][0])
    for x, v, i_cmd in _inputs(1500, 1):
        s = d.get_state()
        y, z, ok = (float(a) for a in step(x, v, s["bw_y_m"], s["bw_z_m"], s["i_eff_A"], min(i_cmd, 1.1), 1e-3))
        d.step(x, v, i_cmd, 1e-3)
        s = d.get_state()
        assert ok == 1.0
        assert abs(z - s["bw_z_m"]) <= 1e-13 * z_u
        assert abs(y - s["bw_y_m"]) <= 1e-13 * z_u + 1e-12 * abs(s["bw_y_m"])


@needs_cc
@pytest.mark.parametrize("name", ["spencer", "measured"])
def test_compiled_damper_matches_interpreted(name, tmp_path, monkeypatch):
    monkeypatch.setattr(codegen, "codegen_cache_dir", lambda: tmp_path)
    table = _tables()[name]
    ref = MRDamper("BoucWen", table, warn_on_clip=False)
    fast = MRDamper("BoucWen", table, warn_on_clip=False)
    assert compile_bouc_wen(fast) and fast.compiled
    scale = 0.0
    for x, v, i_cmd in _inputs(3000, 2):
        f_ref, f = ref.step(x, v, i_cmd, 1e-3), fast.step(x, v, i_cmd, 1e-3)
        scale = max(scale, abs(f_ref))
        # same root to 1e-15 of the envelope: forces agree to rounding (1e-11 of the force scale)
        assert f == pytest.approx(f_ref, rel=0.0, abs=1e-11 * max(scale, 1.0))
        assert fast.force(x, v) == f  # force() at the stepped state is the step's force, exactly
    assert fast.kernel_fallbacks == 0
    s_ref, s = ref.get_state(), fast.get_state()
    assert s["i_eff_A"] == s_ref["i_eff_A"] and s["energy_J"] == s_ref["energy_J"]
    fast.use_bouc_wen_kernels(None, None)  # back to the interpreted path, same state
    assert not fast.compiled
    assert fast.step(0.01, 0.1, 0.5, 1e-3) == pytest.approx(ref.step(0.01, 0.1, 0.5, 1e-3), rel=1e-12)


@needs_cc
def test_an_unconverged_compiled_step_is_redone_by_brent(tmp_path, monkeypatch):
    """One Newton iteration cannot converge after a velocity jump: the damper counts the
    fallback, and its states stay the interpreted ones (to rounding where the kernel's own
    result was accepted, e.g. at the envelope)."""
    monkeypatch.setattr(codegen, "codegen_cache_dir", lambda: tmp_path)
    table = default_damper_table("BoucWen")
    weak = codegen.compile_scalar(bouc_wen_step_function(table, 4, 0.003, iterations=1), prefix="bw_weak")
    force = codegen.compile_scalar(bouc_wen_force_function(table, 8896.0), prefix="bw_force")
    assert weak is not None and force is not None
    ref = MRDamper("BoucWen", table, warn_on_clip=False)
    d = MRDamper("BoucWen", table, warn_on_clip=False)
    d.use_bouc_wen_kernels(lambda n_sub: weak if n_sub == 4 else None, force)
    for x, v, i_cmd in _inputs(200, 3):
        ref.step(x, v, i_cmd, 1e-3)
        d.step(x, v, i_cmd, 1e-3)
        got, want = d.get_state(), ref.get_state()
        assert got["bw_z_m"] == pytest.approx(want["bw_z_m"], rel=1e-12, abs=1e-18)
        assert got["bw_y_m"] == pytest.approx(want["bw_y_m"], rel=1e-12, abs=1e-18)
    assert d.kernel_fallbacks > 0


def test_kernels_belong_to_bouc_wen_only():
    d = MRDamper("modNVEP", default_damper_table("modNVEP"))
    with pytest.raises(ValueError, match="not 'BoucWen'"):
        d.use_bouc_wen_kernels(lambda n: None, object())
    with pytest.raises(ValueError, match="BoucWen table"):
        bouc_wen_step_function(default_damper_table("modNVEP"), 4, 0.003)
