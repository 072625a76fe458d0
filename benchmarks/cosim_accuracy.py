"""Co-simulation accuracy: sprung-mass acceleration vs the monolithic reference.

The on-road quarter car of ``scenarios/quarter_car_bump.json`` (RoadSource, Wheel, SprungBody,
MRDamper FMUs; the damper's default model) is run with Jacobi, Gauss–Seidel and the iterative
scheme at plant steps of 1, 0.5 and 0.1 ms, with a constant 0 A, a constant 1.1 A and a current
switching between 0 and 1.1 A every 10 ms (a square-wave FMU built here with pythonfmu, stepped
at 10 ms: the dual-rate controller path).  The reference is
:func:`mr_cosim.components.vehicle.reference.simulate_quarter_car` (solve_ivp, rtol 1e-10) with the same road,
damper table and current.

Printed per case: ``e_rms`` = RMS(Zdd_s - Zdd_s,ref) / RMS(Zdd_s,ref) on the 1 ms grid, and
``e_RMS`` = |RMS(Zdd_s) - RMS(Zdd_s,ref)| / RMS(Zdd_s,ref) (the error of the ride KPI input);
``diverged`` when the run stopped on a non-finite output or the error exceeds 100 %.

Run: ``python benchmarks/cosim_accuracy.py [--t-end 1.5] [--steps 1e-3,5e-4,1e-4]``
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mr_cosim.commands.run import builtin_fmu  # noqa: E402
from mr_cosim.components.road.profiles import StepBump  # noqa: E402
from mr_cosim.components.vehicle import reference as ref  # noqa: E402
from mr_cosim.datafiles import default_damper_table  # noqa: E402
from mr_cosim.orchestrator.checks import check_scenario, load_component_infos  # noqa: E402
from mr_cosim.orchestrator.master import simulate  # noqa: E402
from mr_cosim.orchestrator.scenario import scenario_from_dict  # noqa: E402

SCENARIO = ROOT / "scenarios" / "quarter_car_bump.json"
SWITCH_PERIOD_S = 0.01
I_HIGH_A = 1.1

SQUARE_WAVE_FMU = textwrap.dedent('''
    """Current command switching between low and high every `period` seconds (sampled)."""
    import math
    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


    class CurrentSquareWave(Fmi2Slave):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.low = 0.0
            self.high = 1.1
            self.period = 0.01
            self.I = 0.0
            for n in ("low", "high", "period"):
                self.register_variable(Real(n, causality=Fmi2Causality.parameter,
                                            variability=Fmi2Variability.tunable))
            self.register_variable(Real("I", causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.discrete))

        def _level(self, t):
            k = int(math.floor(t / self.period + 1e-9))
            return self.high if k % 2 else self.low

        def exit_initialization_mode(self):
            self.I = self._level(0.0)

        def do_step(self, current_time, step_size):
            self.I = self._level(current_time)
            return True
''')


def square_wave(t: float) -> float:
    k = int(math.floor(t / SWITCH_PERIOD_S + 1e-9))
    return I_HIGH_A if k % 2 else 0.0


def build_square_wave(tmp: Path) -> Path:
    from pythonfmu import FmuBuilder

    script = tmp / "CurrentSquareWave.py"
    script.write_text(SQUARE_WAVE_FMU)
    return Path(FmuBuilder.build_FMU(script, dest=tmp, canGetAndSetFMUstate=True))


def scenario_dict(algorithm: str, step: float, current: str, t_end: float, wave_fmu: Path) -> dict:
    data = json.loads(SCENARIO.read_text())
    data["stop_time"] = t_end
    data["step"] = step
    data["recording"] = {"signals": ["body.Zdd_s", "body.Z_s", "damper.I_eff"], "interval": 1e-3}
    data["kpis"] = []
    data["plots"] = []
    if algorithm != "iterative":
        data["algorithm"] = {"name": algorithm}
    if current == "switching":
        data["components"]["current"] = {
            "fmu": str(wave_fmu),
            "step": SWITCH_PERIOD_S,
            "parameters": {"low": 0.0, "high": I_HIGH_A, "period": SWITCH_PERIOD_S},
        }
        data["components"]["damper"]["parameters"].pop("I_cmd", None)
        data["connections"].append({"from": "current.I", "to": "damper.I_cmd"})
    else:
        data["components"]["damper"]["parameters"]["I_cmd"] = float(current)
    return data


def reference_run(current: str, t_end: float, model: str) -> dict:
    params = json.loads(SCENARIO.read_text())["components"]["road"]["parameters"]
    road = StepBump.for_speed(params["speed"], height_m=params["height"], start_s=params["start"])
    law = ref.MRDamperLaw(model, default_damper_table(model))
    t = np.round(np.arange(0.0, t_end + 5e-4, 1e-3), 9)
    if current == "switching":
        brk = list(np.arange(SWITCH_PERIOD_S, t_end, SWITCH_PERIOD_S))
        return ref.simulate_quarter_car(law, square_wave, road, t_end=t_end, t_out=t, breakpoints=brk)
    return ref.simulate_quarter_car(law, float(current), road, t_end=t_end, t_out=t)


def errors(frame, reference: dict) -> tuple[float, float]:
    a = frame["body.Zdd_s"].to_numpy()
    a_ref = np.asarray(reference["Zdd_s"])[: len(a)]
    if len(a) < len(reference["Zdd_s"]) or not np.all(np.isfinite(a)):
        return math.inf, math.inf
    rms_ref = float(np.sqrt(np.mean(a_ref**2)))
    e_rms = float(np.sqrt(np.mean((a - a_ref) ** 2))) / rms_ref
    e_RMS = abs(float(np.sqrt(np.mean(a**2))) - rms_ref) / rms_ref
    return e_rms, e_RMS


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--t-end", type=float, default=1.5, help="simulated time [s] (bump at 0.4 s)")
    ap.add_argument("--steps", default="1e-3,5e-4,1e-4", help="plant steps [s], comma separated")
    ap.add_argument("--algorithms", default="jacobi,gauss_seidel,iterative")
    ap.add_argument("--currents", default="0,1.1,switching")
    ap.add_argument("--json", type=Path, default=None, help="also write the table as JSON")
    args = ap.parse_args(argv)
    steps = [float(s) for s in args.steps.split(",")]
    algorithms = args.algorithms.split(",")
    currents = args.currents.split(",")
    model = json.loads(SCENARIO.read_text())["components"]["damper"]["parameters"].get("model", "modNVEP")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        wave = build_square_wave(Path(tmp))
        infos_cache: dict = {}
        for current in currents:
            t0 = time.perf_counter()
            reference = reference_run(current, args.t_end, model)
            print(f"# reference ({model}, current {current}) in {time.perf_counter() - t0:.1f} s", flush=True)
            for step in steps:
                for alg in algorithms:
                    scenario = scenario_from_dict(scenario_dict(alg, step, current, args.t_end, wave), SCENARIO)
                    key = tuple(sorted(scenario.components))
                    if key not in infos_cache:
                        infos_cache[key] = load_component_infos(scenario, SCENARIO, builtin_fmu)
                    infos = infos_cache[key]
                    check_scenario(scenario, infos, SCENARIO)
                    r = simulate(scenario, infos, progress=False)
                    e1, e2 = errors(r.frame, reference) if r.complete else (math.inf, math.inf)
                    row = {
                        "current": current,
                        "step_ms": step * 1e3,
                        "algorithm": alg,
                        "e_rms": e1,
                        "e_RMS": e2,
                        "iterations_mean": r.statistics.get("iterations_mean"),
                        "nonconverged": r.statistics.get("nonconverged_steps"),
                        "wall_s": r.wall_time_s,
                        "complete": r.complete,
                    }
                    rows.append(row)
                    print(
                        f"{current:>9} A  h={step * 1e3:5.2f} ms  {alg:13s} "
                        f"e_rms={_pct(e1)}  e_RMS={_pct(e2)}  iters={row['iterations_mean']:.2f}  "
                        f"wall={r.wall_time_s:5.1f} s",
                        flush=True,
                    )
    print()
    print_table(rows, steps, algorithms, currents)
    default = json.loads(SCENARIO.read_text())["algorithm"]["name"]
    worst = max(r["e_rms"] for r in rows if r["algorithm"] == default and r["step_ms"] == 1.0) if rows else math.inf
    print(
        f"\nscenario default ({default}) at 1 ms: worst e_rms = {_pct(worst)} (target <= 1 %): "
        f"{'PASS' if worst <= 0.01 else 'FAIL'}"
    )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1, default=str))
    return 0


def _pct(x: float) -> str:
    if not math.isfinite(x) or x > 1.0:
        return " diverged"
    return f"{100 * x:8.4f}%"


def print_table(rows: list[dict], steps: list[float], algorithms: list[str], currents: list[str]) -> None:
    head = "current   step    " + "".join(f"{a:>22s}" for a in algorithms)
    print("sprung acceleration error e_rms (RMS of the difference / RMS of the reference)")
    print(head)
    for c in currents:
        for s in steps:
            cells = []
            for a in algorithms:
                m = [r for r in rows if r["current"] == c and r["step_ms"] == s * 1e3 and r["algorithm"] == a]
                cells.append(f"{_pct(m[0]['e_rms']) if m else '-':>22s}")
            print(f"{c:>9s} {s * 1e3:5.2f} ms" + "".join(cells))


if __name__ == "__main__":
    sys.exit(main())
