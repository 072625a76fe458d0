"""Per-FMU test cases: parameters, input signals, recorded outputs and the components/ reference.

Each :class:`Case` drives one FMU with smooth, non-trivial inputs and can reproduce the same run
with the underlying ``components/`` model (same inputs held over each step), which the
conformance suite compares to 1e-12.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

Inputs = Callable[[float], Mapping[str, float]]


@dataclass
class Case:
    name: str
    parameters: dict[str, Any]
    inputs: Inputs
    record: list[str]
    reference: Callable[[Case, list[float]], np.ndarray]
    bad_parameters: list[tuple[str, Any]] = field(default_factory=list)
    #: The states are exact for ZOH inputs over any step (False: the model is defined per step,
    #: e.g. TyreSoil's Eq. 5.1 Euler speed update and backward-difference Zdot_us).
    exact_zoh: bool = True


def _held(f: Inputs, period: float) -> Inputs:
    """``f`` sampled and held on a grid of ``period`` [s] (exact ZOH for variable steps)."""
    return lambda t: f(period * math.floor(t / period + 1e-9))


# ----------------------------------------------------------------------------- LTI subsystems
def _lti_reference(
    system_factory: Callable[[dict[str, Any]], Any],
    input_names: list[str],
    x0_names: list[str],
    extra: Callable[[dict[str, float]], dict[str, float]] | None = None,
) -> Callable[[Case, list[float]], np.ndarray]:
    from mr_cosim.components.vehicle.discretise import DiscreteLTI

    def run(case: Case, steps: list[float]) -> np.ndarray:
        system = system_factory(case.parameters)
        lti = DiscreteLTI(system, [case.parameters.get(n, 0.0) for n in x0_names])
        t, rows = 0.0, []
        for dt in steps:
            u_map = case.inputs(t)
            y = lti.step([u_map[n] for n in input_names], dt)
            named = {n: y[system.output_index(n)] for n in system.output_names}
            if extra:
                named.update(extra({**case.parameters, **u_map, **named}))
            rows.append([named[n] for n in case.record])
            t += dt
        return np.array(rows)

    return run


def sprung_body_case() -> Case:
    from mr_cosim.components.vehicle.quarter_car import sprung_state_space

    def inputs(t: float) -> dict[str, float]:
        w = 2 * math.pi * 5.0
        return {
            "F_d": 300.0 * math.sin(2 * math.pi * 3.0 * t),
            "Z_us": 0.01 * math.sin(w * t),
            "Zdot_us": 0.01 * w * math.cos(w * t),
        }

    params = {"m_s": 500.0, "K_c": 120_000.0, "Z_s0": 0.01, "Zdot_s0": -0.05}
    return Case(
        "SprungBody",
        params,
        inputs,
        ["Z_s", "Zdot_s", "Zdd_s", "x_rel", "v_rel"],
        _lti_reference(
            lambda p: sprung_state_space(p["m_s"], p["K_c"]), ["F_d", "Z_us", "Zdot_us"], ["Z_s0", "Zdot_s0"]
        ),
        [("m_s", -561.0), ("K_c", 0.0), ("Z_s0", math.inf)],
    )


def wheel_case() -> Case:
    from mr_cosim.components.vehicle.quarter_car import unsprung_state_space

    def inputs(t: float) -> dict[str, float]:
        return {
            "F_d": 200.0 * math.sin(2 * math.pi * 4.0 * t),
            "Z_s": 0.02 * math.sin(2 * math.pi * 1.3 * t),
            "Z_r": 0.02 * (1 - math.cos(2 * math.pi * 2.0 * t)) / 2,
        }

    params = {
        "m_us": 40.0,
        "K_c": 125_000.0,
        "K_t": 260_000.0,
        "spring_ratio": 0.65,
        "damper_ratio": 0.65,
        "Z_us0": 0.002,
        "Zdot_us0": 0.0,
    }

    def factory(p: dict[str, Any]) -> Any:
        return unsprung_state_space(
            p["m_us"], p["spring_ratio"] ** 2 * p["K_c"], p["K_t"], damper_ratio=p["damper_ratio"]
        )

    return Case(
        "Wheel",
        params,
        inputs,
        ["Z_us", "Zdot_us", "Zdd_us", "F_t"],
        _lti_reference(
            factory,
            ["F_d", "Z_s", "Z_r"],
            ["Z_us0", "Zdot_us0"],
            extra=lambda v: {"F_t": v["K_t"] * (v["Z_r"] - v["Z_us"])},
        ),
        [("m_us", -35.0), ("K_t", 0.0), ("damper_ratio", math.nan)],
    )


def full_car_body_case() -> Case:
    from mr_cosim.components.vehicle.full_car import CORNERS, FullCarParams, body_state_space

    def inputs(t: float) -> dict[str, float]:
        out = {}
        for i, c in enumerate(CORNERS):
            out[f"F_d_{c}"] = 250.0 * math.sin(2 * math.pi * (2.0 + i) * t)
            out[f"Z_w_{c}"] = 0.01 * math.sin(2 * math.pi * (3.0 + 0.5 * i) * t + i)
            out[f"Zdot_w_{c}"] = 0.01 * 2 * math.pi * (3.0 + 0.5 * i) * math.cos(2 * math.pi * (3.0 + 0.5 * i) * t + i)
        return out

    params = {
        "M_b": 1800.0,
        "J_pitch": 2000.0,
        "J_roll": 700.0,
        "l_f": 1.1,
        "l_r": 1.6,
        "Z_b0": 0.01,
        "phi0": 0.002,
        "h_c_RL": 0.7,
    }

    def factory(p: dict[str, Any]) -> Any:
        d = FullCarParams()
        h_c = np.array([p.get(f"h_c_{c}", float(d.h_c[i])) for i, c in enumerate(CORNERS)])
        return body_state_space(
            FullCarParams(M_b=p["M_b"], J_pitch=p["J_pitch"], J_roll=p["J_roll"], l_f=p["l_f"], l_r=p["l_r"], h_c=h_c)
        )

    from mr_cosim.components.vehicle.full_car import BODY_STATES

    record = ["Z_b", "phi", "theta", "Zdd_b", "phidd", "thetadd"] + [
        f"{b}_{c}" for b in ("x_rel", "v_rel", "z_corner") for c in CORNERS
    ]
    return Case(
        "FullCarBody",
        params,
        inputs,
        record,
        _lti_reference(
            factory, [f"{b}_{c}" for b in ("F_d", "Z_w", "Zdot_w") for c in CORNERS], [f"{n}0" for n in BODY_STATES]
        ),
        [("M_b", -1880.0), ("J_roll", 0.0), ("half_track_FR", -0.8)],
    )


# ----------------------------------------------------------------------------- damper
def mr_damper_case(data_file: str, model: str = "modNVEP") -> Case:
    from mr_cosim.components.damper import mr_damper as dm
    from mr_cosim.fmus.mr_damper_fmu import load_damper_table

    def inputs(t: float) -> dict[str, float]:
        w = 2 * math.pi * 2.0
        return {
            "x_rel": 0.01 * math.sin(w * t),
            "v_rel": 0.01 * w * math.cos(w * t),
            "I_cmd": 0.55 + 0.5 * math.sin(2 * math.pi * 7.0 * t),
        }

    params = {"model": model, "data_file": data_file, "tau": 0.004, "f_max": 5000.0}

    def reference(case: Case, steps: list[float]) -> np.ndarray:
        p = case.parameters
        damper = dm.MRDamper(
            p["model"],
            load_damper_table(p["data_file"], p["model"]),
            tau_s=p["tau"],
            f_max_N=p["f_max"],
            warn_on_clip=False,
        )
        t, rows = 0.0, []
        for dt in steps:
            u = case.inputs(t)
            f = damper.step(u["x_rel"], u["v_rel"], u["I_cmd"], dt)
            s = damper.get_state()
            named = {
                "F_d": f,
                "I_eff": s["i_eff_A"],
                "energy": s["energy_J"],
                "accel_sign": s["accel_sign"],
                "n_current_clipped": s["n_current_clipped"],
            }
            rows.append([named[n] for n in case.record])
            t += dt
        return np.array(rows)

    return Case(
        "MRDamper",
        params,
        inputs,
        ["F_d", "I_eff", "energy", "accel_sign", "n_current_clipped"],
        reference,
        [("model", "Spencer"), ("data_file", "no_such_damper_file.json"), ("tau", -0.003), ("I_max", 0.0)],
    )


# ----------------------------------------------------------------------------- road
def road_source_case() -> Case:
    from mr_cosim.components.road.preview import preview_heights
    from mr_cosim.components.road.profiles import road_from_dict

    params = {
        "road_type": "round_bump",
        "height": 0.03,
        "start": 0.02,
        "speed": 20.0,
        "wheelbase": 2.5,
        "preview_spacing": 0.002,
    }
    record = ["Z_r", "Zdot_r", "Z_r_rear", "Zdot_r_rear", "preview[1]", "preview[7]", "preview[30]"]

    def reference(case: Case, steps: list[float]) -> np.ndarray:
        p = case.parameters
        road = road_from_dict(
            {"type": "round_bump", "height_m": p["height"], "start_s": p["start"], "speed_mps": p["speed"]}
        )
        delay = p["wheelbase"] / p["speed"]
        t, rows = 0.0, []
        for dt in steps:
            t += dt
            ahead = preview_heights(road, t, 30, p["preview_spacing"], first_index=1)
            named = {
                "Z_r": road.height(t),
                "Zdot_r": road.rate(t),
                "Z_r_rear": road.height(t - delay),
                "Zdot_r_rear": road.rate(t - delay),
                "preview[1]": ahead[0],
                "preview[7]": ahead[6],
                "preview[30]": ahead[29],
            }
            rows.append([float(named[n]) for n in case.record])
        return np.array(rows)

    return Case(
        "RoadSource",
        params,
        lambda t: {},
        record,
        reference,
        [("road_type", "cobbles"), ("speed", 0.0), ("road_class", "Z"), ("preview_spacing", -0.01)],
    )


# ----------------------------------------------------------------------------- tyre-soil
def plut_test_file(directory: Any) -> str:
    """A small dry-sand P-LUT (thesis loads, every second one; slips -0.5 ... 0.9) saved with
    mr_cosim.datafiles.save_plut."""
    from mr_cosim.components.terrain.plut import THESIS_LOADS_N, generate_plut
    from mr_cosim.components.terrain.soil import get_soil
    from mr_cosim.datafiles import save_plut

    loads = np.unique(np.concatenate([THESIS_LOADS_N[::2], THESIS_LOADS_N[-1:]]))
    table = generate_plut(
        get_soil("dry_sand"), loads_N=loads, slips=np.round(np.arange(-0.5, 0.95, 0.1), 10), workers=1, progress=False
    )
    return str(save_plut(Path(directory) / "plut_dry_sand_test.npz", table))


def tyre_soil_case(plut_file: str) -> Case:
    from mr_cosim.components.terrain.offroad_quarter_car import TyreSoilCorner
    from mr_cosim.components.vehicle.quarter_car import QuarterCarParams
    from mr_cosim.datafiles import load_plut

    def inputs(t: float) -> dict[str, float]:
        return {
            "Z_s": 0.01 * math.sin(2 * math.pi * 2.0 * t),
            "F_d": 150.0 * math.sin(2 * math.pi * 3.0 * t),
            "omega": 20.8325,
            "Z_r": 0.0,
        }

    params = {"soil": "dry_sand", "plut_file": plut_file, "slope": math.radians(5.0), "V_x0": 0.5}

    def reference(case: Case, steps: list[float]) -> np.ndarray:
        p = case.parameters
        corner = TyreSoilCorner(
            load_plut(p["plut_file"], expected_soil=p["soil"]), QuarterCarParams(), V0_m_s=p["V_x0"]
        )
        t, rows = 0.0, []
        for dt in steps:
            u = case.inputs(t)
            o = corner.step(dt, u["omega"], p["slope"], Z_s_m=u["Z_s"], F_d_N=u["F_d"], Z_r_m=u["Z_r"])
            named = {
                "Z_us": o.Z_us_m,
                "Zdot_us": o.Zdot_us_m_s,
                "F_z": o.F_z_N,
                "z0": o.z_m,
                "W": o.W_N,
                "F_x": o.Fx_N,
                "V_x": o.V_x_m_s,
                "slip": o.sr,
            }
            rows.append([named[n] for n in case.record])
            t += dt
        return np.array(rows)

    return Case(
        "TyreSoil",
        params,
        inputs,
        ["Z_us", "Zdot_us", "F_z", "z0", "W", "F_x", "V_x", "slip"],
        reference,
        [("soil", "moon_dust"), ("slope", math.radians(12.0)), ("plut_file", "no_such_plut.npz"), ("m_s", -561.0)],
        exact_zoh=False,
    )


def traction_controller_case(plut_file: str) -> Case:
    from mr_cosim.components.control.traction import TractionController
    from mr_cosim.datafiles import load_plut

    def inputs(t: float) -> dict[str, float]:
        return {"V_slope": 0.5 * t, "F_z": 5847.0 + 400.0 * math.sin(2 * math.pi * 3.0 * t)}

    params = {"soil": "dry_sand", "plut_file": plut_file, "slope": math.radians(4.0), "T_max": 1000.0}

    def reference(case: Case, steps: list[float]) -> np.ndarray:
        p = case.parameters
        drive = TractionController(
            load_plut(p["plut_file"], expected_soil=p["soil"]), T_max_Nm=p["T_max"], slope_rad=p["slope"]
        )
        t, rows = 0.0, []
        for dt in steps:
            u = case.inputs(t)
            c = drive.command(u["V_slope"], u["F_z"])
            named = {"omega": c.omega_rad_s, "slip_cmd": c.slip_target, "torque_cmd": c.torque_Nm}
            rows.append([named[n] for n in case.record])
            t += dt
        return np.array(rows)

    return Case(
        "TractionController",
        params,
        inputs,
        ["omega", "slip_cmd", "torque_cmd"],
        reference,
        [("soil", "moon_dust"), ("T_max", -1.0), ("slip_target", 1.5), ("plut_file", "no_such_plut.npz")],
    )


# ----------------------------------------------------------------------------- NMPC controller
#: Small on-road NMPC for the conformance runs: 3 moves of 4 ms over 1 ms samples (a 4 ms controller
#: grid, so every grid point is a step boundary in the variable-step test), explicit Eq. 6.20 scales.
NMPC_CASE_SCALES = (0.02, 0.01, 0.02, 0.2, 0.4, 0.5, 5.0)


def _nmpc_inputs(t: float) -> dict[str, float]:
    w = 2 * math.pi * 3.0
    road = lambda tau: 0.01 * (1 - math.cos(2 * math.pi * 4.0 * tau)) / 2  # noqa: E731
    out = {
        "Z_s": 0.004 * math.sin(w * t),
        "Zdot_s": 0.004 * w * math.cos(w * t),
        "Z_us": 0.006 * math.sin(2 * w * t + 0.3),
        "Zdot_us": 0.012 * w * math.cos(2 * w * t + 0.3),
        "I_eff": 0.3 + 0.2 * math.sin(2 * math.pi * 5.0 * t),
        "accel_sign": 1.0,
        "Z_r": road(t),
    }
    out.update({f"preview[{k}]": road(t + k * 0.004) for k in range(1, 31)})
    return out


def nmpc_quarter_car_case(data_file: str) -> Case:
    from mr_cosim.components.control.nmpc.prediction import discretise_quarter_car, prediction_damper_force
    from mr_cosim.components.control.nmpc.quarter_car import NMPCSettings, QuarterCarNMPC
    from mr_cosim.fmus.mr_damper_fmu import load_damper_table

    params: dict[str, Any] = {
        "N_p": 3,
        "hold_samples": 4,
        "preview_spacing": 0.004,
        "data_file": data_file,
        **{f"y_scale[{i}]": v for i, v in enumerate(NMPC_CASE_SCALES, start=1)},
    }
    record = ["I_cmd", "status", "iterations", "cost", "n_solves", "n_failed"]

    def reference(case: Case, steps: list[float]) -> np.ndarray:
        p = case.parameters
        table = load_damper_table(p["data_file"], "modNVEP")
        settings = NMPCSettings(n_p=p["N_p"], hold_samples=p["hold_samples"])
        nmpc = QuarterCarNMPC(
            discretise_quarter_car(dt_s=1e-3),
            prediction_damper_force("modNVEP", table),
            8896.0,
            np.array(NMPC_CASE_SCALES),
            settings,
        )
        period, sample_t = settings.control_period_s, 1e-3 * np.arange(settings.n_samples)
        t, t_next, rows, named = 0.0, 0.0, [], {n: 0.0 for n in record}
        for dt in steps:
            if t >= t_next - 1e-9 * period:  # the documented controller grid (fmus/nmpc_quarter_car_fmu.py)
                while t_next <= t + 1e-9 * period:
                    t_next += period
                u = case.inputs(t)
                state = [u["Z_s"], u["Zdot_s"], u["Z_us"], u["Zdot_us"], u["I_eff"], u["Zdot_s"] - u["Zdot_us"], 1.0]
                knots = [u["Z_r"]] + [u[f"preview[{k}]"] for k in range(1, 31)]
                road = np.interp(sample_t, 0.004 * np.arange(31), knots)
                res = nmpc.step(np.array(state), road)
                named["n_solves"] += 1
                named.update(
                    {
                        "I_cmd": res.current_A,
                        "status": {"optimal": 0, "max_iter": 1}[res.status],
                        "iterations": res.iterations,
                        "cost": res.cost,
                    }
                )
            rows.append([float(named[n]) for n in record])
            t += dt
        return np.array(rows)

    return Case(
        "QuarterCarNMPCController",
        params,
        _nmpc_inputs,
        record,
        reference,
        [
            ("prediction", "maglev"),
            ("N_p", 0),
            ("I_passive", 2.0),
            ("y_scale[3]", -1.0),
            ("model", "BoucWen"),
            ("N_p", 40),
        ],
        exact_zoh=False,
    )


def _nmpc_full_car_inputs(t: float) -> dict[str, float]:
    from mr_cosim.components.vehicle.full_car import CORNERS

    w = 2 * math.pi * 2.5
    out = {
        "Z_b": 0.004 * math.sin(w * t),
        "phi": 0.002 * math.sin(w * t + 1.0),
        "theta": 0.001 * math.cos(w * t),
        "Zdot_b": 0.004 * w * math.cos(w * t),
        "phidot": 0.002 * w * math.cos(w * t + 1.0),
        "thetadot": -0.001 * w * math.sin(w * t),
    }
    for i, c in enumerate(CORNERS):
        road = lambda tau, i=i: 0.01 * (1 - math.cos(2 * math.pi * (3.0 + i) * tau)) / 2  # noqa: E731
        out.update(
            {
                f"Z_w_{c}": 0.003 * math.sin(2 * w * t + i),
                f"Zdot_w_{c}": 0.006 * w * math.cos(2 * w * t + i),
                f"I_eff_{c}": 0.2 + 0.1 * i,
                f"accel_sign_{c}": 1.0,
                f"v_rel_{c}": 0.004 * w * math.cos(w * t) - 0.006 * w * math.cos(2 * w * t + i),
                f"Z_r_{c}": road(t),
            }
        )
        out.update({f"preview_{c}[{k}]": road(t + k * 0.004) for k in range(1, 31)})
    return out


def nmpc_full_car_case(data_file: str) -> Case:
    from mr_cosim.components.control.nmpc.full_car import FullCarNMPC, FullCarNMPCSettings, discretise_full_car
    from mr_cosim.components.control.nmpc.prediction import prediction_damper_force
    from mr_cosim.components.vehicle.full_car import CORNERS
    from mr_cosim.fmus.mr_damper_fmu import load_damper_table

    scales = np.ones(25)
    scales[6] = 3.0  # Zdd_b, the only weighted output (Q of Section 7.3.2)
    params: dict[str, Any] = {
        "N_p": 2,
        "hold_samples": 4,
        "preview_spacing": 0.004,
        "data_file": data_file,
        **{f"y_scale[{i}]": float(v) for i, v in enumerate(scales, start=1)},
    }
    record = [f"I_cmd_{c}" for c in CORNERS] + ["status", "iterations", "cost", "n_solves"]

    def reference(case: Case, steps: list[float]) -> np.ndarray:
        p = case.parameters
        table = load_damper_table(p["data_file"], "modNVEP")
        settings = FullCarNMPCSettings(n_p=p["N_p"], hold_samples=p["hold_samples"])
        nmpc = FullCarNMPC(
            discretise_full_car(dt_s=1e-3), prediction_damper_force("modNVEP", table), 8896.0, scales, settings
        )
        period, sample_t = 4e-3, 1e-3 * np.arange(settings.n_samples)
        t, t_next, rows, named = 0.0, 0.0, [], {n: 0.0 for n in record}
        for dt in steps:
            if t >= t_next - 1e-9 * period:
                while t_next <= t + 1e-9 * period:
                    t_next += period
                u = case.inputs(t)
                state = [u[n] for n in ("Z_b", "phi", "theta", "Zdot_b", "phidot", "thetadot")]
                for base in ("Z_w", "Zdot_w", "I_eff", "v_rel"):
                    state += [u[f"{base}_{c}"] for c in CORNERS]
                state += [1.0] * 4
                road = np.vstack(
                    [
                        np.interp(
                            sample_t,
                            0.004 * np.arange(31),
                            [u[f"Z_r_{c}"]] + [u[f"preview_{c}[{k}]"] for k in range(1, 31)],
                        )
                        for c in CORNERS
                    ]
                )
                res = nmpc.step(np.array(state), road)
                named["n_solves"] += 1
                named.update({f"I_cmd_{c}": res.currents_A[i] for i, c in enumerate(CORNERS)})
                named.update(
                    {
                        "status": {"optimal": 0, "max_iter": 1}[res.status],
                        "iterations": res.iterations,
                        "cost": res.cost,
                    }
                )
            rows.append([float(named[n]) for n in record])
            t += dt
        return np.array(rows)

    return Case(
        "FullCarNMPCController",
        params,
        _nmpc_full_car_inputs,
        record,
        reference,
        [("N_p", 0), ("model", "BoucWen"), ("Q[7]", -1.0), ("R_RL", math.nan), ("y_scale[2]", -1.0)],
        exact_zoh=False,
    )


#: FMUs with a dedicated case (components reference, invalid parameters, exact-ZOH claim).
DEDICATED_CASES: tuple[str, ...] = (
    "SprungBody",
    "Wheel",
    "FullCarBody",
    "MRDamper",
    "RoadSource",
    "TyreSoil",
    "TractionController",
    "QuarterCarNMPCController",
    "FullCarNMPCController",
)


def generic_case(name: str) -> Case:
    """Default parameters, inputs held at their start values, every Real output recorded: the
    generic lifecycle/state/instance checks for an FMU without a dedicated case."""
    from mr_cosim.fmus.builder import slave_class

    variables = slave_class(name).VARIABLES
    starts = {v.name: float(v.start) for v in variables if v.causality == "input" and v.type == "Real"}
    record = [v.name for v in variables if v.causality == "output" and v.type == "Real"]

    def no_reference(case: Case, steps: list[float]) -> np.ndarray:
        raise NotImplementedError(f"{name} has no dedicated components reference in tests/fmu_support/cases.py")

    return Case(name, {}, lambda t: dict(starts), record, no_reference, [], exact_zoh=False)


def all_cases(data_file: str, plut_file: str | None = None, names: tuple[str, ...] = ()) -> dict[str, Case]:
    cases = [sprung_body_case(), wheel_case(), full_car_body_case(), mr_damper_case(data_file), road_source_case()]
    if plut_file is not None:
        cases.append(tyre_soil_case(plut_file))
        cases.append(traction_controller_case(plut_file))
    if "QuarterCarNMPCController" in names:
        cases.append(nmpc_quarter_car_case(data_file))
    if "FullCarNMPCController" in names:
        cases.append(nmpc_full_car_case(data_file))
    cases += [generic_case(n) for n in names if n not in DEDICATED_CASES]
    return {c.name: c for c in cases}
