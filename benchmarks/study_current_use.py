"""How the controllers of a sweep use the damper current (for the energy levels of Tables 8.4-8.7).

    python benchmarks/study_current_use.py results/sweeps/study1_test1_step30 [...more sweep dirs]

Per case: energy (Eq. 8.2, 12 V) [J], mean effective current [A], the fraction of the record with
the commanded current at the upper bound (>= 1.099 A) and above 0.05 A, the peak command, and
KPI1/KPI2 in m/s^2 and (when recorded) in g. Reads ``sweep.json`` and each case's
``results.parquet`` / ``kpis.json``; prints Markdown.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__)
        return 2
    print(
        "| sweep | case | energy [J] | mean I_eff [A] | time at 1.1 A | time > 0.05 A | peak I_cmd [A] "
        "| KPI1 | KPI2 | KPI1 (g) | KPI2 (g) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for d in map(Path, argv):
        meta = json.loads((d / "sweep.json").read_text())
        for c in meta["cases"]:
            case_dir = d / "cases" / c["case_id"]
            try:
                frame = pd.read_parquet(case_dir / "results.parquet")
                k = json.loads((case_dir / "kpis.json").read_text())["kpis"]
            except FileNotFoundError:
                print(f"| {d.name} | {c['label']} | (no results) |")
                continue
            i_eff = [col for col in frame.columns if "I_eff" in col]
            i_cmd = [col for col in frame.columns if col.endswith("I_cmd") or ".I_cmd_" in col]
            ie = frame[i_eff].to_numpy(float) if i_eff else np.zeros((len(frame), 1))
            ic = frame[i_cmd].to_numpy(float) if i_cmd else ie
            energy = sum(float(v) for n, v in k.items() if n.startswith("energy") and isinstance(v, (int, float)))

            def f(name: str) -> str:
                v = k.get(name)
                return f"{v:.4f}" if isinstance(v, (int, float)) else ""

            print(
                f"| {d.name} | {c['label']} | {energy:.2f} | {ie.mean():.4f} | {np.mean(ic >= 1.099):.3f} | "
                f"{np.mean(ic > 0.05):.3f} | {ic.max():.3f} | {f('KPI1')} | {f('KPI2')} | {f('KPI1_g')} | {f('KPI2_g')} |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
