"""Orchestrator speed: ours vs libcosim on the same FMUs, master overhead, real-time factor.

The on-road quarter car (``scenarios/quarter_car_bump.json``: RoadSource, Wheel, SprungBody,
MRDamper; 1 ms; ``--t-end`` s) is run, and the 5-FMU configuration of the issue: the same
scenario plus the passive quarter-car controller FMU (``QuarterCarController``, mode
``passive_soft`` = 0 A, the scenarios' controller wiring) stepped every 10 ms and driving the
damper current (``--fmus 4``, ``5`` or ``both``, the default).  Each is run

* by our master with Jacobi (the algorithm libcosim implements), Gauss–Seidel and the
  scenario default, and
* by libcosim (libcosimpy, the package exported with ``cosim export --ssp``, its fixed-step
  algorithm), recording the same two signals every step with a time-series observer.

Times are CPU times of this process (``time.process_time``, all threads, so libcosim's worker
threads count too): on a shared, loaded machine wall times swing by 2-3x while CPU times swing
less (though up to 2x between runs minutes apart here, so compare the ratios of one run and
rerun for a range); wall times are printed as well.  Master overhead per macro step = (stepping CPU time −
CPU time inside the FMUs' C functions) / steps; the FMI time is measured by wrapping each raw
fmi2DoStep/fmi2Set*/fmi2Get*/state call with ``process_time`` in a separate instrumented run
(the wrapper's own cost, calibrated on a no-op, is removed; the ctypes argument conversion
stays inside the FMI time).  In situ the wrapper costs more than on the no-op (measured 2-3 us
against 0.7-1.1 us per call), so that figure over-states the master time of algorithms making
many FMI calls; the last three columns repeat it with the wrapper cost measured in situ (one
more run per case with every FMI call wrapped twice: outer minus inner timer = the inner
wrapper's cost) less the part of it inside its own timing window (from the no-op), which the
FMI time already holds.  The calibrated "master" column subtracts the in-window part of the
wrapper twice (it is in the raw FMI total and again in the calibrated cost added to it), so it
under-states the master time by (calls per step) x (in-window part), about 21 x 0.5 us for the
iterative default; it is kept for comparison with earlier runs, and the last two columns repeat it
with that part subtracted once.  The in-situ columns use the right split but a wrapper cost from a
different (nested) run.  All numbers come from one invocation and are
printed side by side.  Each figure is the best of ``--repeat`` runs, with Python's cyclic
garbage collector paused during the timed part of every run (ours and libcosim's alike), so
collection pauses caused by the Python FMUs' garbage are attributed to neither master.
Both masters run with the BLAS thread pool limited to one thread (ours in
``mr_cosim.orchestrator.master.simulate``, libcosim's here), since the Python FMUs' idle OpenBLAS workers
otherwise spin on the other core and add their CPU time to whichever master is running.

Each case runs with both stepping loops: the compiled loop (``orchestrator/native_loop.py``, the
default) and the Python loop (``native=False``); their results are bit-identical
(tests/test_native_loop.py).  For the compiled loop the FMI time is measured inside the kernel
(CLOCK_MONOTONIC around each FMI call it makes, ~40 ns per reading) plus the Python-side FMI calls
of the group steps it hands back to Python (wrapped as above, with ``perf_counter``); its master
time is the stepping *wall* time minus that FMI wall time, which charges the timer readings outside
the windows to the master (conservative).  The wrapped Python-side total also holds the few FMI
calls of the initialisation before the stepping loop (a few dozen calls, about 0.01 us per macro
step of a 5 s run), which slightly under-state the master time of both loops.

Run: ``python benchmarks/orchestrator_speed.py [--t-end 5]``
"""

from __future__ import annotations

import argparse
import gc
import json
import sys
import tempfile
import time
from pathlib import Path

from threadpoolctl import threadpool_limits

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mr_cosim.commands.run import builtin_fmu  # noqa: E402
from mr_cosim.orchestrator.checks import check_scenario, load_component_infos  # noqa: E402
from mr_cosim.orchestrator.master import simulate  # noqa: E402
from mr_cosim.orchestrator.scenario import scenario_from_dict  # noqa: E402
from mr_cosim.orchestrator.ssp import export_ssp  # noqa: E402

