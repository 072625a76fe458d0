"""Write the scenario files of the thesis's simulation studies (Chapter 8, Section 5.6).

``python scenarios/studies/make_studies.py`` regenerates every ``scenarios/studies/*.json`` (and
``scenarios/offroad_slope_passive.json``) from the templates below, so the cases of one study
differ only in what the study varies.  Which cases exist and which are still missing is listed
in ``docs/studies.md``.

Common settings: plant step 1 ms, controllers at 10 ms with ZOH (dual rate, Eq. 6.8), plant damper
modNVEP (the thesis's plant model, Section 8.3.1; the Linear Damping cases use the linear damper; Studies 1
and 2 use the tables fitted to the synthetic measured RD-8041, :func:`measured_damper`), bump 0.02 m from 0.4 s (Eq. 8.1), quarter car
Table 8.1, full car Table 8.2, KPIs of Eqs. 6.1/6.2, energy Eq. 8.2, 2 % settling time.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
SCENARIOS = HERE.parent
MPH30, MPH50, KMH90 = 13.4112, 22.352, 25.0
OMEGA_PROFILE_1 = 20.8325  # rad/s, Section 5.2
CORNERS = ("FL", "FR", "RL", "RR")
NMPC_MODELS = ("NonlinHBV", "modNonlinHBV", "NVEP", "modNVEP")
#: Studies 1 and 2 (Section 8.3's arrangement): every damper model fitted to the synthetic measured
#: RD-8041 (components/damper/measured.py; cosim fit-damper --measured), the plant damper the
#: model that fits those tests best (the file's "plant_model"; tests/test_study_scenarios.py checks
#: it), the NMPC predicting with each of the four models fitted to the same tests.
MEASURED_DAMPER_FILE = "damper_rd8041_measured.json"
MEASURED_PLANT_MODEL = "BoucWen"
#: KPIs in both units: Eqs. 6.1/6.2 on m/s^2 (as written) and on g (the convention Table 8.8's
#: levels imply; docs/studies.md, "KPI units").
KPI_G = [
    {"name": "KPI1_g", "kind": "kpi1", "signal": "{sig}", "options": {"acceleration_unit": "g"}},
    {"name": "KPI2_g", "kind": "kpi2", "signal": "{sig}", "options": {"acceleration_unit": "g"}},
]


def _kpi_g(signal: str) -> list[dict[str, Any]]:
    return [{**k, "signal": signal} for k in KPI_G]


def measured_damper(doc: dict[str, Any]) -> dict[str, Any]:
    """Switch a Study 1/2 scenario to the measured RD-8041: plant damper(s) and the NMPC's tables."""
    for comp in doc["components"].values():
        if comp["fmu"] == "MRDamper":
            params = comp.setdefault("parameters", {})
            if params.get("model") != "Linear":
                params["model"] = MEASURED_PLANT_MODEL
            params["data_file"] = MEASURED_DAMPER_FILE
        elif comp["fmu"] in ("QuarterCarNMPCController", "FullCarNMPCController"):
            comp["parameters"]["data_file"] = MEASURED_DAMPER_FILE
    plant = f"{MEASURED_PLANT_MODEL} (fitted to the measured RD-8041)"
    doc["description"] = (
        doc["description"]
        .replace("modNVEP MR damper plant", f"{plant} MR damper plant")
        .replace("modNVEP MR damper", f"{plant} MR damper")
        .replace("modNVEP dampers", f"{plant} dampers")
    )
    sig = "body.Zdd_s" if "body.Zdd_s" in doc["recording"]["signals"] else "body.Zdd_b"
    doc["kpis"] = doc["kpis"][:2] + _kpi_g(sig) + doc["kpis"][2:]
    doc["description"] += (
        f" Damper tables: {MEASURED_DAMPER_FILE} (every model fitted to the synthetic measured RD-8041)."
    )
    return doc


