"""``cosim reference``: the monolithic reference simulation of a thesis bump test.

Runs :func:`mr_cosim.components.vehicle.reference.simulate_quarter_car` (one ODE, ``solve_ivp`` at tight
tolerances) with a damper model of the shipped default tables, a constant commanded current
and the step or round bump of Eq. 8.1 (or, with ``--profile FILE``, a distance-height road
profile file driven at ``--speed``), and writes into ``--out``:

* ``signals.csv`` — the signals on a 1 ms grid (SI units in the column names),
* ``kpis.json`` — KPI1/KPI2 (Eqs. 6.1-6.2), energy (Eq. 8.2), settling time, RMS/peak and
  ISO 2631-1 W_k metrics (``mr_cosim.components.metrics.ride.ride_kpis``),
* ``metadata.json`` — the resolved settings, solver statistics and versions,
* ``signals.png`` — sprung displacement/acceleration, deflection, damper force.

Everything is written to a temporary folder first and moved into place at the end, so a failed
run leaves no half-written results.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from mr_cosim import __version__

BUMPS = ("step", "round")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from mr_cosim.components.damper.mr_damper import MODEL_NAMES

    p = sub.add_parser(
        "reference",
        help="monolithic reference simulation of a quarter-car bump test (CSV, KPIs, plot)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--out", type=Path, default=Path("results/quarter_bump"), help="output folder (default: %(default)s)"
    )
    p.add_argument(
        "--model",
        choices=MODEL_NAMES,
        default="modNVEP",
        help="damper model (default tables from mr_cosim/data; default: %(default)s)",
    )
    p.add_argument(
        "--current", type=float, default=0.0, help="constant commanded current [A], 0 ... 1.1 (default: %(default)s)"
    )
    p.add_argument("--bump", choices=BUMPS, default="step", help="Eq. 8.1 profile")
    p.add_argument(
        "--profile",
        type=Path,
        default=None,
        metavar="FILE",
        help="drive over a distance-height road profile file (CSV/Parquet, columns distance_m, "
        "height_m) at --speed instead of a bump; e.g. mr_cosim/data/road_profile_iso8608_C.csv",
    )
    p.add_argument("--height", type=float, default=0.02, help="bump height A [m]")
    p.add_argument("--speed", type=float, default=None, help="vehicle speed [m/s] (default: 30 mph = 13.4112 m/s)")
    p.add_argument("--t-end", type=float, default=3.0, help="simulated time [s]")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG plot")
    p.set_defaults(func=run)


def _check(name: str, value: float, lo: float, hi: float) -> None:
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ValueError(f"--{name}: expected a number in [{lo}, {hi}], got {value!r}")


def run(args: argparse.Namespace) -> int:
    import numpy as np
    import pandas as pd

    from mr_cosim.components.metrics.ride import ride_kpis
    from mr_cosim.components.road import profiles as rd
    from mr_cosim.components.vehicle.quarter_car import QuarterCarParams
    from mr_cosim.components.vehicle.reference import MRDamperLaw, simulate_quarter_car
    from mr_cosim.datafiles import DEFAULT_DAMPER_FILE, default_damper_table

    speed = rd.SPEED_30MPH_MPS if args.speed is None else args.speed
    try:
        _check("current", args.current, 0.0, 1.1)
        _check("height", args.height, -0.2, 0.2)
        _check("speed", speed, 0.1, 100.0)
        _check("t-end", args.t_end, 0.5, 60.0)
    except ValueError as exc:
        print(f"cosim reference: {exc}", file=sys.stderr)
        return 2

    road_meta: dict[str, Any]
    if args.profile is not None:
        from mr_cosim.fmus.road_profile_file import ProfileFileError, read_road_profile

        try:
            profile = read_road_profile(args.profile)
        except ProfileFileError as exc:
            print(f"cosim reference: --profile: {exc}", file=sys.stderr)
            return 2
        if speed * args.t_end > profile.end_m:
            print(
                f"cosim reference: --profile: {args.profile.name} ends at {profile.end_m:g} m; "
                f"--t-end {args.t_end:g} s at {speed:g} m/s needs {speed * args.t_end:g} m",
                file=sys.stderr,
            )
            return 2
        road = rd.ProfileAtSpeed(profile, speed)
        breaks = ()
        road_meta = {
            "profile_file": str(args.profile),
            "speed_mps": speed,
            "samples": len(profile.distance_m),
            "length_m": profile.end_m,
        }
    elif args.bump == "step":
        road = rd.StepBump.for_speed(speed, height_m=args.height)
        breaks = (road.start_s, road.end_s)
    else:
        road = rd.RoundBump.for_speed(speed, height_m=args.height)
        breaks = (road.start_s, road.end_s)
    if args.profile is None:
        road_meta = {"bump": args.bump, "height_m": args.height, "speed_mps": speed, **road.__dict__}
    params = QuarterCarParams()
    law = MRDamperLaw(args.model, default_damper_table(args.model))
    t_out = np.round(np.arange(0.0, args.t_end + 5e-13, 1e-3), 12)

    wall = time.perf_counter()
    res = simulate_quarter_car(
        law, current=args.current, road=road, t_end=args.t_end, t_out=t_out, params=params, breakpoints=breaks
    )
    wall = time.perf_counter() - wall

    columns = {
        "t_s": res["t"],
        "Z_r_m": res["Z_r"],
        "Z_s_m": res["Z_s"],
        "Z_us_m": res["Z_us"],
        "Zdot_s_mps": res["Zdot_s"],
        "Zdot_us_mps": res["Zdot_us"],
        "Zdd_s_mps2": res["Zdd_s"],
        "x_rel_m": res["x_rel"],
        "v_rel_mps": res["v_rel"],
        "F_d_N": res["F_d"],
        "i_cmd_A": res["i_cmd"],
        "i_eff_A": res["i_eff"],
        "energy_J": res["energy_J"],
    }
    frame = pd.DataFrame({k: np.asarray(v, dtype=float).reshape(-1) for k, v in columns.items()})
    bad = [c for c in frame.columns if not np.isfinite(frame[c].to_numpy()).all()]
    if bad:
        print(f"cosim reference: non-finite values in {bad}; nothing written", file=sys.stderr)
        return 1
    kpis = ride_kpis(
        frame["t_s"],
        frame["Zdd_s_mps2"],
        z_s_m=frame["Z_s_m"],
        current_A=frame["i_eff_A"],
        x_rel_m=frame["x_rel_m"],
        z_us_m=frame["Z_us_m"],
        z_r_m=frame["Z_r_m"],
        k_t_N_per_m=params.K_t,
        static_tyre_load_N=(params.m_s + params.m_us) * params.g,
        settling_final_value_m=None if args.profile is not None else args.height,
    )
    meta: dict[str, Any] = {
        "job": "monolithic quarter-car reference (mr_cosim.components.vehicle.reference.simulate_quarter_car)",
        "damper_model": args.model,
        "damper_file": str(DEFAULT_DAMPER_FILE.name),
        "current_A": args.current,
        "road": road_meta,
        "t_end_s": args.t_end,
        "vehicle": params.__dict__,
        "wall_time_s": wall,
        "real_time_factor": args.t_end / wall if wall > 0 else None,
        "versions": {
            "mr-cosim": __version__,
            "python": platform.python_version(),
            "numpy": np.__version__,
            "pandas": pd.__version__,
        },
    }

    out: Path = args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".reference-", dir=out.parent))
    try:
        frame.to_csv(tmp / "signals.csv", index=False, float_format="%.10g")
        # JSON has no inf/NaN: a never-settling response is written as null.
        finite = {k: (v if math.isfinite(v) else None) for k, v in kpis.items()}
        (tmp / "kpis.json").write_text(json.dumps(finite, indent=2, allow_nan=False) + "\n")
        (tmp / "metadata.json").write_text(json.dumps(meta, indent=2, default=str) + "\n")
        if not args.no_plot:
            what = (
                f"profile {args.profile.name}"
                if args.profile is not None
                else f"{args.bump} bump {args.height * 1000:g} mm"
            )
            _plot(frame, tmp / "signals.png", f"{args.model}, {args.current:g} A, {what} at {speed:.2f} m/s")
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    print(
        f"wrote {out}/ (signals.csv, kpis.json, metadata.json"
        f"{'' if args.no_plot else ', signals.png'}) in {wall:.2f} s wall"
    )
    for key in ("kpi1", "kpi2", "acc_rms_mps2", "settling_time_s", "energy_J"):
        if key in kpis:
            print(f"  {key:16s} {kpis[key]:.4g}")
    return 0


def _plot(frame: Any, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = frame["t_s"]
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    axes[0].plot(t, frame["Z_r_m"] * 1e3, label="road $Z_r$")
    axes[0].plot(t, frame["Z_s_m"] * 1e3, label="sprung $Z_s$")
    axes[0].plot(t, frame["Z_us_m"] * 1e3, label="unsprung $Z_{us}$")
    axes[0].set_ylabel("displacement [mm]")
    axes[0].legend(loc="best", fontsize=8)
    axes[1].plot(t, frame["Zdd_s_mps2"])
    axes[1].set_ylabel(r"$\ddot Z_s$ [m/s$^2$]")
    axes[2].plot(t, frame["x_rel_m"] * 1e3)
    axes[2].set_ylabel("deflection [mm]")
    axes[3].plot(t, frame["F_d_N"])
    axes[3].set_ylabel("$F_d$ [N]")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
