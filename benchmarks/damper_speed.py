"""MR damper speed: force evaluations per second per model, and MRDamper.step cost.

Run: ``/tmp/venv/bin/python benchmarks/damper_speed.py`` (add ``--quick`` for fewer repeats).

Table 1, per model, side by side:
* scalar: one ``model_force`` call on floats with the parameters already interpolated;
* scalar + table: the same plus ``DamperTable.at_scalar(i_eff)`` (what one plant step needs);
* vectorised: ``DamperTable.at`` + ``model_force`` on 1e5-element numpy arrays (evals/s);
* casadi: a compiled-in-memory casadi ``Function`` of the same code (smooth models), one call;
* ``MRDamper.step``: one 1 ms plant step (lag, clipping, state, saturation, energy).

Table 2: Bouc-Wen backward-Euler sub-step choice against a tight ``solve_ivp`` (Radau)
solution of the continuous model on a 0.6 m/s bump-like pulse: error and cost per 1 ms step.
"""

from __future__ import annotations

import argparse
import math
import timeit

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from mr_cosim.components.damper.mr_damper import (
    MODEL_NAMES,
    SMOOTH_MODELS,
    MRDamper,
    bouc_wen_force,
    bouc_wen_state_derivative,
    lag_derivative,
    model_force,
    smooth_force_function,
)
from mr_cosim.datafiles import default_damper_table


def _best_per_call(fn, number: int, repeat: int) -> float:
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def speed_table(repeat: int, n_vec: int = 100_000) -> list[dict]:
    rng = np.random.default_rng(0)
    xs = rng.uniform(-0.05, 0.05, n_vec)
    vs = rng.uniform(-1.0, 1.0, n_vec)
    cur = rng.uniform(0.0, 1.1, n_vec)
    sign = rng.choice([-1.0, 1.0], n_vec)
    zs = rng.uniform(-1e-3, 1e-3, n_vec)
    rows = []
    for m in MODEL_NAMES:
        t = default_damper_table(m)
        p = t.at_scalar(0.4)
        kw = {"accel_sign": -1.0, "y": 0.0, "z": 1e-4}
        scalar = _best_per_call(lambda: model_force(m, 0.003, 0.05, p, **kw), 2000, repeat)
        with_tab = _best_per_call(lambda: model_force(m, 0.003, 0.05, t.at_scalar(0.4), **kw), 2000, repeat)
        vec = _best_per_call(lambda: model_force(m, xs, vs, t.at(cur), accel_sign=sign, y=0.0, z=zs), 3, repeat)
        cas = float("nan")
        if m in SMOOTH_MODELS:
            xq, vq, iq = ca.SX.sym("x"), ca.SX.sym("v"), ca.SX.sym("i")
            f = ca.Function("f", [xq, vq, iq], [smooth_force_function(t)(xq, vq, iq)])
            cas = _best_per_call(lambda: f(0.003, 0.05, 0.4), 2000, repeat)
        d = MRDamper(m, t)
        state = {"k": 0}

        def one_step() -> None:
            k = state["k"] = state["k"] + 1
            d.step(0.01 * math.sin(1e-3 * k), 0.05 * math.cos(3e-3 * k), 0.7, 1e-3)

        step = _best_per_call(one_step, 1000, repeat)
        rows.append(
            {
                "model": m,
                "scalar": 1 / scalar,
                "scalar_tab": 1 / with_tab,
                "vector": n_vec / vec,
                "casadi": 1 / cas,
                "step_us": step * 1e6,
            }
        )
    return rows


def bouc_wen_accuracy_table(substeps: tuple[float, ...]) -> tuple[float, list[dict]]:
    table = default_damper_table("BoucWen")
    dt, T, i_c = 1e-3, 0.4, 0.8

    def v_of(t: float) -> float:
        return -0.6 * math.exp(-(((t - 0.1) / 0.015) ** 2)) + 0.15 * math.sin(2 * math.pi * 1.5 * t)

    def x_of(t: float) -> float:  # exact integral of v_of from 0
        g = -0.6 * 0.015 * math.sqrt(math.pi) / 2 * (math.erf((t - 0.1) / 0.015) - math.erf(-0.1 / 0.015))
        return g + 0.15 / (2 * math.pi * 1.5) * (1 - math.cos(2 * math.pi * 1.5 * t))

    def rhs(t: float, s: np.ndarray) -> list[float]:
        y, z, i = s
        yd, zd = bouc_wen_state_derivative(x_of(t), v_of(t), y, z, table.at_scalar(min(max(i, 0.0), 1.1)))
        return [yd, zd, lag_derivative(i, i_c)]

    te = np.arange(1, int(round(T / dt)) + 1) * dt
    sol = solve_ivp(rhs, (0, T), [0.0, 0.0, 0.0], method="Radau", rtol=1e-10, atol=1e-13, t_eval=te, max_step=2e-4)
    f_ref = np.array([bouc_wen_force(x_of(t), v_of(t), y, z, table.at_scalar(i)) for t, y, z, i in zip(te, *sol.y)])
    # inputs held over each step are sampled at its midpoint
    xm = np.array([x_of(t - dt / 2) for t in te])
    vm = np.array([v_of(t - dt / 2) for t in te])
    rows = []
    for sub in substeps:
        d = MRDamper("BoucWen", table, bw_max_substep_s=sub)
        f = np.empty(te.size)
        t0 = timeit.default_timer()
        for k in range(te.size):
            f[k] = d.step(xm[k], vm[k], i_c, dt)
        el = (timeit.default_timer() - t0) / te.size
        err = f - f_ref
        rows.append({"sub": sub, "max": np.abs(err).max(), "rms": math.sqrt(np.mean(err**2)), "us": el * 1e6})
    return float(np.abs(f_ref).max()), rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer timing repeats")
    args = ap.parse_args()
    repeat = 2 if args.quick else 5
    rows = speed_table(repeat)
    print(f"MR damper force evaluations per second (best of {repeat} repeats)")
    hdr = (
        f"{'model':13s} {'scalar/s':>11s} {'scalar+table/s':>15s} {'vectorised/s':>13s} "
        f"{'vec/scalar':>10s} {'casadi Fn/s':>12s} {'MRDamper.step us':>17s} {'steps/s':>9s}"
    )
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        cas = f"{r['casadi']:12.3g}" if math.isfinite(r["casadi"]) else f"{'-':>12s}"
        print(
            f"{r['model']:13s} {r['scalar']:11.3g} {r['scalar_tab']:15.3g} {r['vector']:13.3g} "
            f"{r['vector'] / r['scalar']:10.1f} {cas} {r['step_us']:17.1f} {1e6 / r['step_us']:9.3g}"
        )
    peak, acc = bouc_wen_accuracy_table((1e-3, 5e-4, 2.5e-4, 1e-4, 1e-5))
    print()
    print(f"Bouc-Wen sub-step vs solve_ivp (Radau, rtol 1e-10) on a 0.6 m/s pulse, peak |F| {peak:.0f} N")
    print(f"{'sub-step s':>11s} {'max err N':>10s} {'rms err N':>10s} {'us/1ms step':>12s}")
    for r in acc:
        print(f"{r['sub']:11.1e} {r['max']:10.2f} {r['rms']:10.2f} {r['us']:12.1f}")
    print("(the 1e-5 s row is the 1 ms input-hold error alone; rows above add the backward-Euler error)")


if __name__ == "__main__":
    main()
