"""Start-up time of the ``cosim`` console script: ``cosim --help``, ``cosim validate --help`` and
``cosim validate --no-init`` on a toy-free scenario check, each a fresh interpreter, median of N runs.

Run: ``python benchmarks/cli_startup.py [--runs 7]``.  Prints the medians side by side with a bare
``python -c pass`` (the interpreter's own start-up) measured in the same loop, and the target (0.5 s).
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TARGET_S = 0.5


def _cosim() -> list[str]:
    exe = shutil.which("cosim")
    return [exe] if exe else [sys.executable, "-m", "mr_cosim.cli"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=7)
    args = ap.parse_args()
    cases = {
        "python -c pass": [sys.executable, "-c", "pass"],
        "cosim --help": _cosim() + ["--help"],
        "cosim validate --help": _cosim() + ["validate", "--help"],
        "cosim validate --no-init (bad file)": _cosim() + ["validate", "--no-init", str(REPO / "no-such.json")],
        # the real check: scenario model, FMU builds found by content hash, modelDescription.xml reads
        "cosim validate --no-init quarter_car_bump": _cosim()
        + ["validate", "--no-init", str(REPO / "scenarios" / "quarter_car_bump.json")],
        "cosim validate --no-init offroad_slope": _cosim()
        + ["validate", "--no-init", str(REPO / "scenarios" / "offroad_slope.json")],
    }
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(args.runs):  # interleaved, so machine load affects every case alike
        for name, cmd in cases.items():
            t0 = time.perf_counter()
            subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=120, cwd=REPO)
            times[name].append(time.perf_counter() - t0)
    base = statistics.median(times["python -c pass"])
    print(f"{'command':40s} {'median [s]':>10s} {'min [s]':>8s} {'x python':>9s}  target {TARGET_S} s")
    for name, ts in times.items():
        med = statistics.median(ts)
        flag = "" if name.startswith("python") else ("  ok" if med < TARGET_S else "  SLOW")
        print(f"{name:40s} {med:10.3f} {min(ts):8.3f} {med / base:9.2f}{flag}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