ITERATIVE = {"name": "iterative", "acceleration": "iqn-ils", "rtol": 1e-6, "atol": 1e-9, "max_iterations": 20}
#: Off-road coupling of scenarios/offroad_slope*.json (the NMPC slope runs): the quasi-static tyre
#: unblended, IQN-ILS secant pairs of the last 2 macro steps reused, 30 iterations -- used for every off-road
#: case here so the passive, PID and NMPC runs differ only in the controller.
ITERATIVE_OFFROAD = {**ITERATIVE, "max_iterations": 30, "reuse_steps": 2, "unblended": ["tyre"]}

#: Controller parameters per case label.  PID and adaptive PID gains are the ones ``cosim tune``
#: found for the quarter car (Eqs. 6.3 and 6.7, seed 0), copied from
#: scenarios/controllers/quarter_car_pid.json and quarter_car_adaptive_pid.json; the full-car PID
#: starts from the same gains (as scenarios/controllers/full_car_pid.json does).
PID_GAINS = {"K_P": 0.07327, "K_I": 2.933116, "K_D": 0.018434}
ADAPTIVE_PID_GAINS = {
    "P1": 0.0141047,
    "P2": 0.0167976,
    "P3": 0.131891,
    "I1": 0.133176,
    "I2": 1.5636,
    "I3": 2.86986,
    "D1": 0.0198935,
    "D2": 0.00802943,
    "D3": 0.0187864,
}
QC_CONTROLLERS: dict[str, dict[str, Any]] = {
    "mrpassive": {"mode": "passive_soft"},
    "pid": {"mode": "pid", **PID_GAINS},
    "adaptive_pid": {"mode": "adaptive_pid", **ADAPTIVE_PID_GAINS},
}
FC_CONTROLLERS: dict[str, dict[str, Any]] = {
    "mrpassive": {"mode": "passive_soft"},
    "pid": {"mode": "pid", **PID_GAINS},
}
LABELS = {"mrpassive": "MRPassive", "pid": "PID", "adaptive_pid": "Adaptive PID"}


def _c(a: str, b: str) -> dict[str, str]:
    return {"from": a, "to": b}


def nmpc_controller(model: str, n_p: int, hold_samples: int) -> dict[str, Any]:
    """QuarterCarNMPCController parameters: on-road prediction (Fig. 6.5), ``model`` in the
    prediction, N_p steps each held ``hold_samples`` plant samples (1 = millisecond NMPC,
    10 = dual rate), preview one point per controller step, 35 iterations (Section 6.6).
    ``sr_measured`` (the off-road prediction's measured-slip input) is unused on the road: a constant 0."""
    return {
        "prediction": "on_road",
        "N_p": n_p,
        "hold_samples": hold_samples,
        "dt": 0.001,
        "max_iter": 35,
        "model": model,
        "preview_spacing": 0.001 * hold_samples,
        "sr_measured": 0.0,
    }


def full_car_nmpc(model: str, n_p: int) -> dict[str, Any]:
    """FullCarNMPCController parameters of Sections 8.3.2/8.4.2: dual rate (each of the N_p moves held
    10 plant samples of 1 ms), preview every 10 ms, ``model`` in the prediction, 35 iterations; Q, R
    (Section 7.3.2) and the automatic output normalisation are the FMU's defaults."""
    return {"N_p": n_p, "hold_samples": 10, "dt": 0.001, "max_iter": 35, "model": model, "preview_spacing": 0.01}


