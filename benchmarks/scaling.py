"""How the master's cost grows with the system: quarter car, full car, and a chain of N FMUs.

One run per case, all in this process, printed side by side:

* ``quarter car``: scenarios/studies/study1_qc_test1_step30_mrpassive.json (5 FMUs);
* ``full car passive``: scenarios/studies/study1_fc_step90_mrpassive.json (11 FMUs);
* ``full car NMPC``: scenarios/studies/study1_fc_step90_nmpc_modnvep.json (12 FMUs);
* ``chain N``: N linear spring-mass FMUs (the test toys, ``ToyMass``), each driven by the
  position of the one before, Gauss–Seidel, N = 2 … 32.

Per case: the stepping loop used, mean interface iterations per macro step, non-converged
steps, the stepping real-time factor (simulated / wall time of the stepping loop), the same
from CPU time (an estimate for a quiet machine when others load this one), and the wall time
per macro step per FMU, split into the FMI calls (timed inside the compiled loop) and the
master's own work around them, and the stepping CPU time per macro step per FMU.

    python benchmarks/scaling.py                 # 5 s car runs, chain of 2 … 32
    python benchmarks/scaling.py --duration 1    # shorter
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from mr_cosim.commands.run import builtin_fmu  # noqa: E402
from mr_cosim.orchestrator.checks import check_scenario, load_component_infos  # noqa: E402
from mr_cosim.orchestrator.master import simulate  # noqa: E402
from mr_cosim.orchestrator.scenario import scenario_from_dict  # noqa: E402

CARS = [
    ("quarter car", "studies/study1_qc_test1_step30_mrpassive.json"),
    ("full car passive", "studies/study1_fc_step90_mrpassive.json"),
    ("full car NMPC", "studies/study1_fc_step90_nmpc_modnvep.json"),
]
CHAIN = (2, 4, 8, 16, 32)


def _load(data: dict, path: Path, resolver=builtin_fmu):  # noqa: ANN001
    sc = scenario_from_dict(data, path)
    infos = load_component_infos(sc, path, resolver)
    check_scenario(sc, infos, path)
    return sc, infos


def car(rel: str, duration: float):  # noqa: ANN201
    path = ROOT / "scenarios" / rel
    data = json.loads(path.read_text())
    data["stop_time"] = data.get("start_time", 0.0) + duration
    data["kpis"], data["plots"] = [], []
    return _load(data, path)


def chain(n: int, toys: Path, duration: float):  # noqa: ANN201
    comps = {
        f"m{i}": {
            "fmu": "ToyMass.fmu",
            "feedthrough": False,
            "parameters": {"m": 1.0, "k0": 400.0, **({"x0": 0.01} if i == 0 else {})},
        }
        for i in range(n)
    }
    comps["m0"]["parameters"]["F"] = 0.0
    data = {
        "name": f"chain of {n}",
        "stop_time": duration,
        "step": 0.001,
        "components": comps,
        "connections": [{"from": f"m{i - 1}.x", "to": f"m{i}.F"} for i in range(1, n)],
        "algorithm": {"name": "gauss_seidel"},
        "recording": {"signals": [f"m{n - 1}.x"]},
    }
    path = toys / f"chain_{n}.json"
    path.write_text(json.dumps(data))
    return _load(data, path, None)


def measure(label: str, sc, infos) -> dict:  # noqa: ANN001
    r = simulate(sc, infos, progress=False, time_fmi_calls=True)
    if not r.complete:
        raise RuntimeError(f"{label}: {r.error}")
    st = r.statistics
    steps = st["macro_steps"]
    n = len(sc.components)
    wall, cpu = st["stepping_wall_time_s"], st["stepping_cpu_time_s"]
    fmi = st.get("native_fmi_wall_time_s", 0.0)
    return {
        "case": label,
        "fmus": n,
        "loop": st["stepping_loop"],
        "iterations": st["iterations_mean"],
        "nonconverged": st["nonconverged_steps"],
        "rtf": steps * sc.step / wall,
        "rtf_cpu": steps * sc.step / cpu if cpu > 0 else float("inf"),
        "per_fmu_us": 1e6 * wall / steps / n,
        "cpu_per_fmu_us": 1e6 * cpu / steps / n,
        "fmi_per_fmu_us": 1e6 * fmi / steps / n,
        "master_per_fmu_us": 1e6 * (wall - fmi) / steps / n,
        "by_fmu": _by_fmu(sc, st.get("native_fmi_wall_time_by_component_s", {}), steps),
    }


def _by_fmu(sc, seconds: dict[str, float], steps: int) -> dict[str, float]:  # noqa: ANN001
    """FMI wall time per macro step [us] per FMU type (mean over its components)."""
    per: dict[str, list[float]] = {}
    for name, s in seconds.items():
        per.setdefault(Path(sc.components[name].fmu).stem, []).append(1e6 * s / steps)
    return {k: sum(v) / len(v) for k, v in per.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0, help="simulated seconds per car case")
    ap.add_argument("--chain-duration", type=float, default=2.0, help="simulated seconds per chain case")
    ap.add_argument("--no-nmpc", action="store_true", help="skip the full-car NMPC case")
    args = ap.parse_args(argv)
    rows = []
    for label, rel in CARS:
        if args.no_nmpc and "NMPC" in label:
            continue
        rows.append(measure(label, *car(rel, args.duration)))
    from orchestrator_toys.build import build_toys

    with tempfile.TemporaryDirectory() as tmp:
        toys = next(iter(build_toys(Path(tmp)).values())).parent
        for n in CHAIN:
            rows.append(measure(f"chain {n}", *chain(n, toys, args.chain_duration)))
    head = (
        f"{'case':18s} {'FMUs':>4s} {'loop':7s} {'iter':>5s} {'nonconv':>7s} {'RTF':>6s} {'RTF(cpu)':>8s} "
        f"{'us/FMU/step':>11s} {'FMI':>6s} {'master':>6s} {'CPU us/FMU/step':>15s}"
    )
    print(head)
    for r in rows:
        print(
            f"{r['case']:18s} {r['fmus']:4d} {r['loop'][:7]:7s} {r['iterations']:5.2f} {r['nonconverged']:7d} "
            f"{r['rtf']:6.2f} {r['rtf_cpu']:8.2f} {r['per_fmu_us']:11.1f} {r['fmi_per_fmu_us']:6.1f} "
            f"{r['master_per_fmu_us']:6.2f} {r['cpu_per_fmu_us']:15.1f}"
        )
    print("\nFMI wall time per macro step of one component [us], by FMU:")
    for r in rows:
        if not r["case"].startswith("chain"):
            print(f"  {r['case']:18s} " + ", ".join(f"{k} {v:.1f}" for k, v in sorted(r["by_fmu"].items())))
    by = {r["case"]: r for r in rows}
    if "quarter car" in by and "full car passive" in by:
        print(
            f"\nper-FMU cost, full car passive / quarter car: "
            f"{by['full car passive']['per_fmu_us'] / by['quarter car']['per_fmu_us']:.2f}x (wall), "
            f"{by['full car passive']['cpu_per_fmu_us'] / by['quarter car']['cpu_per_fmu_us']:.2f}x (CPU), "
            f"master part {by['full car passive']['master_per_fmu_us'] / by['quarter car']['master_per_fmu_us']:.2f}x"
        )
    if "chain 2" in by and "chain 32" in by:
        print(
            f"chain 32 / chain 2 per FMU: master {by['chain 32']['master_per_fmu_us'] / by['chain 2']['master_per_fmu_us']:.2f}x, "
            f"CPU {by['chain 32']['cpu_per_fmu_us'] / by['chain 2']['cpu_per_fmu_us']:.2f}x"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
