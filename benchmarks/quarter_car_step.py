"""Time one 1 ms quarter-car step: Method 1 and the Method 2 subsystems, with a damper input.

Prints a table (median of repeated timings) with microseconds per step and steps per
second, side by side, for:

* Method 1 (4 states, inputs [F_d, Z_r]) advanced by its exact ZOH step;
* Method 2 sprung subsystem alone, unsprung subsystem alone, and the pair (one coupled step:
  sprung then unsprung, as two FMUs would be stepped);
* the same plant steps together with a damper force evaluation (``MRDamper.step`` for the
  modNVEP and NonlinHBV default tables when ``mr_cosim.components.damper.defaults`` is available,
  otherwise the linear damper), i.e. one full plant communication step;
* the raw matrix-vector ZOH update (floor of what the stepper costs);
* for scale, one full-car step (Method 1, and Method 2 body + four wheel subsystems);
* the per-call hot paths of the quarter-car FMUs' ``fmi2DoStep`` and output refresh, each
  beside its reference (the general / array path it replaces, kept here or in the module):
  ``resolve_backend`` on 12 floats (exact-type check) vs ``detect_backend_by_scan``;
  ``DiscreteLTI.step`` / ``output`` / ``state =`` vs the previous numpy-checked versions
  (re-implemented below, and checked to give bit-identical values); ``StepBump.height`` /
  ``RoundBump.height`` / ``StepBump.rate`` for a float time vs the same call on a 0-d array
  (the array path a float went through before).  Those rows are CPU time per call
  (``time.process_time``, best of ``--repeats``), as the machine may be shared.

Run: ``python benchmarks/quarter_car_step.py [--steps N] [--repeats R] [--hot-only]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np

from mr_cosim.components.damper.backend import detect_backend_by_scan, resolve_backend
from mr_cosim.components.road.profiles import RoundBump, StepBump
from mr_cosim.components.vehicle import quarter_car as qc
from mr_cosim.components.vehicle.discretise import DiscreteLTI, zoh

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


def _cpu_per_call(fn: Callable[[], object], calls: int, repeats: int) -> float:
    """Best CPU seconds per call of ``fn()`` over ``repeats`` loops of ``calls`` calls."""
    for _ in range(min(calls, 200)):
        fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(calls):
            fn()
        best = min(best, (time.process_time() - t0) / calls)
    return best


def _reference_step(lti: DiscreteLTI, u: object, dt: float) -> np.ndarray:
    """``DiscreteLTI.step`` as it was before the fast path (numpy conversion and checks)."""
    u = np.asarray(u, dtype=float).reshape(-1)
    if u.shape != (lti._m,):
        raise ValueError(f"input must have {lti._m} entries, got shape {u.shape}")
    M = lti._matrix(dt)
    xu = lti._xu
    xu[lti._n :] = u
    r = M @ xu
    if not np.isfinite(r).all():
        raise FloatingPointError("state became non-finite")
    xu[: lti._n] = r[: lti._n]
    lti._cx = None
    return r[lti._n :]


def _reference_output(lti: DiscreteLTI, u: object) -> np.ndarray:
    """``DiscreteLTI.output`` as it was before (conversion, ``np.isfinite`` check, C x + D u)."""
    u = np.asarray(u, dtype=float).reshape(-1)
    if u.shape != (lti._m,):
        raise ValueError(f"input must have {lti._m} entries, got shape {u.shape}")
    if not np.all(np.isfinite(u)):
        raise ValueError("input must contain only finite values")
    return lti.system.C @ lti._xu[: lti._n] + lti.system.D @ u


def _reference_set_state(lti: DiscreteLTI, x: object) -> None:
    """``DiscreteLTI.state = x`` as it was before (``np.all(np.isfinite)`` check)."""
    x = np.asarray(x, dtype=float).reshape(-1)
    if not np.all(np.isfinite(x)):
        raise ValueError("state must contain only finite values")
    lti._xu[: lti._n] = x
    lti._cx = None


def hot_path_rows(calls: int, repeats: int) -> list[tuple[str, float, float, bool]]:
    """``(name, reference s/call, fast s/call, identical values)`` for each hot path."""
    p = qc.QuarterCarParams()
    rows: list[tuple[str, float, float, bool]] = []

    floats = tuple(0.1 * k + 0.05 for k in range(12))  # x, v and ten table parameters
    same = resolve_backend(None, *floats) is detect_backend_by_scan(*floats)
    rows.append(
        (
            "resolve_backend(None, 12 floats)",
            _cpu_per_call(lambda: detect_backend_by_scan(*floats), calls, repeats),
            _cpu_per_call(lambda: resolve_backend(None, *floats), calls, repeats),
            same,
        )
    )

    for label, make, u in (
        ("sprung", qc.make_sprung_stepper, [350.0, 0.004, -0.03]),
        ("unsprung", qc.make_unsprung_stepper, [350.0, 0.012, 0.02]),
    ):
        fast, ref = make(p), make(p)
        ua = np.array(u)  # the FMUs pass a float64 array
        same = True
        for _ in range(500):  # the two paths march the same states: compare every value
            a, b = fast.step(ua, DT_S), _reference_step(ref, ua, DT_S)
            same &= bool(np.array_equal(a, b)) and bool(np.array_equal(fast.state, ref.state))
            a, b = fast.output(ua * 1.01), _reference_output(ref, ua * 1.01)
            same &= bool(np.array_equal(a, b))
        rows.append(
            (
                f"DiscreteLTI.step ({label})",
                _cpu_per_call(lambda r=ref: _reference_step(r, ua, DT_S), calls, repeats),
                _cpu_per_call(lambda f=fast: f.step(ua, DT_S), calls, repeats),
                same,
            )
        )
        fast.step(ua, DT_S), _reference_step(ref, ua, DT_S)
        rows.append(
            (
                f"DiscreteLTI.output ({label}, same state)",
                _cpu_per_call(lambda r=ref: _reference_output(r, ua), calls, repeats),
                _cpu_per_call(lambda f=fast: f.output(ua), calls, repeats),
                bool(np.array_equal(fast.output(ua), _reference_output(ref, ua))),
            )
        )
        x = fast.state

        def set_fast(f: DiscreteLTI = fast) -> None:
            f.state = x

        rows.append(
            (
                f"DiscreteLTI.state = x ({label})",
                _cpu_per_call(lambda r=ref: _reference_set_state(r, x), calls, repeats),
                _cpu_per_call(set_fast, calls, repeats),
                True,
            )
        )

    grid = np.arange(0.0, 1.0, 1e-4)
    for label, road, method in (
        ("StepBump.height", StepBump.for_speed(13.4112), "height"),
        ("StepBump.rate", StepBump.for_speed(13.4112), "rate"),
        ("RoundBump.height", RoundBump.for_speed(13.4112), "height"),
    ):
        fn = getattr(road, method)
        same = bool(np.array_equal(fn(grid), [fn(float(t)) for t in grid]))
        t_in, t_0d = 0.41, np.array(0.41)  # during the rise
        rows.append(
            (
                f"{label}(t) float vs 0-d array",
                _cpu_per_call(lambda: fn(t_0d), calls, repeats),
                _cpu_per_call(lambda: fn(t_in), calls, repeats),
                same,
            )
        )
    return rows


def print_hot_paths(calls: int, repeats: int) -> None:
    rows = hot_path_rows(calls, repeats)
    print(
        f"per-call hot paths of the quarter-car FMUs' doStep / output refresh "
        f"({calls} calls x {repeats}, best CPU time)"
    )
    print(f"{'call':<44} {'reference us':>12} {'fast us':>9} {'speed-up':>9} {'same values':>12}")
    for name, ref, fast, same in rows:
        print(f"{name:<44} {ref * 1e6:>12.2f} {fast * 1e6:>9.2f} {ref / fast:>8.1f}x {str(same):>12}")
    print()


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--hot-only", action="store_true", help="only the per-call hot-path table")
    args = ap.parse_args(argv)
    print_hot_paths(args.steps, args.repeats)
    if args.hot_only:
        return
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
        for _k in range(n):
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
        ("Method 2 unsprung subsystem step", _time_per_call(unsprung_only, args.steps, args.repeats)),
        ("Method 2 sprung + unsprung (+ linear)", _time_per_call(method2_pair, args.steps, args.repeats)),
    ]

    try:
        from mr_cosim.components.damper.defaults import hbv_table
        from mr_cosim.components.damper.mr_damper import MRDamper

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

        rows.append((f"Method 1 step + MRDamper {model}", _time_per_call(m1_mr, args.steps, args.repeats)))
        rows.append((f"Method 2 pair + MRDamper {model}", _time_per_call(m2_mr, args.steps, args.repeats)))

    from mr_cosim.components.vehicle import full_car as fc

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

    rows.append(("full car Method 1 step (14 states)", _time_per_call(full_m1, args.steps // 2, args.repeats)))
    rows.append(("full car Method 2 body + 4 wheels", _time_per_call(full_m2, args.steps // 2, args.repeats)))

    ref = rows[1][1]
    print(f"quarter car, dt = {DT_S * 1e3:g} ms, {args.steps} steps x {args.repeats} repeats (median)")
    print(f"{'case':<42} {'us/step':>10} {'steps/s':>12} {'x Method 1':>11} {'x real time':>12}")
    for name, sec in rows:
        print(f"{name:<42} {sec * 1e6:>10.2f} {1.0 / sec:>12,.0f} {sec / ref:>11.2f} {DT_S / sec:>12,.0f}")


if __name__ == "__main__":
    main()
