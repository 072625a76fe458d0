"""Third-party master: the on-road quarter car (RoadSource, Wheel, SprungBody, MRDamper) in
libcosim (Open Simulation Platform, via libcosimpy) against the monolithic reference.

libcosim's fixed-step algorithm is a Jacobi scheme: every FMU steps over [t, t + h] with the
inputs its neighbours produced at t (zero-order hold, one-step coupling delay).  That is a
first-order method, so its error against the monolithic solve_ivp reference
(:mod:`mr_cosim.components.vehicle.reference`) is proportional to h.  Documented co-simulation error of this
coupling on the thesis step bump (0.02 m at 30 mph, modNVEP at 0.5 A), measured with
``python tests/test_fmu_libcosim.py``: max |Z_s - Z_s_ref| = 0.87 mm (4.3 % of the bump height)
at h = 2 ms, 0.32 mm (1.6 %) at h = 1 ms, 0.12 mm (0.61 %) at h = 0.5 ms.  The test asserts
(a) below 2.5 % of the bump height at 1 ms and (b) at least first-order convergence (the error
falls by a factor >= 1.8 when h halves).
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description
from fmu_support.harness import built_fmus, damper_data_file

# libcosimpy is a declared test dependency: a missing or broken install fails here, never skips
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

BUMP_HEIGHT_M = 0.02
SPEED_MPS = 13.4112
CURRENT_A = 0.5
T_END_S = 0.8


@pytest.fixture(scope="module")
def setup(tmp_path_factory: pytest.TempPathFactory):
    fmus = built_fmus(tmp_path_factory.mktemp("fmus"))
    return fmus, str(damper_data_file(tmp_path_factory.mktemp("damper")))


def _vrs(path) -> dict[str, int]:
    return {v.name: v.valueReference for v in read_model_description(str(path)).modelVariables}


def run_libcosim(fmus, data_file: str, h: float) -> tuple[np.ndarray, np.ndarray]:
    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(step_size=int(round(h * 1e9)))
    idx, vrs = {}, {}
    for name in ("RoadSource", "Wheel", "SprungBody", "MRDamper"):
        idx[name] = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmus[name]), instance_name=name.lower()))
        vrs[name] = _vrs(fmus[name])
        assert idx[name] >= 0
    ex.real_initial_value(idx["RoadSource"], vrs["RoadSource"]["height"], BUMP_HEIGHT_M)
    ex.real_initial_value(idx["RoadSource"], vrs["RoadSource"]["speed"], SPEED_MPS)
    ex.string_initial_value(idx["MRDamper"], vrs["MRDamper"]["data_file"], data_file)
    ex.string_initial_value(idx["MRDamper"], vrs["MRDamper"]["model"], "modNVEP")
    ex.real_initial_value(idx["MRDamper"], vrs["MRDamper"]["I_cmd"], CURRENT_A)
    links = [
        ("RoadSource", "Z_r", "Wheel", "Z_r"),
        ("Wheel", "Z_us", "SprungBody", "Z_us"),
        ("Wheel", "Zdot_us", "SprungBody", "Zdot_us"),
        ("SprungBody", "Z_s", "Wheel", "Z_s"),
        ("SprungBody", "x_rel", "MRDamper", "x_rel"),
        ("SprungBody", "v_rel", "MRDamper", "v_rel"),
        ("MRDamper", "F_d", "Wheel", "F_d"),
        ("MRDamper", "F_d", "SprungBody", "F_d"),
    ]
    for src, out, dst, inp in links:
        assert ex.connect_real_variables(idx[src], vrs[src][out], idx[dst], vrs[dst][inp]) == 0, (src, out)
    observer = CosimObserver.create_last_value()
    assert ex.add_observer(observer)
    n = int(round(T_END_S / h))
    times, z_s = [], []
    for k in range(1, n + 1):
        assert ex.step(), f"libcosim step {k} failed"
        times.append(k * h)
        z_s.append(observer.last_real_values(idx["SprungBody"], [vrs["SprungBody"]["Z_s"]])[0])
    return np.array(times), np.array(z_s)


def reference_z_s(data_file: str, t: np.ndarray) -> np.ndarray:
    from mr_cosim.components.road.profiles import StepBump
    from mr_cosim.components.vehicle.reference import MRDamperLaw, simulate_quarter_car
    from mr_cosim.fmus.mr_damper_fmu import load_damper_table

    road = StepBump.for_speed(SPEED_MPS, height_m=BUMP_HEIGHT_M)
    law = MRDamperLaw("modNVEP", load_damper_table(data_file, "modNVEP"))
    out = simulate_quarter_car(
        law, current=CURRENT_A, road=road, t_end=float(t[-1]), t_out=t, breakpoints=(road.start_s, road.end_s)
    )
    return np.asarray(out["Z_s"])


def test_quarter_car_in_libcosim_matches_monolithic_reference(setup):
    fmus, data_file = setup
    errors = {}
    for h in (1e-3, 5e-4):
        t, z_s = run_libcosim(fmus, data_file, h)
        ref = reference_z_s(data_file, t)
        assert np.ptp(ref) > 0.5 * BUMP_HEIGHT_M  # the bump really excites the body
        errors[h] = float(np.max(np.abs(z_s - ref)))
    assert errors[1e-3] < 0.025 * BUMP_HEIGHT_M, errors
    assert errors[1e-3] / errors[5e-4] >= 1.8, errors  # at least first-order (Jacobi, ZOH) coupling


if __name__ == "__main__":  # print the measured co-simulation errors
    import sys
    import tempfile
    from pathlib import Path

    tmp = Path(tempfile.mkdtemp())
    fm = built_fmus(tmp / "fmus")
    df = str(damper_data_file(tmp))
    for step in (2e-3, 1e-3, 5e-4):
        tt, zz = run_libcosim(fm, df, step)
        err = np.max(np.abs(zz - reference_z_s(df, tt)))
        print(
            f"h = {step * 1e3:.1f} ms: max |Z_s - Z_s_ref| = {err * 1e3:.4f} mm "
            f"({100 * err / BUMP_HEIGHT_M:.2f} % of the bump height)"
        )
    sys.exit(0)
