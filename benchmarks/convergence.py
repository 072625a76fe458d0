"""Interface convergence of every shipped scenario, over its whole simulated time.

Runs each ``scenarios/*.json`` and ``scenarios/**/*.json`` (KPIs and plots off) through the
orchestrator as ``cosim run`` does and prints, per scenario: the algorithm, macro steps, steps that
ended unconverged at the scenario's own tolerance and the largest scaled residual they left,
interface iterations per step (mean, max), the iterative master's restarts without kept secant
pairs and its bracketed steps, the stepping loop and the wall time.  The last line counts the
scenarios with unconverged steps.  Serial, one scenario at a time: about 12 minutes for all of
them on a quiet 2-core machine.

    python benchmarks/convergence.py                 # every shipped scenario
    python benchmarks/convergence.py offroad study1  # those whose path contains a word
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mr_cosim.commands.run import builtin_fmu  # noqa: E402
from mr_cosim.orchestrator.checks import check_scenario, load_component_infos  # noqa: E402
from mr_cosim.orchestrator.master import simulate  # noqa: E402
from mr_cosim.orchestrator.scenario import scenario_from_dict  # noqa: E402

SCENARIOS = ROOT / "scenarios"


def shipped(words: list[str]) -> list[Path]:
    files = sorted(set(SCENARIOS.glob("*.json")) | set(SCENARIOS.glob("**/*.json")))
    files = [f for f in files if f.name != "scenario.schema.json"]
    return [f for f in files if not words or any(w in str(f.relative_to(SCENARIOS)) for w in words)]


def run(path: Path) -> dict:
    data = json.loads(path.read_text())
    data["kpis"], data["plots"] = [], []
    sc = scenario_from_dict(data, path)
    infos = load_component_infos(sc, path, builtin_fmu)
    check_scenario(sc, infos, path)
    t0 = time.perf_counter()
    result = simulate(sc, infos, progress=False)
    st = dict(result.statistics)
    st["wall_s"] = time.perf_counter() - t0
    st["algorithm"] = sc.algorithm.name
    return st


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("words", nargs="*", help="only scenarios whose path contains one of these")
    args = ap.parse_args()
    files = shipped(args.words)
    head = f"{'scenario':58s} {'algorithm':10s} {'steps':>6s} {'unconv':>6s} {'max res':>9s} {'it mean':>7s} {'max':>4s} {'restart':>7s} {'bracket':>7s} {'loop':>7s} {'wall s':>6s}"
    print(head)
    bad = 0
    for f in files:
        st = run(f)
        unconverged = int(st.get("nonconverged_steps", 0))
        bad += unconverged > 0
        print(
            f"{str(f.relative_to(SCENARIOS)):58s} {st['algorithm']:10s} {st['macro_steps']:6d} {unconverged:6d} "
            f"{st.get('max_final_residual_scaled', 0.0):9.3g} {st['iterations_mean']:7.3f} {st['iterations_max']:4d} "
            f"{st.get('reuse_restarts', 0):7d} {st.get('bracketed_steps', 0):7d} {st.get('stepping_loop', '?'):>7s} "
            f"{st['wall_s']:6.1f}",
            flush=True,
        )
    print(f"{len(files)} scenarios, {bad} with unconverged steps")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