def quarter_car(
    name: str, description: str, road: dict[str, Any], controller: dict[str, Any], stop_time: float = 5.0
) -> dict[str, Any]:
    """On-road quarter car (Fig. 4.3) with a QuarterCarController at 10 ms, or (``controller``
    with ``prediction``) a QuarterCarNMPCController stepped every ``hold_samples`` ms with the
    road preview wired (``no_preview``: every preview input sees the road under the wheel now)."""
    if "prediction" in controller:
        return _qc_nmpc(name, description, road, controller, stop_time)
    return {
        "$schema": "../scenario.schema.json",
        "name": name,
        "description": description,
        "start_time": 0.0,
        "stop_time": stop_time,
        "step": 0.001,
        "components": {
            "road": {"fmu": "RoadSource", "parameters": road},
            "wheel": {"fmu": "Wheel"},
            "body": {"fmu": "SprungBody"},
            "damper": {"fmu": "MRDamper", "parameters": {"model": "modNVEP"}},
            "ctl": {"fmu": "QuarterCarController", "step": 0.01, "parameters": controller},
        },
        "connections": [
            _c("road.Z_r", "wheel.Z_r"),
            _c("body.Z_s", "wheel.Z_s"),
            _c("wheel.Z_us", "body.Z_us"),
            _c("wheel.Zdot_us", "body.Zdot_us"),
            _c("body.x_rel", "damper.x_rel"),
            _c("body.v_rel", "damper.v_rel"),
            _c("damper.F_d", "body.F_d"),
            _c("damper.F_d", "wheel.F_d"),
            _c("body.Zdd_s", "ctl.Zdd_s"),
            _c("body.Zdot_s", "ctl.Zdot_s"),
            _c("wheel.Zdot_us", "ctl.Zdot_us"),
            _c("body.x_rel", "ctl.x_rel"),
            _c("body.v_rel", "ctl.v_rel"),
            _c("ctl.I_cmd", "damper.I_cmd"),
        ],
        "algorithm": ITERATIVE,
        "recording": {
            "signals": [
                "road.Z_r",
                "body.Z_s",
                "body.Zdd_s",
                "wheel.Z_us",
                "body.x_rel",
                "damper.F_d",
                "damper.I_eff",
                "ctl.I_cmd",
            ]
        },
        "kpis": [
            {"name": "KPI1", "kind": "kpi1", "signal": "body.Zdd_s"},
            {"name": "KPI2", "kind": "kpi2", "signal": "body.Zdd_s"},
            {"name": "settling_time", "kind": "settling_time", "signal": "body.Z_s", "options": {"t_start_s": 0.4}},
            {"name": "energy", "kind": "energy", "signal": "damper.I_eff"},
            {"name": "Zdd_s_rms", "kind": "rms", "signal": "body.Zdd_s"},
            {"name": "Zdd_s_peak", "kind": "peak", "signal": "body.Zdd_s"},
            {"name": "Wk_rms", "kind": "wk_rms", "signal": "body.Zdd_s"},
            {"name": "x_rel_peak", "kind": "peak", "signal": "body.x_rel"},
        ],
        "plots": [
            {"title": "sprung acceleration", "signals": ["body.Zdd_s"], "fft": True},
            {"title": "displacements", "signals": ["road.Z_r", "body.Z_s", "wheel.Z_us"], "fft": False},
            {"title": "current", "signals": ["ctl.I_cmd", "damper.I_eff"], "fft": False},
        ],
    }


def _qc_nmpc(
    name: str, description: str, road: dict[str, Any], controller: dict[str, Any], stop_time: float
) -> dict[str, Any]:
    params = dict(controller)
    no_preview = params.pop("no_preview", False)
    doc = quarter_car(
        name, description, {**road, "preview_spacing": params["preview_spacing"]}, {"mode": "passive_soft"}, stop_time
    )
    doc["components"]["ctl"] = {
        "fmu": "QuarterCarNMPCController",
        "step": 0.001 * params["hold_samples"],
        "parameters": params,
    }
    conns = [c for c in doc["connections"] if not c["to"].startswith("ctl.")]
    conns += [
        _c("body.Z_s", "ctl.Z_s"),
        _c("body.Zdot_s", "ctl.Zdot_s"),
        _c("wheel.Z_us", "ctl.Z_us"),
        _c("wheel.Zdot_us", "ctl.Zdot_us"),
        _c("damper.I_eff", "ctl.I_eff"),
        _c("damper.accel_sign", "ctl.accel_sign"),
        _c("road.Z_r", "ctl.Z_r"),
    ]
    conns += [_c("road.Z_r" if no_preview else f"road.preview[{k}]", f"ctl.preview[{k}]") for k in range(1, 31)]
    doc["connections"] = conns
    # the plant iterates, the controller samples it: an NMPC stepped every 1 ms is a base-rate
    # member of the body -> controller -> damper cycle, and inside the group its command (an
    # optimiser's, with active-set switches) made 7-93 of 5000 steps end unconverged
    doc["algorithm"] = {**ITERATIVE, "group": ["wheel", "body", "damper"]}
    return doc


