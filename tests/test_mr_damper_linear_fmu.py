"""The MRDamper FMU with model = "Linear" in the Study 1 Linear Damping co-simulation.

Independent reference: the monolithic quarter car of components/vehicle/reference.py with its own
``LinearDamper(K_d)`` (K_d of QuarterCarParams, Table 8.1; no MR-damper code) integrated by
LSODA at rtol 1e-10. The co-simulation couples five FMUs at 1 ms (iterative, inputs held over
the step), an O(dt) coupling error: measured 1.4e-4 of the peak on Z_s, 2e-4 on Z_us, 4e-4 on
Zdd_s and 9e-4 on F_d over the first 1.5 s (the bump at 0.4 s); held to 2e-3 (3e-3 on F_d).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from mr_cosim.cli import main
from mr_cosim.components.road.profiles import StepBump
from mr_cosim.components.vehicle import quarter_car as qc
from mr_cosim.components.vehicle import reference as ref

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "studies" / "study1_qc_test1_step30_linear.json"
T_END_S = 1.5


def test_linear_damper_fmu_cosimulation_matches_the_analytic_linear_quarter_car(tmp_path) -> None:
    p = qc.QuarterCarParams()
    assert p.K_d == 3035.0  # Table 8.1, the value the Linear table ships
    out = tmp_path / "run"
    assert (
        main(["run", str(SCENARIO), "--set", f"stop_time={T_END_S}", "--out", str(out), "--no-plots", "--no-progress"])
        == 0
    )
    fr = pd.read_parquet(out / "results.parquet")
    t = fr["time"].to_numpy()
    bump = StepBump.for_speed(13.4112, height_m=0.02, start_s=0.4)  # the scenario's road
    r = ref.simulate_quarter_car(
        ref.LinearDamper(p.K_d), 0.0, bump, t_end=T_END_S, t_out=t, breakpoints=(bump.start_s, bump.end_s)
    )
    for sig, key, tol in (
        ("body.Z_s", "Z_s", 2e-3),
        ("wheel.Z_us", "Z_us", 2e-3),
        ("body.Zdd_s", "Zdd_s", 2e-3),
        ("damper.F_d", "F_d", 3e-3),
    ):
        got = fr[sig].to_numpy()
        scale = np.max(np.abs(r[key]))
        assert scale > 0.0
        assert np.max(np.abs(got - r[key])) < tol * scale, sig
    # 0 A commanded (MRPassive's controller), nothing lagged, nothing consumed (Eq. 8.2)
    assert fr["ctl.I_cmd"].abs().max() == 0.0 and fr["damper.I_eff"].abs().max() == 0.0
