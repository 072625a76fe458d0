"""Tyre-soil speed: cold-start bisection vs P-LUT vs plain LUT (thesis Section 5.5, Appendix D).

Prints, side by side in one run:

* time per single-wheel force evaluation with cold-start bisection at 0.1 N (Appendix D), with
  the P-LUT (table sinkage -> force model -> fallback if |W - F_z| > 0.1 N) and with the plain
  LUT of F_x (Section 5.5.2), and their ratios (the thesis reports bisection 16-25x slower than
  the P-LUT);
* the same for a batch of wheels (vectorised numpy);
* the P-LUT's sinkage and drawbar-pull errors against bisection at 1e-4 N, and its fallback rate;
* the per-call cost of scipy's RegularGridInterpolator vs the hand-coded bilinear lookup;
* P-LUT generation time on the thesis grid, in this process and over all cores.

Usage: ``python benchmarks/tyre_soil_speed.py [--soil dry_sand] [--quick]``
(``--quick`` generates a 3-6 kN slice of the grid instead of the full 268 x 600 thesis grid).
"""

from __future__ import annotations

import argparse
import os
import time
import timeit

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from mr_cosim.components.terrain.plut import THESIS_LOADS_N, THESIS_SLIPS, ForceLUT, generate_plut
from mr_cosim.components.terrain.sinkage import static_sinkage, static_sinkage_scalar
from mr_cosim.components.terrain.soil import SOILS

ONLINE_TOL_N = 0.1


def per_call_us(fn, args_list, repeat: int = 3) -> float:
    """Best-of-``repeat`` mean CPU time per call [us] over ``args_list``.

    CPU time of this process (``time.process_time``), so that other jobs on a shared machine do
    not inflate the numbers; on an idle machine it equals the wall time of these single-threaded
    calls.
    """
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        for a in args_list:
            fn(*a)
        best = min(best, (time.process_time() - t0) / len(args_list))
    return best * 1e6