def full_car(
    name: str, description: str, road: dict[str, Any], controller: dict[str, Any], stop_time: float = 5.0
) -> dict[str, Any]:
    """7-DoF full car (Fig. 4.6): FullCarBody, four Wheels and MRDampers, FullCarController at 10 ms, or
    (``controller`` with ``N_p``) a FullCarNMPCController (Section 7.3) stepped every ``hold_samples`` ms
    with the road preview of each axle (front corners from ``road``, rear ones from ``road_rear``, a
    second RoadSource with ``rear_axle = true``; the plant's rear wheels keep ``road.Z_r_rear``)."""
    masses = {"FL": 35.0, "FR": 35.0, "RL": 32.0, "RR": 32.0}
    springs = {"FL": 130e3, "FR": 130e3, "RL": 123e3, "RR": 123e3}
    comps: dict[str, Any] = {"road": {"fmu": "RoadSource", "parameters": road}, "body": {"fmu": "FullCarBody"}}
    conns = []
    for c in CORNERS:
        comps[f"wheel_{c}"] = {
            "fmu": "Wheel",
            "parameters": {
                "m_us": masses[c],
                "K_c": springs[c],
                "K_t": 270e3,
                "spring_ratio": 0.65,
                "damper_ratio": 0.65,
            },
        }
        comps[f"damper_{c}"] = {"fmu": "MRDamper", "parameters": {"model": "modNVEP"}}
        road_out = "road.Z_r" if c.startswith("F") else "road.Z_r_rear"
        conns += [
            _c(road_out, f"wheel_{c}.Z_r"),
            _c(f"body.z_corner_{c}", f"wheel_{c}.Z_s"),
            _c(f"wheel_{c}.Z_us", f"body.Z_w_{c}"),
            _c(f"wheel_{c}.Zdot_us", f"body.Zdot_w_{c}"),
            _c(f"body.x_rel_{c}", f"damper_{c}.x_rel"),
            _c(f"body.v_rel_{c}", f"damper_{c}.v_rel"),
            _c(f"damper_{c}.F_d", f"body.F_d_{c}"),
            _c(f"damper_{c}.F_d", f"wheel_{c}.F_d"),
        ]
    if "N_p" in controller:
        comps["road"]["parameters"] = {**road, "preview_spacing": controller["preview_spacing"]}
        comps["road_rear"] = {"fmu": "RoadSource", "parameters": {**comps["road"]["parameters"], "rear_axle": True}}
        comps["ctl"] = {
            "fmu": "FullCarNMPCController",
            "step": 0.001 * controller["hold_samples"],
            "parameters": controller,
        }
        conns += [_c(f"body.{n}", f"ctl.{n}") for n in ("Z_b", "phi", "theta", "Zdot_b", "phidot", "thetadot")]
        for c in CORNERS:
            src = "road" if c.startswith("F") else "road_rear"
            conns += [
                _c(f"wheel_{c}.Z_us", f"ctl.Z_w_{c}"),
                _c(f"wheel_{c}.Zdot_us", f"ctl.Zdot_w_{c}"),
                _c(f"damper_{c}.I_eff", f"ctl.I_eff_{c}"),
                _c(f"damper_{c}.accel_sign", f"ctl.accel_sign_{c}"),
                _c(f"body.v_rel_{c}", f"ctl.v_rel_{c}"),
                _c(f"{src}.Z_r", f"ctl.Z_r_{c}"),
                _c(f"ctl.I_cmd_{c}", f"damper_{c}.I_cmd"),
            ]
            conns += [_c(f"{src}.preview[{k}]", f"ctl.preview_{c}[{k}]") for k in range(1, 31)]
    else:
        comps["ctl"] = {"fmu": "FullCarController", "step": 0.01, "parameters": controller}
        conns += [_c("body.Zdd_b", "ctl.Zdd_b"), _c("body.phidd", "ctl.phidd"), _c("body.thetadd", "ctl.thetadd")]
        for c in CORNERS:
            conns += [
                _c(f"body.x_rel_{c}", f"ctl.x_rel_{c}"),
                _c(f"body.v_rel_{c}", f"ctl.v_rel_{c}"),
                _c(f"ctl.I_cmd_{c}", f"damper_{c}.I_cmd"),
            ]
    return {
        "$schema": "../scenario.schema.json",
        "name": name,
        "description": description,
        "start_time": 0.0,
        "stop_time": stop_time,
        "step": 0.001,
        "components": comps,
        "connections": conns,
        "algorithm": ITERATIVE,
        "recording": {
            "signals": [
                "road.Z_r",
                "road.Z_r_rear",
                "body.Z_b",
                "body.phi",
                "body.theta",
                "body.Zdd_b",
                "body.phidd",
                "body.thetadd",
            ]
            + [f"damper_{c}.I_eff" for c in CORNERS]
        },
        "kpis": [
            {"name": "KPI1", "kind": "kpi1", "signal": "body.Zdd_b"},
            {"name": "KPI2", "kind": "kpi2", "signal": "body.Zdd_b"},
            {"name": "settling_time", "kind": "settling_time", "signal": "body.Z_b", "options": {"t_start_s": 0.4}},
        ]
        + [{"name": f"energy_{c}", "kind": "energy", "signal": f"damper_{c}.I_eff"} for c in CORNERS]
        + [
            {"name": "Zdd_b_rms", "kind": "rms", "signal": "body.Zdd_b"},
            {"name": "Zdd_b_peak", "kind": "peak", "signal": "body.Zdd_b"},
            {"name": "phidd_peak", "kind": "peak", "signal": "body.phidd"},
        ],
        "plots": [
            {"title": "body accelerations", "signals": ["body.Zdd_b", "body.phidd", "body.thetadd"], "fft": True},
            {"title": "body heave and pitch", "signals": ["body.Z_b", "body.phi"], "fft": False},
        ],
    }


