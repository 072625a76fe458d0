"""Time one 1 ms quarter-car step: Method 1 and the Method 2 subsystems, with a damper input.

Prints a table (median of repeated timings) with microseconds per step and steps per
second, side by side, for:

* Method 1 (4 states, inputs [F_d, Z_r]) advanced by its exact ZOH step;
* Method 2 sprung subsystem alone, unsprung subsystem alone, and the pair (one coupled step:
  sprung then unsprung, as two FMUs would be stepped);
* the same plant steps together with a damper force evaluation (``MRDamper.step`` for the
  modNVEP and NonlinHBV default tables when ``components.damper_defaults`` is available,
  otherwise the linear damper), i.e. one full plant communication step;
* the raw matrix-vector ZOH update (floor of what the stepper costs);
* for scale, one full-car step (Method 1, and Method 2 body + four wheel subsystems).

Run: ``python benchmarks/quarter_car_step.py [--steps N] [--repeats R]``.
"""
from __future__ import annotations

import argparse
import statistics
import time
from typing import Callable

import numpy as np

from components import quarter_car as qc
from components.discretise import zoh

DT_S = 1e-3


def _time_per_call(fn: Callable[[int], None], steps: int, repeats: int) -> float:
    """Median seconds per step over ``repeats`` runs of ``steps`` steps."""
    fn(min(steps, 200))  # warm-up (caches the ZOH matrices)
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(steps)
        runs.append((time.perf_counter() - t0) / steps)
    return statistics.median(runs)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    p = qc.QuarterCarParams()
    road = lambda k: 0.02 if k * DT_S > 0.4 else 0.0  # noqa: E731 - held step road

    def method1(n: int) -> None:
        car = qc.make_method1_stepper(p)
        F = 0.0
        for k in range(n):
            y = car.step([F, road(k)], DT_S)
            F = p.K_d * y[5]

    def sprung_only(n: int) -> None:
        s = qc.make_sprung_stepper(p)
        for k in range(n):
            s.step([100.0, 0.001, 0.0], DT_S)

    def unsprung_only(n: int) -> None:
        u = qc.make_unsprung_stepper(p)
        for k in range(n):
            u.step([100.0, 0.001, road(k)], DT_S)

    def method2_pair(n: int) -> None:
        s, u = qc.make_sprung_stepper(p), qc.make_unsprung_stepper(p)
        F, zus, vus = 0.0, 0.0, 0.0
        for k in range(n):
            ys = s.step([F, zus, vus], DT_S)
            yu = u.step([F, ys[0], road(k)], DT_S)
            zus, vus = yu[0], yu[1]
            F = p.K_d * ys[5]

    ss = qc.method1_state_space(p)
    Ad, Bd = zoh(ss.A, ss.B, DT_S)

    def raw_zoh(n: int) -> None:
        x = np.zeros(4)
        u = np.zeros(2)
        for k in range(n):
            u[1] = road(k)
            x = Ad @ x + Bd @ u

    rows: list[tuple[str, float]] = [
        ("raw ZOH update x = Ad x + Bd u", _time_per_call(raw_zoh, args.steps, args.repeats)),
        ("Method 1 step (+ linear damper)", _time_per_call(method1, args.steps, args.repeats)),
        ("Method 2 sprung subsystem step", _time_per_call(sprung_only, args.steps, args.repeats)),
        ("Method 2 unsprung subsystem step",
         _time_per_call(unsprung_only, args.steps, args.repeats)),
        ("Method 2 sprung + unsprung (+ linear)",
         _time_per_call(method2_pair, args.steps, args.repeats)),
    ]

    try:
        from components.damper_defaults import hbv_table
        from components.mr_damper import MRDamper
        tables = {"NonlinHBV": hbv_table("NonlinHBV")}
    except Exception as exc:  # pragma: no cover - damper defaults not available
        print(f"(MR damper rows skipped: {exc})")
        tables = {}
    for model, table in tables.items():
        def m1_mr(n: int, model: str = model, table: object = table) -> None:
            car = qc.make_method1_stepper(p)
            d = MRDamper(model, table)
            F = 0.0
            for k in range(n):
                y = car.step([F, road(k)], DT_S)
                F = d.step(y[2], y[5], 0.5, DT_S)

        def m2_mr(n: int, model: str = model, table: object = table) -> None:
            s, u = qc.make_sprung_stepper(p), qc.make_unsprung_stepper(p)
            d = MRDamper(model, table)
            F, zus, vus = 0.0, 0.0, 0.0
            for k in range(n):
                ys = s.step([F, zus, vus], DT_S)
                yu = u.step([F, ys[0], road(k)], DT_S)
                zus, vus = yu[0], yu[1]
                F = d.step(ys[2], ys[5], 0.5, DT_S)

        rows.append((f"Method 1 step + MRDamper {model}",
                     _time_per_call(m1_mr, args.steps, args.repeats)))
        rows.append((f"Method 2 pair + MRDamper {model}",
                     _time_per_call(m2_mr, args.steps, args.repeats)))

    from components import full_car as fc

    pf = fc.FullCarParams()

    def full_m1(n: int) -> None:
        car = fc.make_method1_stepper(pf)
        u = np.zeros(8)
        for k in range(n):
            u[4:] = road(k)
            car.step(u, DT_S)

    def full_m2(n: int) -> None:
        body, wheels = fc.make_body_stepper(pf), fc.make_wheel_steppers(pf)
        ub = np.zeros(12)
        zc_idx = [body.system.output_index(f"z_corner_{c}") for c in fc.CORNERS]
        for k in range(n):
            yb = body.step(ub, DT_S)
            for i, w in enumerate(wheels):
                yw = w.step([0.0, yb[zc_idx[i]], road(k)], DT_S)
                ub[4 + i], ub[8 + i] = yw[0], yw[1]

    rows.append(("full car Method 1 step (14 states)",
                 _time_per_call(full_m1, args.steps // 2, args.repeats)))
    rows.append(("full car Method 2 body + 4 wheels",
                 _time_per_call(full_m2, args.steps // 2, args.repeats)))

    ref = rows[1][1]
    print(f"quarter car, dt = {DT_S * 1e3:g} ms, {args.steps} steps x {args.repeats} repeats "
          f"(median)")
    print(f"{'case':<42} {'us/step':>10} {'steps/s':>12} {'x Method 1':>11} {'x real time':>12}")
    for name, sec in rows:
        print(f"{name:<42} {sec * 1e6:>10.2f} {1.0 / sec:>12,.0f} {sec / ref:>11.2f} "
              f"{DT_S / sec:>12,.0f}")


if __name__ == "__main__":
    main()