SCENARIO = ROOT / "scenarios" / "quarter_car_bump.json"
WRAPPER_COST_S = 0.0
#: the part of the wrapper's cost inside its own timing window (counted as FMI time), from a no-op
WRAPPER_INSIDE_S = 0.0


#: The passive controller FMU of the 5-FMU configuration and its wiring (as in
#: scenarios/controllers/quarter_car_passive_soft.json).
CONTROLLER = {"fmu": "QuarterCarController", "step": 0.01, "parameters": {"mode": "passive_soft"}}
CONTROLLER_CONNECTIONS = [
    ("body.Zdd_s", "ctl.Zdd_s"),
    ("body.Zdot_s", "ctl.Zdot_s"),
    ("wheel.Zdot_us", "ctl.Zdot_us"),
    ("body.x_rel", "ctl.x_rel"),
    ("body.v_rel", "ctl.v_rel"),
    ("ctl.I_cmd", "damper.I_cmd"),
]


def scenario(algorithm: dict | None, t_end: float, controller: bool = False):
    data = json.loads(SCENARIO.read_text())
    if controller:
        data["components"]["ctl"] = CONTROLLER
        data["components"]["damper"]["parameters"].pop("I_cmd", None)
        data["connections"] += [{"from": a, "to": b} for a, b in CONTROLLER_CONNECTIONS]
    data["stop_time"] = t_end
    data["kpis"], data["plots"] = [], []
    data["recording"] = {"signals": ["body.Zdd_s", "body.Z_s"]}
    if algorithm is not None:
        data["algorithm"] = algorithm
    return scenario_from_dict(data, SCENARIO)


class FmiTimer:
    """Wraps the raw ctypes FMI functions of every instance to accumulate their time
    (``clock``: time.process_time, or time.perf_counter for the compiled loop's wall-time split)."""

    def __init__(self, clock=time.process_time) -> None:  # noqa: ANN001
        self.total = 0.0
        self.calls = 0
        self.clock = clock

    def wrap(self, fn):  # noqa: ANN001, ANN201
        clock = self.clock

        def timed(*args):  # noqa: ANN002, ANN202
            t0 = clock()
            r = fn(*args)
            self.total += clock() - t0
            self.calls += 1
            return r

        return timed


def wrapper_cost_s(n: int = 200_000, clock=time.process_time) -> tuple[float, float]:  # noqa: ANN001
    """(cost of one timed-wrapper call around a no-op, the part of it inside its timing window)."""
    timer = FmiTimer(clock)
    f = timer.wrap(lambda *a: 0)
    t0 = clock()
    for _ in range(n):
        f(1, 2, 3)
    wrapped = clock() - t0
    inside = timer.total / timer.calls  # a no-op "FMI call": all of it is wrapper
    g = lambda *a: 0  # noqa: E731
    t0 = clock()
    for _ in range(n):
        g(1, 2, 3)
    bare = clock() - t0
    return max(wrapped - bare, 0.0) / n, inside


#: the same for the perf_counter wrappers of the compiled loop's Python-side FMI calls
WRAPPER_WALL_S = WRAPPER_WALL_INSIDE_S = 0.0


def _paused_gc(fn):  # noqa: ANN001, ANN202
    def inner(*a, **k):  # noqa: ANN002, ANN003, ANN202
        gc.collect()
        gc.disable()
        try:
            return fn(*a, **k)
        finally:
            gc.enable()

    return inner


