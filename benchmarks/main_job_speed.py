"""Main-job speed: where the time of ``scenarios/offroad_slope.json`` goes, from one run.

Runs the main job (off-road quarter car on dry sand at +4 deg, TyreSoil + SprungBody + MRDamper
under the iterative master, the off-road NMPC at 10 ms) through the orchestrator exactly as
``cosim run`` does, with the compiled stepping loop timing its FMI calls, and the NMPC FMU's
``n_solves``, ``solve_time`` and ``step_time_total`` outputs recorded, then prints:

* wall-clock and stepping real-time factors (simulated / wall time; stepping = the macro-step
  loop only, without FMU loading and initialisation) and the stepping CPU time of this process;
* the NMPC solve time per control step (wall clock inside the FMU, ``solve_time``): median,
  95th and 99th percentile, maximum, and its share of the stepping wall time; the same for the
  solve's CPU time (``solve_cpu_time``, the thread's CPU time: what a solve costs without the
  waits for a core on a loaded machine) against the stepping CPU time;
* the plant time per macro step: the FMI time of all FMUs minus the NMPC FMU's own doStep time,
  per 1 ms macro step (RoadSource, TyreSoil, SprungBody, MRDamper with their iterations and the
  state save/restore of the iterative master);
* interface iterations per macro step, mean and maximum;
* FMI time (inside the FMUs' C functions, as timed by the compiled stepping loop around the
  calls it makes) against master time (stepping wall time minus that FMI time), per macro step.

On a shared, loaded machine wall-clock figures swing by several times between runs (the CPU
time shows how much of the wall time this process actually ran): compare runs made side by side
and quote the load.  ``--out DIR`` also writes the recorded signals (``results.parquet``) and
``summary.json`` for comparisons between runs.

Run: ``python benchmarks/main_job_speed.py [--t-end 20] [--set ctl.codegen=false] [--out DIR]``
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mr_cosim.commands.run import builtin_fmu, kpi_registry  # noqa: E402
from mr_cosim.orchestrator.kpi import compute_kpis  # noqa: E402
from mr_cosim.orchestrator.master import simulate  # noqa: E402
from mr_cosim.orchestrator.runner import prepare  # noqa: E402

SCENARIO = ROOT / "scenarios" / "offroad_slope.json"
EXTRA_SIGNALS = (
    "ctl.n_solves",
    "ctl.solve_time",
    "ctl.solve_cpu_time",
    "ctl.step_time_total",
    "ctl.iterations",
    "ctl.compiled",
)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=None, help="simulated time [s] (default: the scenario's 20 s)")
    ap.add_argument(
        "--set", action="append", default=[], metavar="COMP.PARAM=VALUE", help="scenario override, as cosim run --set"
    )
    ap.add_argument("--scenario", default=str(SCENARIO), help="scenario file (default: the main job)")
    ap.add_argument("--out", default=None, help="folder for results.parquet and summary.json")
    args = ap.parse_args()
    overrides = list(args.set)
    if args.t_end is not None:
        overrides.append(f"stop_time={args.t_end}")
    prep = prepare(args.scenario, overrides, builtin_fmu, kpi_registry())
    sc = prep.scenario
    for sig in EXTRA_SIGNALS:
        if sig not in sc.recording.signals:
            sc.recording.signals.append(sig)
    res = simulate(sc, prep.infos, progress=False, time_fmi_calls=True)
    if not res.complete:
        print(f"run incomplete: {res.error}", file=sys.stderr)
        return 1
    st, df = res.statistics, res.frame
    n_steps = int(round(res.simulated_time_s / sc.step))
    step_wall = float(st["stepping_wall_time_s"])
    fmi = st.get("native_fmi_wall_time_s")
    solves = np.flatnonzero(np.diff(df["ctl.n_solves"].to_numpy(), prepend=0.0) > 0)
    solve_ms = df["ctl.solve_time"].to_numpy()[solves] * 1e3
    solve_cpu_ms = df["ctl.solve_cpu_time"].to_numpy()[solves] * 1e3
    compiled = bool(df["ctl.compiled"].to_numpy()[-1] > 0.5)
    ctl_total = float(df["ctl.step_time_total"].to_numpy()[-1])
    kpis = compute_kpis(df, sc, kpi_registry()) if sc.kpis else {}
    load = os.getloadavg()[0]
    summary = {
        "scenario": str(args.scenario),
        "overrides": overrides,
        "simulated_s": res.simulated_time_s,
        "wall_s": res.wall_time_s,
        "rtf_wall": res.simulated_time_s / res.wall_time_s,
        "stepping_wall_s": step_wall,
        "stepping_cpu_s": float(st["stepping_cpu_time_s"]),
        "rtf_stepping": float(st["stepping_real_time_factor"]),
        "stepping_loop": st.get("stepping_loop"),
        "solves": int(solve_ms.size),
        "solve_ms_median": float(np.median(solve_ms)),
        "solve_ms_p95": float(np.percentile(solve_ms, 95)),
        "solve_ms_p99": float(np.percentile(solve_ms, 99)),
        "solve_ms_max": float(solve_ms.max()),
        "solve_share_of_stepping": float(solve_ms.sum() / 1e3 / step_wall),
        "solve_cpu_ms_median": float(np.median(solve_cpu_ms)),
        "solve_cpu_ms_p95": float(np.percentile(solve_cpu_ms, 95)),
        "solve_cpu_ms_p99": float(np.percentile(solve_cpu_ms, 99)),
        "solve_cpu_ms_max": float(solve_cpu_ms.max()),
        "solve_cpu_share_of_stepping_cpu": float(solve_cpu_ms.sum() / 1e3 / float(st["stepping_cpu_time_s"])),
        "nmpc_compiled": compiled,
        "nmpc_dostep_s": ctl_total,
        "iterations_mean": float(st["iterations_mean"]),
        "iterations_max": int(st["iterations_max"]),
        "nonconverged_steps": int(st.get("nonconverged_steps", 0)),
        "load_average_1min": load,
        "kpis": kpis,
    }
    if fmi is not None:
        summary.update(
            fmi_s=float(fmi),
            fmi_calls=int(st["native_fmi_calls"]),
            plant_us_per_step=(float(fmi) - ctl_total) / n_steps * 1e6,
            master_us_per_step=(step_wall - float(fmi)) / n_steps * 1e6,
            fmi_us_per_step=float(fmi) / n_steps * 1e6,
        )
    s = summary
    print(
        f"{Path(args.scenario).name}: {s['simulated_s']:g} s simulated, 1-min load average {load:.1f} "
        f"on {os.cpu_count()} cores"
    )
    print(f"  wall       {s['wall_s']:8.1f} s   RTF {s['rtf_wall']:6.3f}")
    print(
        f"  stepping   {step_wall:8.1f} s   RTF {s['rtf_stepping']:6.3f}   (CPU {s['stepping_cpu_s']:.1f} s: "
        f"RTF {s['simulated_s'] / s['stepping_cpu_s']:.3f} on CPU time; {s['stepping_loop']} loop)"
    )
    print(
        f"  NMPC solve ({s['solves']} solves) median {s['solve_ms_median']:.2f} ms, p95 {s['solve_ms_p95']:.2f} ms, "
        f"p99 {s['solve_ms_p99']:.2f} ms, max {s['solve_ms_max']:.1f} ms; "
        f"{100 * s['solve_share_of_stepping']:.1f} % of the stepping time ({'compiled C' if compiled else 'interpreted'})"
    )
    print(
        f"  NMPC solve CPU time median {s['solve_cpu_ms_median']:.2f} ms, p95 {s['solve_cpu_ms_p95']:.2f} ms, "
        f"p99 {s['solve_cpu_ms_p99']:.2f} ms, max {s['solve_cpu_ms_max']:.1f} ms; "
        f"{100 * s['solve_cpu_share_of_stepping_cpu']:.1f} % of the stepping CPU time"
    )
    if fmi is not None:
        print(
            f"  plant      {s['plant_us_per_step']:8.1f} us per macro step (FMI time of all FMUs minus "
            f"the NMPC doStep {ctl_total:.2f} s)"
        )
        print(
            f"  FMI time   {s['fmi_us_per_step']:8.1f} us per macro step ({s['fmi_calls'] / n_steps:.1f} calls), "
            f"master {s['master_us_per_step']:.1f} us per macro step"
        )
    else:
        print("  FMI time   not available (the Python stepping loop ran)")
    print(
        f"  interface iterations per macro step: mean {s['iterations_mean']:.2f}, max {s['iterations_max']}, "
        f"non-converged steps {s['nonconverged_steps']}"
    )
    print("  KPIs: " + ", ".join(f"{k} {v:.6g}" for k, v in kpis.items() if isinstance(v, (int, float))))
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        df.to_parquet(out / "results.parquet")
        (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
