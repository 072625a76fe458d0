"""The full car from subsystem FMUs in libcosim: one FullCarBody, four Wheel FMUs (one per
corner, spring/damper ratios h_c = h_d = 0.65), four MRDamper FMUs and a RoadSource whose
rear-axle output feeds the rear wheels (delay wheelbase / speed) — against the monolithic
7-DoF reference of :mod:`mr_cosim.components.vehicle.reference`.

Measured with ``python tests/test_fmu_full_car_libcosim.py`` on the thesis bump (0.02 m, 30 mph,
modNVEP at 0.5 A, Jacobi coupling): max |Z_b error| = 0.33 mm (1.6 % of the bump height) and
max |phi error| = 1.5e-4 rad (1.5 % of the peak pitch) at h = 1 ms, both halving at h = 0.5 ms
(first order).  The test (h = 1 ms) asserts the heave error below 2.5 % of the bump height and
the pitch error below 5 % of the peak pitch.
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

CORNERS = ("FL", "FR", "RL", "RR")
BUMP_HEIGHT_M = 0.02
SPEED_MPS = 13.4112
CURRENT_A = 0.5
T_END_S = 0.8


def _vrs(path) -> dict[str, int]:
    return {v.name: v.valueReference for v in read_model_description(str(path)).modelVariables}


def run_full_car_libcosim(fmus, data_file: str, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from mr_cosim.components.vehicle.full_car import FullCarParams

    p = FullCarParams()
    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(step_size=int(round(h * 1e9)))
    vr = {n: _vrs(fmus[n]) for n in ("RoadSource", "FullCarBody", "Wheel", "MRDamper")}
    idx: dict[str, int] = {}

    def add(kind: str, name: str) -> int:
        idx[name] = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmus[kind]), instance_name=name))
        assert idx[name] >= 0
        return idx[name]

    road, body = add("RoadSource", "road"), add("FullCarBody", "body")
    ex.real_initial_value(road, vr["RoadSource"]["height"], BUMP_HEIGHT_M)
    ex.real_initial_value(road, vr["RoadSource"]["speed"], SPEED_MPS)
    ex.real_initial_value(road, vr["RoadSource"]["wheelbase"], p.wheelbase)

    def link(src: int, src_kind: str, out: str, dst: int, dst_kind: str, inp: str) -> None:
        assert ex.connect_real_variables(src, vr[src_kind][out], dst, vr[dst_kind][inp]) == 0, (out, inp)

    for i, c in enumerate(CORNERS):
        w, d = add("Wheel", f"wheel_{c}"), add("MRDamper", f"damper_{c}")
        for name, value in (
            ("m_us", p.m_w[i]),
            ("K_c", p.K_c[i]),
            ("K_t", p.K_t[i]),
            ("spring_ratio", p.h_c[i]),
            ("damper_ratio", p.h_d[i]),
        ):
            ex.real_initial_value(w, vr["Wheel"][name], float(value))
        ex.string_initial_value(d, vr["MRDamper"]["data_file"], data_file)
        ex.string_initial_value(d, vr["MRDamper"]["model"], "modNVEP")
        ex.real_initial_value(d, vr["MRDamper"]["I_cmd"], CURRENT_A)
        link(road, "RoadSource", "Z_r" if c in ("FL", "FR") else "Z_r_rear", w, "Wheel", "Z_r")
        link(body, "FullCarBody", f"z_corner_{c}", w, "Wheel", "Z_s")
        link(w, "Wheel", "Z_us", body, "FullCarBody", f"Z_w_{c}")
        link(w, "Wheel", "Zdot_us", body, "FullCarBody", f"Zdot_w_{c}")
        link(body, "FullCarBody", f"x_rel_{c}", d, "MRDamper", "x_rel")
        link(body, "FullCarBody", f"v_rel_{c}", d, "MRDamper", "v_rel")
        link(d, "MRDamper", "F_d", body, "FullCarBody", f"F_d_{c}")
        link(d, "MRDamper", "F_d", w, "Wheel", "F_d")
    observer = CosimObserver.create_last_value()
    assert ex.add_observer(observer)
    n = int(round(T_END_S / h))
    t, z_b, phi = [], [], []
    for k in range(1, n + 1):
        assert ex.step(), f"libcosim step {k} failed"
        t.append(k * h)
        zb, ph = observer.last_real_values(body, [vr["FullCarBody"]["Z_b"], vr["FullCarBody"]["phi"]])
        z_b.append(zb)
        phi.append(ph)
    return np.array(t), np.array(z_b), np.array(phi)


def reference(data_file: str, t: np.ndarray) -> dict[str, np.ndarray]:
    from mr_cosim.components.road.profiles import FullCarRoad, StepBump
    from mr_cosim.components.vehicle.full_car import FullCarParams
    from mr_cosim.components.vehicle.reference import MRDamperLaw, simulate_full_car
    from mr_cosim.fmus.mr_damper_fmu import load_damper_table

    p = FullCarParams()
    bump = StepBump.for_speed(SPEED_MPS, height_m=BUMP_HEIGHT_M)
    road = FullCarRoad(bump, p.wheelbase, SPEED_MPS)
    law = MRDamperLaw("modNVEP", load_damper_table(data_file, "modNVEP"))
    delay = road.rear_delay_s
    return simulate_full_car(
        law,
        current=CURRENT_A,
        road=road,
        t_end=float(t[-1]),
        t_out=t,
        params=p,
        breakpoints=(bump.start_s, bump.end_s, bump.start_s + delay, bump.end_s + delay),
    )


@pytest.fixture(scope="module")
def setup(tmp_path_factory: pytest.TempPathFactory):
    return built_fmus(tmp_path_factory.mktemp("fmus")), str(damper_data_file(tmp_path_factory.mktemp("damper")))


def test_full_car_from_corner_fmus_matches_monolithic_reference(setup):
    fmus, data_file = setup
    t, z_b, phi = run_full_car_libcosim(fmus, data_file, 1e-3)
    ref = reference(data_file, t)
    assert np.ptp(ref["Z_b"]) > 0.5 * BUMP_HEIGHT_M and np.ptp(ref["phi"]) > 0.0
    assert np.max(np.abs(z_b - ref["Z_b"])) < 0.025 * BUMP_HEIGHT_M
    assert np.max(np.abs(phi - ref["phi"])) < 0.05 * np.max(np.abs(ref["phi"]))
    # the rear axle meets the bump wheelbase / speed later: pitch changes sign (nose down first)
    assert np.max(phi) > 0.0 and np.min(phi) < 0.0


if __name__ == "__main__":
    import tempfile
    from pathlib import Path

    tmp = Path(tempfile.mkdtemp())
    fm = built_fmus(tmp / "fmus")
    df = str(damper_data_file(tmp))
    for step in (1e-3, 5e-4):
        tt, zb, ph = run_full_car_libcosim(fm, df, step)
        r = reference(df, tt)
        ez, ep = np.max(np.abs(zb - r["Z_b"])), np.max(np.abs(ph - r["phi"]))
        print(
            f"h = {step * 1e3:.1f} ms: max |Z_b error| = {ez * 1e3:.4f} mm ({100 * ez / BUMP_HEIGHT_M:.2f} % of "
            f"the bump), max |phi error| = {ep:.3e} rad ({100 * ep / np.max(np.abs(r['phi'])):.2f} % of peak pitch)"
        )