@_paused_gc
def run_ours(sc, infos, instrument: bool = False, nested: bool = False, native: bool = False) -> tuple[dict, float]:
    """One run; ``instrument``: FMI time (wrapper cost calibrated on a no-op removed);
    ``nested``: every FMI call wrapped twice, the timing dict then holds both raw totals;
    ``native``: the compiled loop (instrumented: its kernel times its own FMI calls, the
    Python-side ones are wrapped with perf_counter)."""
    clock = time.perf_counter if native else time.process_time
    timer = FmiTimer(clock)
    outer = FmiTimer(clock)
    if instrument or nested:
        import mr_cosim.orchestrator.fmu_instance as fi

        original = fi.FmuInstance.__init__
        wrap = (lambda fn: outer.wrap(timer.wrap(fn))) if nested else timer.wrap

        def patched(self, *a, **k):  # noqa: ANN001, ANN002, ANN003, ANN202
            original(self, *a, **k)
            self._do_step = wrap(self._do_step)
            self._get = {k2: wrap(v) for k2, v in self._get.items()}
            self._set = {k2: wrap(v) for k2, v in self._set.items()}
            for name in ("_get_state", "_set_state", "_free_state"):  # raw fmi2Get/Set/FreeFMUstate
                if getattr(self, name, None) is not None:
                    setattr(self, name, wrap(getattr(self, name)))
            for name in ("getFMUstate", "setFMUstate", "freeFMUstate"):  # fallback path via fmpy
                setattr(self.slave, name, wrap(getattr(self.slave, name)))

        fi.FmuInstance.__init__ = patched
        try:
            r = simulate(sc, infos, progress=False, native=native, time_fmi_calls=native)
        finally:
            fi.FmuInstance.__init__ = original
        raw, calls = timer.total, timer.calls
        timer.total += timer.calls * (WRAPPER_WALL_S if native else WRAPPER_COST_S)  # not the master's
    else:
        r = simulate(sc, infos, progress=False, native=native)
    if not r.complete:
        raise RuntimeError(r.error)
    loop = r.statistics["stepping_loop"]
    if loop != ("native" if native else "python"):
        raise RuntimeError(f"expected the {'compiled' if native else 'Python'} loop, got {loop}")
    out = {
        "wall": r.wall_time_s,
        "stepping_wall": r.statistics["stepping_wall_time_s"],
        "stepping": r.statistics["stepping_cpu_time_s"],
        "iterations": r.statistics["iterations_mean"],
    }
    if instrument or nested:
        out.update(fmi_raw=raw, calls=calls, outer_raw=outer.total)
    if native and instrument:
        out.update(kernel_fmi=r.statistics["native_fmi_wall_time_s"], kernel_calls=r.statistics["native_fmi_calls"])
    return out, timer.total


@_paused_gc
def run_libcosim(sc, infos, tmp: Path) -> dict:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    ssp = export_ssp(sc, infos, tmp / "quarter_car.ssp")
    t0 = time.perf_counter()
    ex = CosimExecution.from_ssp_file(str(ssp))
    # record the same signals as our runs, every step (a time-series observer)
    observer = CosimObserver.create_time_series(buffer_size=sc.n_steps() + 1)
    ex.add_observer(observer)
    for sig in sc.recording.signals:
        comp, var = sig.split(".", 1)
        observer.start_time_series(
            ex.slave_index_from_instance_name(comp), infos[comp].variables[var].valueReference, CosimVariableType.REAL
        )
    # the same BLAS thread-pool limit as our master applies to its runs (mr_cosim.orchestrator.master):
    # the in-process Python FMUs' idle OpenBLAS workers would otherwise spin on the other core
    with threadpool_limits(limits=1, user_api="blas"):
        t1, c1 = time.perf_counter(), time.process_time()
        ok = ex.simulate_until(int(round(sc.stop_time * 1e9)))
        t2, c2 = time.perf_counter(), time.process_time()
    if not ok:
        raise RuntimeError("libcosim simulate_until failed")
    return {"wall": t2 - t0, "stepping_wall": t2 - t1, "stepping": c2 - c1}


