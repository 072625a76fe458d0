"""NMPC speed: solve time per control step and real-time factor of the closed loop.

Quarter car (Table 8.1), shipped RD-8041 modNVEP damper table, 0.02 m step bump at 30 mph
(Section 8.3 test 1), plant at 1 ms (mr_cosim.components.vehicle.closed_loop):

* N_p in {10, 30, 50} dual-rate (10 ms moves, 1 ms prediction) and N_p = 100 single-rate,
  default method (Gauss-Newton SQP): median, 95th and 99th-percentile solve time per control step,
  iterations, real-time factor (simulated / wall time) of the whole closed-loop run, and
  RMS of the KPI1-filtered sprung acceleration against MRPassive soft / hard;
* the NLP methods side by side on dual-rate N_p = 10 (the solver choice);
* the Fig. 6.7 case (1 ms single-rate, N_p = 500 = 0.5 s preview, Fig. 6.7 vehicle and
  weights, 25 m/s): a short window around the bump, extrapolated to the 3 s the thesis
  simulated "over several days" (taken as 2 days = 172 800 s, the smallest "several").

* with ``--offroad``: the off-road NMPC (Section 6.6.4, implicit P-LUT sample, dry sand, 40
  knots, 5 iterations) in closed loop with :class:`mr_cosim.components.control.nmpc.offroad.OffroadQuarterCarPlant`
  (slip 0.2, plant equilibrium at slip 0, i.e. the body sinks towards the slip-0.2 equilibrium),
  dual rate N_p = 10, the horizon forms side by side: unrolled SX and condensed (mapaccum)
  interpreted, condensed compiled by :mod:`mr_cosim.codegen` (cached; ``--no-jit`` skips it), and
  the same with RTI: solve time median / p95 / p99 / max (wall clock) and the solving thread's
  CPU time (median / p99), iterations, real-time factor, mean current and RMS sprung acceleration
  of the component loop (the closed-loop quality of each form).

Run:  /tmp/venv/bin/python benchmarks/nmpc_speed.py [--t-end 2.0] [--fig67-window 0.3]
      [--no-jit] [--skip-methods] [--offroad] [--offroad-only]
      (JIT variants need the system C compiler)
Timings depend on the machine load (the numbers are measured, not asserted).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mr_cosim.components.control.nmpc.prediction import discretise_quarter_car, prediction_damper_force
from mr_cosim.components.control.nmpc.quarter_car import NMPCSettings, QuarterCarNMPC
from mr_cosim.components.damper.mr_damper import MRDamper
from mr_cosim.components.metrics import ride as rm
from mr_cosim.components.road.profiles import SPEED_30MPH_MPS, SPEED_90KPH_MPS, FlatRoad, StepBump
from mr_cosim.components.vehicle.closed_loop import (
    PlantRecord,
    QuarterCarPlant,
    passive_output_scales,
    simulate_closed_loop,
)
from mr_cosim.components.vehicle.quarter_car import QuarterCarParams
from mr_cosim.datafiles import default_damper_table

DT = 1e-3
F_MAX = 8896.0
THESIS_FIG67_WALL_S = 2 * 86400.0  # "several days" for 3 s of Fig. 6.7, lower bound


def settled_plant(table, params: QuarterCarParams) -> QuarterCarPlant:
    plant = QuarterCarPlant(MRDamper(table.model, table), params, DT)
    simulate_closed_loop(plant, FlatRoad(), 1.0, constant_current_A=0.0)
    return plant


def rms_kpi1(rec: PlantRecord) -> float:
    a = rm.kpi_filtered_acceleration(rec["Zddot_s_mps2"], 1.0 / DT, "low")
    return float(np.sqrt(np.mean(a**2)))


def row(name: str, rec: PlantRecord, build_s: float | None = None) -> str:
    st = rec.solve_time_s * 1e3
    it = rec.iterations
    n_fail = sum(s == "failed_hold" for s in rec.status)
    n_cap = sum(s == "max_iter" for s in rec.status)
    return (
        f"{name:<34s} {np.median(st):8.2f} {np.percentile(st, 95):8.2f} {np.percentile(st, 99):8.2f} "
        f"{st.max():8.1f} "
        f"{np.median(it):5.0f} {it.max():4d} {n_cap:4d} {n_fail:4d} "
        f"{rec.real_time_factor:7.2f} {rms_kpi1(rec):8.4f} {rec.energy_J:7.2f}"
        + (f" {build_s:6.2f}" if build_s is not None else "")
    )


HEADER = (
    f"{'case':<34s} {'med ms':>8s} {'p95 ms':>8s} {'p99 ms':>8s} {'max ms':>8s} {'it50':>5s} {'itmx':>4s} "
    f"{'cap':>4s} {'fail':>4s} {'RTF':>7s} {'rmsKPI1':>8s} {'E J':>7s} {'build s':>6s}"
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=2.0, help="closed-loop run length [s]")
    ap.add_argument(
        "--fig67-window", type=float, default=0.3, help="simulated window of the N_p = 500 single-rate case [s] (< 3 s)"
    )
    ap.add_argument("--skip-methods", action="store_true", help="skip the method comparison")
    ap.add_argument("--no-jit", action="store_true", help="skip the JIT-compiled variants")
    ap.add_argument(
        "--full-car-sweep",
        action="store_true",
        help="also run the full-car N_p = 2 ... 10 preview sweep (Table 8.10 trend)",
    )
    ap.add_argument("--offroad", action="store_true", help="also run the off-road NMPC cases")
    ap.add_argument("--offroad-only", action="store_true", help="run only the off-road NMPC cases")
    args = ap.parse_args()
    if args.offroad or args.offroad_only:
        offroad_cases(args.t_end, jit=not args.no_jit)
        if args.offroad_only:
            return

    table = default_damper_table("modNVEP")
    params = QuarterCarParams()
    road = StepBump.for_speed(SPEED_30MPH_MPS)
    model = discretise_quarter_car(params, DT)
    force = prediction_damper_force("modNVEP", table)
    scales = passive_output_scales(settled_plant(table, params), road, 3.0)

    print(
        f"quarter car Table 8.1, modNVEP RD-8041 table, 0.02 m step bump at 30 mph, "
        f"{args.t_end} s closed loop, plant 1 ms"
    )
    print(HEADER)
    for name, cur in (("MRPassive soft 0 A", 0.0), ("MRPassive hard 1 A", 1.0)):
        rec = simulate_closed_loop(settled_plant(table, params), road, args.t_end, constant_current_A=cur)
        print(
            f"{name:<34s} {'':>8s} {'':>8s} {'':>8s} {'':>8s} {'':>5s} {'':>4s} {'':>4s} {'':>4s} "
            f"{rec.real_time_factor:7.2f} {rms_kpi1(rec):8.4f} {rec.energy_J:7.2f}"
        )

    def run(settings: NMPCSettings, label: str, t_end: float = args.t_end) -> None:
        t0 = time.perf_counter()
        c = QuarterCarNMPC(model, force, F_MAX, scales, settings)
        build = time.perf_counter() - t0
        rec = simulate_closed_loop(settled_plant(table, params), road, t_end, controller=c)
        print(row(label, rec, build), flush=True)

    for n_p in (10, 30, 50):
        run(NMPCSettings(n_p=n_p, hold_samples=10), f"dual-rate N_p={n_p} (10 ms) GN")
    run(NMPCSettings(n_p=100, hold_samples=1), "single-rate N_p=100 (1 ms) GN")
    run(NMPCSettings(n_p=100, hold_samples=1, method="rti"), "single-rate N_p=100 (1 ms) RTI")
    if not args.no_jit:
        print("\nsame with the JIT-compiled mapaccum horizon (build = compile time)")
        print(HEADER)
        for n_p in (10, 30, 50):
            run(NMPCSettings(n_p=n_p, hold_samples=10, jit=True), f"dual-rate N_p={n_p} (10 ms) GN jit")
        run(NMPCSettings(n_p=100, hold_samples=1, jit=True), "single-rate N_p=100 (1 ms) GN jit")
        run(NMPCSettings(n_p=100, hold_samples=1, method="rti", jit=True), "single-rate N_p=100 (1 ms) RTI jit")

    if not args.skip_methods:
        print("\nNLP method on dual-rate N_p=10 (same problem, cap 35 iterations)")
        print(HEADER)
        for method in ("gauss-newton", "rti", "ipopt", "sqpmethod"):
            run(NMPCSettings(n_p=10, hold_samples=10, method=method), f"dual-rate N_p=10 {method}")

    # ---------------------------------------------------------------- Fig. 6.7 estimate
    p67 = QuarterCarParams(m_s=500.0, m_us=50.0, K_c=21300.0, K_t=270000.0)
    road67 = StepBump.for_speed(SPEED_90KPH_MPS)
    model67 = discretise_quarter_car(p67, DT)
    scales67 = passive_output_scales(settled_plant(table, p67), road67, 3.0)
    s67 = NMPCSettings(n_p=500, hold_samples=1, q=(0, 0, 0, 0, 0, 0, 1000.0), r=0.1, jit=not args.no_jit)
    t0 = time.perf_counter()
    c67 = QuarterCarNMPC(model67, force, F_MAX, scales67, s67)
    build = time.perf_counter() - t0
    plant = settled_plant(table, p67)
    t_start = road67.start_s - 0.1  # the window covers the bump entering the 0.5 s preview
    simulate_closed_loop(plant, road67, t_start, constant_current_A=0.0)

    class Shifted:
        def height(self, t):
            return road67.height(np.asarray(t) + t_start)

    rec = simulate_closed_loop(plant, Shifted(), args.fig67_window, controller=c67)
    wall_3s = rec.wall_time_s * 3.0 / args.fig67_window
    print(
        f"\nFig. 6.7 case: 1 ms single-rate, N_p = 500 (0.5 s preview), 10 moves, "
        f"{args.fig67_window} s window from t = {t_start:.2f} s"
    )
    print(HEADER)
    print(row("single-rate N_p=500 (1 ms) GN" + ("" if args.no_jit else " jit"), rec, build))
    print(
        f"extrapolated wall time for 3 s: {wall_3s:.0f} s ({wall_3s / 60:.1f} min); thesis "
        f">= {THESIS_FIG67_WALL_S:.0f} s (several days): factor >= "
        f"{THESIS_FIG67_WALL_S / wall_3s:.0f} faster"
    )

    if args.full_car_sweep:
        full_car_sweep(table, force)


def full_car_sweep(table, force) -> None:
    """Full car, 0.02 m step bump at 90 km/h (rear delayed), dual-rate N_p = 2 ... 10."""
    from mr_cosim.components.control.nmpc.full_car import (
        Q_SECTION_7_3_2,
        FullCarNMPC,
        FullCarNMPCSettings,
        discretise_full_car,
        full_car_output_scales,
    )
    from mr_cosim.components.road.profiles import FullCarRoad
    from mr_cosim.components.vehicle.full_car import BODY_OUTPUTS, FullCarParams
    from mr_cosim.components.vehicle.full_car_loop import FullCarPlant, simulate_full_car

    p = FullCarParams()
    road = FullCarRoad(StepBump.for_speed(SPEED_90KPH_MPS), p.wheelbase, SPEED_90KPH_MPS)
    flat = FullCarRoad(FlatRoad(), p.wheelbase, SPEED_90KPH_MPS)
    model = discretise_full_car(p, DT)

    def plant():
        pl = FullCarPlant(tuple(MRDamper("modNVEP", table) for _ in range(4)), p, DT)
        simulate_full_car(pl, flat, 2.0)
        return pl

    def kpis(res):
        a = res["Y"][BODY_OUTPUTS.index("Zdd_b")]
        lo = rm.kpi_filtered_acceleration(a, 1.0 / DT, "low")
        return float(np.sqrt(np.mean(lo**2))), rm.kpi1(a), rm.kpi2(a)

    t_end = 2.0
    scales = full_car_output_scales(simulate_full_car(plant(), road, 3.0)["Y"][:25], Q_SECTION_7_3_2)
    print(f"\nfull car (Table 8.2), 0.02 m step bump at 90 km/h, {t_end} s, dual-rate, Q(7)=1000, R=diag(1,1,1,1)")
    print(
        f"{'case':<26s} {'rmsKPI1':>8s} {'KPI1':>6s} {'KPI2':>6s} {'E J':>7s} {'med ms':>8s} {'p95 ms':>8s} {'RTF':>6s}"
    )
    for name, cur in (("MRPassive soft 0 A", 0.0), ("MRPassive hard 1 A", 1.0)):
        res = simulate_full_car(plant(), road, t_end, constant_current_A=cur)
        r, k1, k2 = kpis(res)
        print(f"{name:<26s} {r:8.4f} {k1:6.3f} {k2:6.3f} {res['energy_J']:7.2f}")
    for n_p in (2, 4, 6, 8, 10):
        c = FullCarNMPC(model, force, F_MAX, scales, FullCarNMPCSettings(n_p=n_p))
        pl = plant()
        t0 = time.perf_counter()
        res = simulate_full_car(pl, road, t_end, controller=c)
        wall = time.perf_counter() - t0
        r, k1, k2 = kpis(res)
        st = res["solve_time_s"] * 1e3
        print(
            f"{'NMPC N_p=' + str(n_p) + ' (' + str(10 * n_p) + ' ms)':<26s} {r:8.4f} {k1:6.3f} "
            f"{k2:6.3f} {res['energy_J']:7.2f} {np.median(st):8.2f} "
            f"{np.percentile(st, 95):8.2f} {t_end / wall:6.2f}",
            flush=True,
        )


def offroad_cases(t_end: float, jit: bool = True) -> None:
    """Off-road NMPC closed loop on dry sand (module docstring): the horizon forms side by side."""
    from mr_cosim.codegen import compile_functions
    from mr_cosim.components.control.nmpc.offroad import OffroadQuarterCarNMPC
    from mr_cosim.components.terrain.implicit_corner import OffroadQuarterCarPlant
    from mr_cosim.datafiles import cached_plut

    table = default_damper_table("modNVEP")
    params = QuarterCarParams()
    plut = cached_plut("dry_sand", progress=False)
    model = discretise_quarter_car(params, DT)
    force = prediction_damper_force("modNVEP", table)
    scales = np.array([0.05, 0.05, 0.05, 0.5, 0.5, 0.5, 5.0])
    print(
        f"\noff-road NMPC (Section 6.6.4), dry sand, slip 0.2, plant from its slip-0 equilibrium, "
        f"dual rate N_p = 10, 40 knots, 5 iterations, {t_end} s"
    )
    print("wall-clock solve times, then the solving thread's CPU time (cpu: without the waits of a loaded machine)")
    print(
        f"{'case':<34s} {'build s':>8s} {'med ms':>8s} {'p95 ms':>8s} {'p99 ms':>8s} {'max ms':>8s} "
        f"{'cpu med':>8s} {'cpu p99':>8s} {'it50':>5s} {'itmx':>4s} {'RTF':>6s} {'mean I':>7s} {'rms Zdd':>8s}"
    )
    cases = [
        ("unrolled, interpreted", "unrolled", "gauss-newton", False),
        ("condensed, interpreted", "condensed", "gauss-newton", False),
    ]
    if jit:
        cases += [
            ("condensed, compiled (cached)", "condensed", "gauss-newton", True),
            ("condensed, compiled, RTI", "condensed", "rti", True),
        ]
    for label, horizon, method, compiled in cases:
        s = NMPCSettings(n_p=10, hold_samples=10, method=method)
        t0 = time.perf_counter()
        c = OffroadQuarterCarNMPC(
            model,
            plut,
            params,
            force,
            F_MAX,
            scales,
            0.2,
            s,
            sr_eq_plant=0.0,
            sr_eq_controller=0.2,
            horizon=horizon,
            compile_functions=compile_functions if compiled else None,
        )
        build = time.perf_counter() - t0
        if compiled and not c.solver.compiled:
            label += " (no compiler: interpreted)"
        plant = OffroadQuarterCarPlant(MRDamper("modNVEP", table, warn_on_clip=False), plut, params, 0.2, DT, sr_eq=0.0)
        solves, cpu, its, currents, zdd, current = [], [], [], [], [], 0.0
        t0 = time.perf_counter()
        for k in range(int(round(t_end / DT))):
            if k % s.hold_samples == 0:
                c0 = time.thread_time()
                res = c.step(plant.nmpc_state(), np.zeros(s.n_samples), 0.2)
                cpu.append((time.thread_time() - c0) * 1e3)
                solves.append(res.solve_time_s * 1e3)
                its.append(res.iterations)
                current = res.current_A
            currents.append(current)
            zdd.append(plant.step(current, 0.0)[1])
        wall = time.perf_counter() - t0
        st = np.array(solves)
        print(
            f"{label:<34s} {build:8.2f} {np.median(st):8.2f} {np.percentile(st, 95):8.2f} "
            f"{np.percentile(st, 99):8.2f} {st.max():8.2f} {np.median(cpu):8.2f} {np.percentile(cpu, 99):8.2f} "
            f"{np.median(its):5.0f} {max(its):4d} "
            f"{t_end / wall:6.3f} {np.mean(currents):7.4f} {np.sqrt(np.mean(np.square(zdd))):8.5f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