class CountingModel:
    """Counts force-model evaluations of a RigidWheelModel (wraps ``forces_scalar``)."""

    def __init__(self, model) -> None:
        self.n = 0
        inner = model.forces_scalar

        def counted(z, sr):
            self.n += 1
            return inner(z, sr)

        object.__setattr__(model, "forces_scalar", counted)
        self._model, self._inner = model, inner

    def restore(self) -> None:
        object.__delattr__(self._model, "forces_scalar")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--soil", default="dry_sand", choices=sorted(SOILS))
    ap.add_argument("--quick", action="store_true", help="generate only a 3-6 kN slice of the grid")
    ap.add_argument("--n", type=int, default=300, help="random (F_z, sr) samples for the timings")
    args = ap.parse_args()
    soil = SOILS[args.soil]
    cores = os.cpu_count() or 1
    print(
        f"tyre-soil speed benchmark: soil {soil.name}, wheel R_u = 0.4 m, b = 0.2 m, {cores} cores, "
        f"load average {os.getloadavg()[0]:.1f}"
    )

    loads = THESIS_LOADS_N if not args.quick else THESIS_LOADS_N[(THESIS_LOADS_N >= 2900) & (THESIS_LOADS_N <= 7100)]
    slips = THESIS_SLIPS
    t0 = time.perf_counter()
    P = generate_plut(soil, loads_N=loads, slips=slips, tol_N=1e-3, workers=cores, progress=True)
    t_par = time.perf_counter() - t0
    sub = loads[::6]
    t0 = time.perf_counter()
    generate_plut(soil, loads_N=sub, slips=slips, tol_N=1e-3, workers=1, progress=False)
    t_ser_sub = time.perf_counter() - t0
    t0 = time.perf_counter()
    generate_plut(soil, loads_N=sub, slips=slips, tol_N=1e-3, workers=cores, progress=False)
    t_par_sub = time.perf_counter() - t0
    n_cells = loads.size * slips.size
    print(
        f"\nP-LUT generation (tol 0.001 N): {loads.size} loads x {slips.size} slips = {n_cells} cells in "
        f"{t_par:.1f} s with {cores} processes ({n_cells / t_par:.0f} cells/s); status counts "
        f"{np.bincount(P.status.ravel(), minlength=4).tolist()} (converged, lift-off, over-capacity, not-converged)"
    )
    print(
        f"  subset {sub.size * slips.size} cells: in-process vectorised {t_ser_sub:.2f} s, "
        f"{cores} processes {t_par_sub:.2f} s -> speed-up {t_ser_sub / t_par_sub:.2f}x"
    )
    lut = ForceLUT.from_plut(P)
    model = P.model

    rng = np.random.default_rng(2021)
    F = rng.uniform(3000.0, 7000.0, args.n)
    s = rng.uniform(-0.8, 0.8, args.n)
    pairs = list(zip(F.tolist(), s.tolist()))

    def bisect_cold(f: float, sr: float):
        z, *_ = static_sinkage_scalar(model, f, sr, tol_N=ONLINE_TOL_N)
        return model.forces_scalar(z, sr)

    def bisect_cold_vec_solver(f: float, sr: float):
        sol = static_sinkage(model, f, sr, tol_N=ONLINE_TOL_N)
        return model.forces_scalar(float(sol.z_m), sr)

    P.fallback_count = 0
    t_bis = per_call_us(bisect_cold, pairs)
    t_bis_vec = per_call_us(bisect_cold_vec_solver, pairs[: max(args.n // 3, 10)])
    P.fallback_count = 0
    t_plut = per_call_us(lambda f, sr: P.evaluate_scalar(f, sr, ONLINE_TOL_N), pairs)
    fallback_rate = P.fallback_count / (3 * len(pairs))
    t_lut = per_call_us(lut.fx_scalar, pairs)
    t_lookup = per_call_us(P.sinkage_scalar, pairs)
    rgi = RegularGridInterpolator((P.loads_N, P.slips), P.z_m, method="linear", bounds_error=False, fill_value=None)
    t_rgi = per_call_us(lambda f, sr: rgi((f, sr)), pairs[:100])
    evals = np.mean([static_sinkage_scalar(model, f, sr, tol_N=ONLINE_TOL_N)[2] for f, sr in pairs])
    counter = CountingModel(model)
    for f, sr in pairs:
        P.evaluate_scalar(f, sr, ONLINE_TOL_N)
    plut_evals = counter.n / len(pairs)
    counter.restore()
    hits = [(f, sr) for f, sr in pairs if not P.evaluate_scalar(f, sr, ONLINE_TOL_N).fallback]
    t_plut_hit = per_call_us(lambda f, sr: P.evaluate_scalar(f, sr, ONLINE_TOL_N), hits)
    t_model = per_call_us(model.forces_scalar, [(0.11, sr) for _, sr in pairs])

    print(f"\nSingle wheel, {len(pairs)} random (F_z in 3-7 kN, sr in +/-0.8), tolerance {ONLINE_TOL_N} N:")
    print(f"  {'method':46s} {'us/call':>10s} {'vs P-LUT':>9s}")
    rows = [
        ("cold-start bisection (1 mm, scalar floats)", t_bis),
        ("cold-start bisection (vectorised solver, n=1)", t_bis_vec),
        ("P-LUT (lookup + force model + check)", t_plut),
        ("plain LUT of F_x (lookup only)", t_lut),
    ]
    for name, t in rows:
        print(f"  {name:46s} {t:10.1f} {t / t_plut:9.2f}x")
    print(f"  {'P-LUT, table hits only (no fallback)':46s} {t_plut_hit:10.1f} {t_plut_hit / t_plut:9.2f}x")
    print(f"  {'one force-model evaluation':46s} {t_model:10.1f} {t_model / t_plut:9.2f}x")
    print(
        f"  bisection / P-LUT = {t_bis / t_plut:.1f}x (thesis: 16-25x); force-model evaluations per call: "
        f"bisection {evals:.1f}, P-LUT {plut_evals:.2f} (ratio {evals / plut_evals:.1f}x)"
    )
    print(
        f"  P-LUT / plain LUT = {t_plut / t_lut:.1f}x; P-LUT fallback rate {100 * fallback_rate:.1f} % at {ONLINE_TOL_N} N"
    )
    print(
        f"  per-wheel P-LUT path {t_plut:.1f} us mean ({t_plut_hit:.1f} us without fallback) = "
        f"{t_plut / 1000 * 100:.1f} % of the 1 ms plant step (target <= 50 us)"
    )
    print(
        f"  sinkage lookup: hand-coded bisect+bilinear {t_lookup:.2f} us vs scipy RegularGridInterpolator "
        f"{t_rgi:.1f} us per call ({t_rgi / t_lookup:.0f}x)"
    )

    # batch of wheels (vectorised over the batch)
    nb = 2000
    Fb = rng.uniform(3000.0, 7000.0, nb)
    sb = rng.uniform(-0.8, 0.8, nb)

    def batch_bisection() -> None:
        sol = static_sinkage(model, Fb, sb, tol_N=ONLINE_TOL_N)
        model.forces(sol.z_m, sb)

    cpu = dict(timer=time.process_time, number=1)
    tb_bis = min(timeit.repeat(batch_bisection, repeat=2, **cpu)) / nb * 1e6
    tb_plut = min(timeit.repeat(lambda: P.evaluate(Fb, sb, ONLINE_TOL_N), repeat=3, **cpu)) / nb * 1e6
    tb_lut = min(timeit.repeat(lambda: lut.fx(Fb, sb), repeat=3, **cpu)) / nb * 1e6
    print(
        f"\nBatch of {nb} wheels (numpy over the batch, CPU time): bisection {tb_bis:.2f} us/wheel, P-LUT {tb_plut:.2f}, "
        f"LUT {tb_lut:.3f} -> bisection / P-LUT = {tb_bis / tb_plut:.1f}x, P-LUT / LUT = {tb_plut / tb_lut:.1f}x"
    )

    # accuracy against bisection at 1e-4 N
    ref = static_sinkage(model, Fb, sb, tol_N=1e-4)
    fx_ref = model.forces(ref.z_m, sb).Fx_N
    z_tab = P.sinkage(Fb, sb)
    fx_tab = model.forces(z_tab, sb).Fx_N
    ev = P.evaluate(Fb, sb, ONLINE_TOL_N)
    res_tab = model.vertical_reaction(z_tab, sb) - Fb
    fx_lut = lut.fx(Fb, sb)
    scale = np.max(np.abs(fx_ref))
    print(f"\nAccuracy vs bisection at 1e-4 N ({nb} random points, 3-7 kN, sr +/-0.8):")
    print(f"  {'':34s} {'max |dz| [um]':>14s} {'max |dF_x| [N]':>15s} {'max |W-F_z| [N]':>16s}")
    print(
        f"  {'P-LUT table sinkage (no fallback)':34s} {1e6 * np.max(np.abs(z_tab - ref.z_m)):14.3f} "
        f"{np.max(np.abs(fx_tab - fx_ref)):15.4f} {np.max(np.abs(res_tab)):16.4f}"
    )
    print(
        f"  {'P-LUT with fallback at 0.1 N':34s} {1e6 * np.max(np.abs(ev.z_m - ref.z_m)):14.3f} "
        f"{np.max(np.abs(ev.Fx_N - fx_ref)):15.4f} {np.max(np.abs(ev.residual_N)):16.4f}"
    )
    print(
        f"  {'plain LUT of F_x':34s} {1e6 * np.max(np.abs(lut.sinkage(Fb, sb) - ref.z_m)):14.3f} "
        f"{np.max(np.abs(fx_lut - fx_ref)):15.4f} {'-':>16s}"
    )
    print(f"  (F_x full scale {scale:.0f} N; P-LUT fallback fired on {int(ev.fallback.sum())} of {nb})")


if __name__ == "__main__":
    main()