def _python_loop(sc, infos, repeat: int) -> dict:  # noqa: ANN001
    """The Python loop: timing, and its master time by the wrapper methods above."""
    timing = min((run_ours(sc, infos)[0] for _ in range(repeat)), key=lambda t: t["stepping"])
    # overhead from the instrumented runs: stepping time minus FMI time, best of the repeats
    inst = [run_ours(sc, infos, instrument=True) for _ in range(repeat)]
    timing["fmi"], timing["master"] = min(((f, t["stepping"] - f) for t, f in inst), key=lambda p: p[1])
    # the same without counting the in-window part of the wrapper twice: the raw FMI total
    # already holds it, and the calibrated cost added to it holds it again
    timing["master_win"] = min(
        t["stepping"] - t["fmi_raw"] - t["calls"] * (WRAPPER_COST_S - WRAPPER_INSIDE_S) for t, _f in inst
    )
    # the same with the wrapper cost measured in situ: every FMI call wrapped twice, the outer
    # timer minus the inner one is the inner wrapper's full cost per call in this workload
    nest = run_ours(sc, infos, nested=True)[0]
    timing["w_situ"] = (nest["outer_raw"] - nest["fmi_raw"]) / nest["calls"]
    timing["master_situ"] = min(
        t["stepping"] - t["fmi_raw"] + t["calls"] * (WRAPPER_INSIDE_S - timing["w_situ"]) for t, _f in inst
    )
    timing["fmi_situ"] = min(t["fmi_raw"] - t["calls"] * WRAPPER_INSIDE_S for t, _f in inst)
    return timing


def _native_loop(sc, infos, repeat: int) -> dict:  # noqa: ANN001
    """The compiled loop: timing, and its master time from the kernel's own FMI timer (wall)."""
    timing = min((run_ours(sc, infos, native=True)[0] for _ in range(repeat)), key=lambda t: t["stepping"])
    best = None
    for _ in range(repeat):
        t, _f = run_ours(sc, infos, instrument=True, native=True)
        # FMI wall time: the kernel's calls plus the Python-side calls of the handed-back group
        # steps (their wrapper's cost outside its window removed from the stepping time)
        fmi = t["kernel_fmi"] + t["fmi_raw"] - t["calls"] * WRAPPER_WALL_INSIDE_S
        master = (
            t["stepping_wall"] - t["fmi_raw"] - t["calls"] * (WRAPPER_WALL_S - WRAPPER_WALL_INSIDE_S) - t["kernel_fmi"]
        )
        if best is None or master < best[1]:
            best = (fmi, master, t["kernel_calls"] + t["calls"], t["calls"])
    timing["fmi"], timing["master"], timing["calls"], timing["python_calls"] = best
    return timing