def offroad_nmpc(soil: str, slope_rad: float) -> dict[str, Any]:
    """QuarterCarNMPCController of scenarios/offroad_slope.json (Study 3, Section 6.6.4): off-road
    prediction on ``soil`` (its P-LUT), dual rate (N_p = 10 moves of 10 ms, 10 preview steps 10 ms
    apart), modNVEP, 35 iterations, the sinkage geometry on the terrain slope; the measured slip
    comes from tyre.slip."""
    return {
        "prediction": "off_road",
        "N_p": 10,
        "hold_samples": 10,
        "dt": 0.001,
        "max_iter": 35,
        "model": "modNVEP",
        "preview_spacing": 0.01,
        "slope": slope_rad,
        **({} if soil == "dry_sand" else {"soil": soil}),
    }


def offroad(
    name: str, description: str, soil: str, slope_rad: float, controller: dict[str, Any], stop_time: float = 20.0
) -> dict[str, Any]:
    """Off-road quarter car (Fig. 5.12): TyreSoil replaces the Wheel; flat terrain profile, wheel
    angular velocity profile 1 from standstill; QuarterCarController at 10 ms, or (``controller``
    with ``prediction``) the off-road NMPC wired as scenarios/offroad_slope.json (state, current,
    road, measured slip ``tyre.slip -> controller.sr_measured`` and the terrain preview)."""
    if "prediction" in controller:
        doc = offroad(name, description, soil, slope_rad, QC_CONTROLLERS["mrpassive"], stop_time)
        doc["components"]["terrain"]["parameters"]["preview_spacing"] = controller["preview_spacing"]
        doc["components"]["controller"] = {"fmu": "QuarterCarNMPCController", "step": 0.01, "parameters": controller}
        conns = [c for c in doc["connections"] if not c["to"].startswith("controller.")]
        conns += [
            _c("body.Z_s", "controller.Z_s"),
            _c("body.Zdot_s", "controller.Zdot_s"),
            _c("tyre.Z_us", "controller.Z_us"),
            _c("tyre.Zdot_us", "controller.Zdot_us"),
            _c("damper.I_eff", "controller.I_eff"),
            _c("damper.accel_sign", "controller.accel_sign"),
            _c("terrain.Z_r", "controller.Z_r"),
            _c("tyre.slip", "controller.sr_measured"),
        ]
        conns += [_c(f"terrain.preview[{k}]", f"controller.preview[{k}]") for k in range(1, 31)]
        doc["connections"] = conns
        doc["recording"]["signals"] += ["controller.status", "controller.solve_time"]
        return doc
    return {
        "$schema": "../scenario.schema.json",
        "name": name,
        "description": description,
        "start_time": 0.0,
        "stop_time": stop_time,
        "step": 0.001,
        "components": {
            "terrain": {"fmu": "RoadSource", "parameters": {"road_type": "flat"}},
            "tyre": {
                "fmu": "TyreSoil",
                "parameters": {"soil": soil, "slope": slope_rad, "omega": OMEGA_PROFILE_1, "V_x0": 0.0},
            },
            "body": {"fmu": "SprungBody"},
            "damper": {"fmu": "MRDamper", "parameters": {"model": "modNVEP"}},
            "controller": {"fmu": "QuarterCarController", "step": 0.01, "parameters": controller},
        },
        "connections": [
            _c("terrain.Z_r", "tyre.Z_r"),
            _c("body.Z_s", "tyre.Z_s"),
            _c("damper.F_d", "tyre.F_d"),
            _c("tyre.Z_us", "body.Z_us"),
            _c("tyre.Zdot_us", "body.Zdot_us"),
            _c("damper.F_d", "body.F_d"),
            _c("body.x_rel", "damper.x_rel"),
            _c("body.v_rel", "damper.v_rel"),
            _c("body.Zdd_s", "controller.Zdd_s"),
            _c("body.Zdot_s", "controller.Zdot_s"),
            _c("tyre.Zdot_us", "controller.Zdot_us"),
            _c("body.x_rel", "controller.x_rel"),
            _c("body.v_rel", "controller.v_rel"),
            _c("controller.I_cmd", "damper.I_cmd"),
        ],
        "algorithm": ITERATIVE_OFFROAD,
        "recording": {
            "signals": [
                "body.Z_s",
                "body.Zdd_s",
                "tyre.Z_us",
                "tyre.z0",
                "tyre.F_x",
                "tyre.V_x",
                "tyre.slip",
                "body.x_rel",
                "damper.F_d",
                "damper.I_eff",
                "controller.I_cmd",
            ]
        },
        "kpis": [
            {"name": "KPI1", "kind": "kpi1", "signal": "body.Zdd_s"},
            {"name": "KPI2", "kind": "kpi2", "signal": "body.Zdd_s"},
            {"name": "energy", "kind": "energy", "signal": "damper.I_eff"},
            {"name": "Zdd_s_rms", "kind": "rms", "signal": "body.Zdd_s"},
            {"name": "Zdd_s_peak", "kind": "peak", "signal": "body.Zdd_s"},
            {"name": "Wk_rms", "kind": "wk_rms", "signal": "body.Zdd_s"},
            {"name": "Z_us_peak", "kind": "peak", "signal": "tyre.Z_us"},
            {"name": "sinkage_final", "kind": "final", "signal": "tyre.z0"},
            {"name": "slip_final", "kind": "final", "signal": "tyre.slip"},
            {"name": "speed_final", "kind": "final", "signal": "tyre.V_x"},
        ],
        "plots": [
            {"title": "sprung acceleration", "signals": ["body.Zdd_s"], "fft": True},
            {"title": "vertical motion", "signals": ["body.Z_s", "tyre.Z_us"], "fft": False},
            {"title": "longitudinal", "signals": ["tyre.V_x", "tyre.slip"], "fft": False},
        ],
    }


