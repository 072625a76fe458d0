"""P-LUT accuracy against cold bisection, one sinkage root rule for both (thesis Section 5.5.1).

For seeded random (load, slip) points over the whole thesis grid of dry sand and Upland sandy loam
(a quarter of the loam points in its braking region sr < -3.5, F_z 3-7 kN, where W(z) has up to three
roots), prints the largest |F_x(P-LUT) - F_x(bisection)|: the P-LUT online path at its 0.1 N load
tolerance (table sinkage, force model, seeded fallback checked against the first-root rule) against
a cold-start bisection at 1e-3 N (the first root met as the wheel sinks from the surface). Exit code 1
if the largest difference exceeds the 1 N target.

Usage: ``python benchmarks/plut_accuracy.py [--points 1000] [--seed 16]`` (the tables come from the
user cache, generated on first use, 1-3 min per soil on 2 cores).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from mr_cosim.components.terrain.plut import DEFAULT_SLIPS, THESIS_LOADS_N
from mr_cosim.components.terrain.sinkage import OVER_CAPACITY, STATUS_NAMES, static_sinkage_scalar
from mr_cosim.datafiles import cached_plut

TARGET_N = 1.0
SOIL_NAMES = ("dry_sand", "upland_sandy_loam")


def points(rng: np.random.Generator, n: int, braking_share: float) -> tuple[np.ndarray, np.ndarray]:
    """n (load, slip) points: uniform over the grid, ``braking_share`` of them in the loam braking region."""
    nb = int(round(braking_share * n))
    F = np.concatenate([rng.uniform(THESIS_LOADS_N[0], THESIS_LOADS_N[-1], n - nb), rng.uniform(3000.0, 7000.0, nb)])
    s = np.concatenate([rng.uniform(DEFAULT_SLIPS[0], DEFAULT_SLIPS[-1], n - nb), rng.uniform(-5.0, -3.5, nb)])
    return F, s


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=1000, help="random points per soil (default 1000)")
    ap.add_argument("--seed", type=int, default=16)
    args = ap.parse_args(argv)
    worst_all = 0.0
    for k, name in enumerate(SOIL_NAMES):
        plut = cached_plut(name, progress=True)
        model = plut.model
        rng = np.random.default_rng(args.seed + k)
        F, s = points(rng, args.points, 0.25 if name == "upland_sandy_loam" else 0.0)
        f0 = plut.fallback_count
        d = np.empty(F.size)
        t_lut = t_bis = 0.0
        over = 0
        for i, (Fi, si) in enumerate(zip(F.tolist(), s.tolist())):
            t0 = time.process_time()
            ws = plut.evaluate_scalar(Fi, si)
            t1 = time.process_time()
            z, _, _, status = static_sinkage_scalar(model, Fi, si, tol_N=1e-3)
            fx_ref = model.forces_scalar(z, si)[1]
            t2 = time.process_time()
            t_lut += t1 - t0
            t_bis += t2 - t1
            over += status == OVER_CAPACITY
            d[i] = abs(ws.Fx_N - fx_ref)
        brk = s < -3.5
        worst = float(d.max())
        worst_all = max(worst_all, worst)
        i = int(np.argmax(d))
        print(
            f"{name}: {F.size} points (seed {args.seed + k}), max |dF_x| = {worst:.3g} N at F_z = {F[i]:.1f} N, "
            f"sr = {s[i]:.3f}; median {np.median(d):.2g} N; braking sr < -3.5: {int(brk.sum())} points, "
            f"max {float(d[brk].max()) if brk.any() else 0.0:.3g} N; {STATUS_NAMES[OVER_CAPACITY]} {over}; "
            f"fallbacks {plut.fallback_count - f0} ({100.0 * (plut.fallback_count - f0) / F.size:.1f} %); "
            f"CPU per point: P-LUT {1e6 * t_lut / F.size:.0f} us, bisection {1e6 * t_bis / F.size:.0f} us"
        )
    ok = worst_all <= TARGET_N
    print(f"max |dF_x| over both soils {worst_all:.3g} N: {'within' if ok else 'ABOVE'} the {TARGET_N:g} N target")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
