"""Measured-road accuracy: the shipped ``scenarios/quarter_car_measured_road.json`` (RoadSource on
the example profile file, Wheel, SprungBody, MRDamper; iterative scheme at 1 ms) against the
monolithic reference :func:`mr_cosim.components.vehicle.reference.simulate_quarter_car` fed the same profile
(``mr_cosim.components.road.profiles.ProfileAtSpeed(MeasuredProfile)``, solve_ivp LSODA at ``--rtol``).

Printed per damper current: the relative RMS error RMS(x - x_ref) / RMS(x_ref) of Zdd_s, Z_s and
Z_us on the 1 ms grid, the largest road-height difference [m], the mean interface iterations,
and both wall times (shared machine: only their ratio side by side means something).

Run: ``python benchmarks/measured_road_accuracy.py [--t-end 1.0] [--currents 0,1.1] [--rtol 1e-7]``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mr_cosim.commands.run import builtin_fmu, kpi_registry  # noqa: E402
from mr_cosim.components.road.profiles import ProfileAtSpeed  # noqa: E402
from mr_cosim.components.vehicle import reference as ref  # noqa: E402
from mr_cosim.datafiles import default_damper_table  # noqa: E402
from mr_cosim.fmus.road_profile_file import read_road_profile  # noqa: E402
from mr_cosim.orchestrator.runner import prepare, run_prepared  # noqa: E402

SCENARIO = ROOT / "scenarios" / "quarter_car_measured_road.json"
PROFILE = ROOT / "mr_cosim" / "data" / "road_profile_iso8608_C.csv"
SPEED = 13.4112
MODEL = "modNVEP"


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2) / np.mean(b**2)))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--currents", default="0,1.1")
    ap.add_argument("--rtol", type=float, default=1e-7)
    args = ap.parse_args()
    t = np.round(np.arange(0.0, args.t_end + 5e-4, 1e-3), 9)
    road = ProfileAtSpeed(read_road_profile(PROFILE), SPEED)
    print(
        f"{'I [A]':>6} {'e Zdd_s':>9} {'e Z_s':>9} {'e Z_us':>9} {'max|dZ_r|':>10} {'iter':>5} "
        f"{'ref s':>7} {'cosim s':>8}"
    )
    for current in (float(c) for c in args.currents.split(",")):
        w0 = time.perf_counter()
        res = ref.simulate_quarter_car(
            ref.MRDamperLaw(MODEL, default_damper_table(MODEL)),
            current,
            road,
            t_end=args.t_end,
            t_out=t,
            rtol=args.rtol,
            atol=1e-10,
        )
        w1 = time.perf_counter()
        prep = prepare(SCENARIO, [f"stop_time={args.t_end}", f"damper.I_cmd={current}"], builtin_fmu, kpi_registry())
        r, _ = run_prepared(prep, None, progress=False)
        w2 = time.perf_counter()
        if not r.complete:
            print(f"{current:6.2f} run failed: {r.error}")
            continue
        f = r.frame
        print(
            f"{current:6.2f} {_rel(f['body.Zdd_s'].to_numpy(), res['Zdd_s']):9.2e} "
            f"{_rel(f['body.Z_s'].to_numpy(), res['Z_s']):9.2e} {_rel(f['wheel.Z_us'].to_numpy(), res['Z_us']):9.2e} "
            f"{float(np.max(np.abs(f['road.Z_r'].to_numpy() - res['Z_r']))):10.1e} "
            f"{r.statistics['iterations_mean']:5.2f} {w1 - w0:7.1f} {w2 - w1:8.1f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