def study_files() -> dict[Path, dict[str, Any]]:
    files: dict[Path, dict[str, Any]] = {}
    tests = {
        "test1_step30": (
            "Test 1: 0.02 m step bump at 30 mph",
            {"road_type": "step_bump", "height": 0.02, "start": 0.4, "speed": MPH30},
        ),
        "test2_step50": (
            "Test 2: 0.02 m step bump at 50 mph",
            {"road_type": "step_bump", "height": 0.02, "start": 0.4, "speed": MPH50},
        ),
        "test3_round30": (
            "Test 3: 0.02 m round bump at 30 mph",
            {"road_type": "round_bump", "height": 0.02, "start": 0.4, "speed": MPH30},
        ),
    }
    for key, (title, road) in tests.items():
        for ctl, params in QC_CONTROLLERS.items():
            files[HERE / f"study1_qc_{key}_{ctl}.json"] = quarter_car(
                f"Study 1 quarter car, {title}, {LABELS[ctl]}",
                f"Thesis Section 8.3.1 {title}: quarter car (Table 8.1, Method 2) with the modNVEP MR damper "
                f"plant, controller {LABELS[ctl]} at 10 ms (ZOH), 5 s.",
                road,
                params,
            )
    for key, (title, road) in tests.items():
        doc = quarter_car(
            f"Study 1 quarter car, {title}, Linear Damping",
            f"Thesis Section 8.3.1 {title} (Tables 8.3, 8.6, 8.8), Linear Damping case: quarter car (Table 8.1, "
            "Method 2) with the linear damper F = K_d v, K_d = 3035 N s/m (Tables 8.1/8.2, 'the linear damping "
            "of the damper when there is no current supplied'; MRDamper model 'Linear'), commanded 0 A like "
            "MRPassive (the current has no effect on the linear force), 5 s.",
            road,
            QC_CONTROLLERS["mrpassive"],
        )
        doc["components"]["damper"]["parameters"]["model"] = "Linear"
        files[HERE / f"study1_qc_{key}_linear.json"] = doc
    for key, (title, road) in tests.items():
        for model in NMPC_MODELS:
            files[HERE / f"study1_qc_{key}_nmpc_{model.lower()}.json"] = quarter_car(
                f"Study 1 quarter car, {title}, NMPC {model}",
                f"Thesis Section 8.3.1 {title}: quarter car (Table 8.1) with the modNVEP MR damper plant and the "
                f"NMPC with the {model} damper model in its prediction; N_p = 10 steps of 1 ms (millisecond "
                "NMPC, controller step 1 ms, preview every 1 ms), Q and R of Table 8.1, 35 iterations, 5 s.",
                road,
                nmpc_controller(model, 10, 1),
            )
    test1_road = tests["test1_step30"][1]
    for key, no_preview in (("preview", False), ("no_preview", True)):
        ctl = {**nmpc_controller("modNVEP", 10, 10), **({"no_preview": True} if no_preview else {})}
        files[HERE / f"study2_qc_test1_nmpc_dual_{key}.json"] = quarter_car(
            f"Study 2 quarter car, Test 1 road, NMPC modNVEP dual rate {'without' if no_preview else 'with'} preview",
            "Thesis Section 8.4.1 (Fig. 8.12): quarter car over the 30 mph 0.02 m step, NMPC (modNVEP prediction) "
            "dual rate, N_p = 10 moves of 10 ms, "
            + (
                "no preview: every preview input is the road under the wheel now (the controller sees a flat road "
                "ahead)"
                if no_preview
                else "10 preview points 10 ms apart"
            )
            + ", 5 s.",
            test1_road,
            ctl,
        )
    fc_road = {"road_type": "step_bump", "height": 0.02, "start": 0.4, "speed": KMH90, "wheelbase": 2.7}
    for ctl, params in FC_CONTROLLERS.items():
        files[HERE / f"study1_fc_step90_{ctl}.json"] = full_car(
            f"Study 1/2 full car, 0.02 m step bump at 90 km/h, {LABELS[ctl]}",
            "Thesis Sections 8.3.2 and 8.4.2: 7-DoF full car (Table 8.2; l_f = 1.2 m, l_r = 1.5 m, half "
            "tracks 0.8 m) over a 0.02 m step on both tracks (rear axle delayed by wheelbase/speed), modNVEP "
            f"dampers, controller {LABELS[ctl]} at 10 ms, 5 s.",
            fc_road,
            params,
        )
    for model in NMPC_MODELS:
        files[HERE / f"study1_fc_step90_nmpc_{model.lower()}.json"] = full_car(
            f"Study 1 full car, 0.02 m step bump at 90 km/h, NMPC {model}",
            "Thesis Section 8.3.2 (Table 8.9): 7-DoF full car (Table 8.2; l_f = 1.2 m, l_r = 1.5 m, half tracks "
            "0.8 m) over a 0.02 m step on both tracks, modNVEP dampers, full-car NMPC (Section 7.3) with the "
            f"{model} damper model in its prediction, dual rate: N_p = 2 moves of 10 ms, 2 preview steps 0.01 s "
            "apart, Q and R of Section 7.3.2, 35 iterations, 5 s.",
            fc_road,
            full_car_nmpc(model, 2),
        )
    for n_p in (3, 4, 5):
        files[HERE / f"study2_fc_step90_nmpc_modnvep_np{n_p}.json"] = full_car(
            f"Study 2 full car, 0.02 m step bump at 90 km/h, NMPC modNVEP N_p = {n_p}",
            "Thesis Section 8.4.2 (Table 8.10): 7-DoF full car (Table 8.2) over a 0.02 m step on both tracks, "
            f"modNVEP dampers, full-car NMPC (modNVEP prediction) dual rate with N_p = {n_p} moves of 10 ms and "
            f"{n_p} preview steps 0.01 s apart, Q and R of Section 7.3.2, 35 iterations, 5 s (N_p = 2 is "
            "study1_fc_step90_nmpc_modnvep.json).",
            fc_road,
            full_car_nmpc("modNVEP", n_p),
        )
    for path in list(files):
        if path.name.startswith(("study1_", "study2_")):
            files[path] = measured_damper(files[path])
    soils = {"dry_sand": "dry sand (Soil 1)", "upland_sandy_loam": "Upland sandy loam (Soil 2)"}
    nmpc_title = "NMPC (off-road prediction, dual rate, 10 preview steps)"
    for soil, title in soils.items():
        for ctl in ("mrpassive", "pid", "nmpc"):
            label = nmpc_title if ctl == "nmpc" else LABELS[ctl]
            files[HERE / f"study3_offroad_{soil}_{ctl}.json"] = offroad(
                f"Study 3 off-road quarter car on {title}, {label}",
                f"Thesis Section 8.5: quarter car on {title} (Table 5.1), flat terrain, no further disturbance; "
                "the wheel driven at angular-velocity profile 1 (20.8325 rad/s) from standstill, so slip and "
                f"sinkage change as the vehicle speeds up; controller {label} at 10 ms, 20 s.",
                soil,
                0.0,
                offroad_nmpc(soil, 0.0) if ctl == "nmpc" else QC_CONTROLLERS[ctl],
            )
    slopes = {"plus4": 4.0, "minus4": -4.0, "zero": 0.0}
    for key, deg in slopes.items():
        path = (
            SCENARIOS / "offroad_slope_passive.json" if key == "plus4" else HERE / f"offroad_slope_{key}_passive.json"
        )
        doc = offroad(
            f"off-road quarter car, dry sand, {deg:+g} deg slope, MRPassive (0 A)",
            f"Section 5.6/5.7.1 and Study 3: quarter car on dry sand (Table 5.1) on a {deg:+g} deg slope (uphill "
            "positive), wheel angular velocity profile 1 (20.8325 rad/s) from standstill, TyreSoil (P-LUT "
            "sinkage, Eq. 5.24 wheel-centre load) <-> SprungBody <-> MRDamper (modNVEP), QuarterCarController "
            "MRPassive - Soft (0 A) at 10 ms, 20 s. The MRPassive counterpart of the NMPC (dual rate, 10 preview "
            "steps) slope runs scenarios/offroad_slope{,_minus4,_flat}.json, with the same co-simulation settings.",
            "dry_sand",
            math.radians(deg),
            QC_CONTROLLERS["mrpassive"],
        )
        if key == "plus4":
            doc["$schema"] = "scenario.schema.json"
        files[path] = doc
    return files


def main() -> None:
    for path, doc in study_files().items():
        path.write_text(json.dumps(doc, indent=2) + "\n")
        print(path.relative_to(SCENARIOS.parent))


if __name__ == "__main__":
    main()
