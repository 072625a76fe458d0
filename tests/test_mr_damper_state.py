"""Stateful MRDamper: state round trip, force() consistency, Bouc-Wen stepping vs ODE, errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mr_cosim.components.damper.mr_damper import (
    MODEL_NAMES,
    STATE_KEYS,
    MRDamper,
    bouc_wen_force,
    bouc_wen_state_derivative,
    lag_derivative,
    model_force,
)
from mr_cosim.datafiles import default_damper_table, default_mr_damper


def _drive(d: MRDamper, n: int, k0: int = 0) -> list[float]:
    out = []
    for k in range(k0, k0 + n):
        t = 1e-3 * k
        i_cmd = 1.0 if (k // 37) % 2 else 0.15
        out.append(d.step(0.02 * math.sin(9 * t), 0.18 * math.cos(9 * t) + 0.3 * math.sin(40 * t), i_cmd, 1e-3))
    return out


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_state_round_trip_continues_bit_identically(model: str) -> None:
    a = default_mr_damper(model)
    _drive(a, 150)
    state = a.get_state()
    assert set(state) == set(STATE_KEYS) and all(type(v) is float for v in state.values())
    state = json.loads(json.dumps(state))  # what an FMU serialiser does
    b = default_mr_damper(model)
    b.set_state(state)
    fa = _drive(a, 120, 150)
    fb = _drive(b, 120, 150)
    assert fa == fb
    assert a.get_state() == b.get_state()


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_force_at_state_equals_last_step(model: str) -> None:
    d = default_mr_damper(model)
    _drive(d, 80)
    f = d.step(0.004, 0.11, 0.6, 1e-3)
    s = d.get_state()
    assert d.force(0.004, 0.11) == f
    assert d.get_state() == s  # not advanced


def test_hysteretic_sign_comes_from_state() -> None:
    """Same (x, v, i): the NHBV force depends on whether v rose or fell (state), not a global."""
    up, down = default_mr_damper("modNonlinHBV", i_eff0_A=0.5), default_mr_damper("modNonlinHBV", i_eff0_A=0.5)
    up.step(0.0, 0.0, 0.5, 1e-3)
    down.step(0.0, 0.01, 0.5, 1e-3)
    f_up = up.step(0.0, 0.005, 0.5, 1e-3)
    f_down = down.step(0.0, 0.005, 0.5, 1e-3)
    p = up.params()
    assert f_up == pytest.approx(p["C_pr"] * (0.005 - p["v_i"] - p["V_0"]) + p["c_i"], rel=1e-12)
    assert f_down == pytest.approx(p["C_pr"] * (0.005 - p["v_i"] + p["V_0"]) + p["c_i"], rel=1e-12)
    assert up.get_state()["accel_sign"] == 1.0 and down.get_state()["accel_sign"] == -1.0
    # a repeated velocity keeps the branch
    assert up.step(0.0, 0.005, 0.5, 1e-3) == pytest.approx(f_up, rel=1e-12)


def test_bouc_wen_stepping_converges_to_continuous_ode() -> None:
    """MRDamper's backward-Euler Bouc-Wen with the lag equals the ODE solved by Radau."""
    table = default_damper_table("BoucWen")
    w, amp, T = 2 * math.pi * 3.0, 0.01, 0.3
    i_cmd = lambda t: 0.2 if t < 0.1 else 0.9  # noqa: E731

    def rhs(t: float, s: np.ndarray) -> list[float]:
        y, z, i = s
        x, v = amp * math.sin(w * t), amp * w * math.cos(w * t)
        yd, zd = bouc_wen_state_derivative(x, v, y, z, table.at_scalar(min(max(i, 0.0), 1.1)))
        return [yd, zd, lag_derivative(i, i_cmd(t))]

    t_eval = np.arange(1, 301) * 1e-3
    sol = solve_ivp(rhs, (0, T), [0.0, 0.0, 0.2], method="Radau", rtol=1e-10, atol=1e-13, t_eval=t_eval, max_step=5e-4)
    f_ref = np.array(
        [
            bouc_wen_force(amp * math.sin(w * t), amp * w * math.cos(w * t), y, z, table.at_scalar(i))
            for t, y, z, i in zip(t_eval, *sol.y)
        ]
    )
    errs = {}
    for sub in (1e-4, 1e-5):
        d = MRDamper("BoucWen", table, bw_max_substep_s=sub, i_eff0_A=0.2)
        f = []
        for t in t_eval:
            # the inputs held over a step are sampled at its midpoint: a first-order-accurate
            # hold for x, v and the command alike (t - 0.5 ms is never on the 0.1 s switch)
            tm = t - 5e-4
            f.append(d.step(amp * math.sin(w * tm), amp * w * math.cos(w * tm), i_cmd(tm), 1e-3))
        errs[sub] = np.max(np.abs(np.array(f) - f_ref))
    scale = np.max(np.abs(f_ref))
    # ZOH of the motion over 1 ms is a first-order error ~ dF/dt * dt / 2: allow 3 % of the peak;
    # the sub-step refinement must not make it worse
    assert errs[1e-5] < 0.03 * scale
    assert errs[1e-5] <= errs[1e-4] * 1.05


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_model_force_matches_stepper_for_ode_users(model: str) -> None:
    """model_force(...) with the damper's state reproduces MRDamper.force (ODE interface)."""
    d = default_mr_damper(model)
    _drive(d, 60)
    s = d.get_state()
    f = model_force(
        model,
        0.002,
        -0.07,
        d.params(),
        accel_sign=-1.0 if -0.07 < s["v_prev_mps"] else 1.0,
        y=s["bw_y_m"],
        z=s["bw_z_m"],
        f_max_N=d.f_max_N,
    )
    assert float(f) == d.force(0.002, -0.07)


def test_bad_inputs_raise_clear_errors() -> None:
    d = default_mr_damper("NVEP")
    with pytest.raises(ValueError, match="v_rel"):
        d.step(0.0, float("nan"), 0.0, 1e-3)
    with pytest.raises(ValueError, match="x_rel"):
        d.step(float("inf"), 0.0, 0.0, 1e-3)
    with pytest.raises(ValueError, match="dt"):
        d.step(0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="i_cmd"):
        d.step(0.0, 0.0, float("nan"), 1e-3)
    with pytest.raises(ValueError, match="missing keys"):
        d.set_state({"i_eff_A": 0.0})
    with pytest.raises(ValueError, match="accel_sign"):
        d.set_state({**d.get_state(), "accel_sign": 0.5})
    with pytest.raises(ValueError, match="holds 'NVEP' parameters"):
        MRDamper("modNVEP", default_damper_table("NVEP"))
    with pytest.raises(ValueError, match="tau_s"):
        MRDamper("NVEP", default_damper_table("NVEP"), tau_s=0.0)