def measure(args: argparse.Namespace, controller: bool) -> None:
    """Run and print one configuration (4 FMUs, or 5 with the 10 ms controller)."""
    base = scenario(None, args.t_end, controller)
    infos = load_component_infos(base, SCENARIO, builtin_fmu)
    check_scenario(base, infos, SCENARIO)
    n = base.n_steps()
    cases = {
        "jacobi": {"name": "jacobi"},
        "gauss_seidel": {"name": "gauss_seidel"},
        f"default ({base.algorithm.name})": None,
    }
    results = {}
    for label, alg in cases.items():
        sc = scenario(alg, args.t_end, controller)
        results[(label, "compiled")] = _native_loop(sc, infos, args.repeat)
        results[(label, "python")] = _python_loop(sc, infos, args.repeat)
        print(
            f"# ours {label}: {results[(label, 'compiled')]['stepping']:.2f} s stepping (compiled loop), "
            f"{results[(label, 'python')]['stepping']:.2f} s (Python loop)",
            flush=True,
        )
    with tempfile.TemporaryDirectory() as tmp:
        lib = min(
            (
                run_libcosim(scenario({"name": "jacobi"}, args.t_end, controller), infos, Path(tmp))
                for _ in range(args.repeat)
            ),
            key=lambda t: t["stepping"],
        )
    print(f"# libcosim: {lib['stepping']:.2f} s stepping", flush=True)

    what = (
        "5 FMUs (+ passive controller QuarterCarController at 10 ms)"
        if controller
        else "4 FMUs (scenarios/quarter_car_bump.json)"
    )
    print(f"\nquarter car, {what}, {n} macro steps of {base.step * 1e3:g} ms ({args.t_end:g} s simulated)")
    print(
        f"{'run':24s} {'loop':9s} {'wall [s]':>9s} {'step wall':>10s} {'step CPU [s]':>13s} {'vs libcosim':>12s} "
        f"{'(wall)':>7s} {'RTF':>7s} {'FMI [us/step]':>14s} {'master [us/step]':>17s} {'overhead':>9s} "
        f"{'FMI calls/step':>15s} {'iters':>6s}"
    )
    for (label, loop), r in results.items():
        if loop == "compiled":
            fmi_us, master_us, calls = r["fmi"] / n * 1e6, max(r["master"], 0.0) / n * 1e6, r["calls"] / n
        else:  # the in-situ wrapper correction (the other corrections are in the table below)
            fmi_us, master_us, calls = (r["fmi_situ"] / n * 1e6, max(r["master_situ"], 0.0) / n * 1e6, float("nan"))
        print(
            f"{'ours ' + label:24s} {loop:9s} {r['wall']:9.2f} {r['stepping_wall']:10.2f} {r['stepping']:13.2f} "
            f"{r['stepping'] / lib['stepping']:11.2f}x {r['stepping_wall'] / lib['stepping_wall']:6.2f}x "
            f"{args.t_end / r['stepping']:7.2f} {fmi_us:14.1f} {master_us:17.1f} {master_us / fmi_us:8.1%} "
            f"{calls:15.1f} {r['iterations']:6.2f}"
        )
    print(
        f"{'libcosim (fixed step)':24s} {'':9s} {lib['wall']:9.2f} {lib['stepping_wall']:10.2f} "
        f"{lib['stepping']:13.2f} {1.0:11.2f}x {1.0:6.2f}x {args.t_end / lib['stepping']:7.2f}"
    )
    print(
        f"\nPython loop, master time by the other wrapper-cost corrections (wrapper calibrated on a no-op: "
        f"{WRAPPER_COST_S * 1e6:.2f} us per call, {WRAPPER_INSIDE_S * 1e6:.2f} us of it inside the timing window)"
    )
    print(
        f"{'run':24s} {'FMI [us/step]':>14s} {'master (cal.)':>14s} {'overhead':>9s} {'wrapper in situ [us]':>21s} "
        f"{'master (cal., window once)':>27s} {'overhead':>9s}"
    )
    for (label, loop), r in results.items():
        if loop != "python":
            continue
        fmi_us = r["fmi"] / n * 1e6
        m_cal, m_win = max(r["master"], 0.0) / n * 1e6, max(r["master_win"], 0.0) / n * 1e6
        print(
            f"{'ours ' + label:24s} {fmi_us:14.1f} {m_cal:14.1f} {m_cal / fmi_us:8.1%} {r['w_situ'] * 1e6:21.2f} "
            f"{m_win:27.1f} {m_win / fmi_us:8.1%}"
        )
    print(flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--t-end", type=float, default=5.0)
    ap.add_argument("--repeat", type=int, default=2, help="runs per case; the fastest counts")
    ap.add_argument(
        "--fmus",
        choices=("4", "5", "both"),
        default="both",
        help="4: the scenario as is; 5: plus the passive controller FMU at 10 ms",
    )
    args = ap.parse_args(argv)
    global WRAPPER_COST_S, WRAPPER_INSIDE_S, WRAPPER_WALL_S, WRAPPER_WALL_INSIDE_S
    WRAPPER_COST_S, WRAPPER_INSIDE_S = wrapper_cost_s()
    WRAPPER_WALL_S, WRAPPER_WALL_INSIDE_S = wrapper_cost_s(clock=time.perf_counter)
    for controller in {"4": (False,), "5": (True,), "both": (False, True)}[args.fmus]:
        measure(args, controller)
    print(
        "wall = whole run incl. loading; step CPU = CPU seconds of the stepping loop; "
        "RTF = simulated seconds per stepping CPU second; overhead = master time / FMI call time. "
        "Compiled loop: FMI wall time timed in the kernel (+ the Python-side calls of handed-back group "
        "steps), master = stepping wall time - FMI wall time. Python loop (first table): FMI time from "
        "wrapped calls, wrapper cost measured in situ (every call wrapped twice) less its part inside "
        "the timing window; second table: the wrapper cost calibrated on a no-op. "
        "'vs libcosim' = our stepping CPU (wall) time / libcosim's (targets: Jacobi <= 0.6x, "
        "overhead <= 10 %, default RTF >= 5)."
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
