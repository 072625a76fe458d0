"""Quarter-car plant loop for the NMPC: open-loop replay and closed-loop simulation.

Plant (thesis Fig. 4.3 / Fig. 6.4): the vehicle engineer's Method-2 subsystems
(:func:`mr_cosim.components.vehicle.quarter_car.make_sprung_stepper`, :func:`make_unsprung_stepper`,
exact ZOH, Eqs. 4.6-4.9) and the damper engineer's stateful
:class:`mr_cosim.components.damper.mr_damper.MRDamper`, coupled at the plant step ``dt_s`` (1 ms) with every
coupling signal held over the step (Jacobi):

1. ``F_k = damper.force(x_rel_k, v_rel_k)`` -- force at the present state (effective current
   ``i_eff|k``, acceleration sign from ``v_rel_k`` against the previous step);
2. ``damper.step(x_rel_k, v_rel_k, I_k, dt)`` advances the current lag, hysteresis memory and
   energy (Eq. 8.2);
3. sprung ``[F_k, Z_us_k, Zdot_us_k]`` and unsprung ``[F_k, Z_s_k, Z_r_k]`` subsystems advance
   one ZOH step.

The controller (``QuarterCarNMPC``) runs every ``hold_samples`` plant steps (dual-rate: 10 ms)
and its output is held in between (Eq. 6.8).  It measures the vehicle states, reads the
damper's current-lag and hysteresis state (the controller knows the current it commanded, so
its own copy of the lag model would be identical) and previews the road
``Z_r(t_k + j dt), j = 0 .. N-1`` (:func:`mr_cosim.components.road.preview.preview_heights`,
``first_index = 0``).  MRPassive soft / hard is the same loop with a constant current.

Units: SI (m, m/s, m/s^2, N, A, s, J).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mr_cosim.components.control.nmpc.prediction import N_STATE
from mr_cosim.components.control.nmpc.quarter_car import QuarterCarNMPC, output_scales
from mr_cosim.components.damper.mr_damper import MRDamper
from mr_cosim.components.road.preview import preview_heights
from mr_cosim.components.vehicle.quarter_car import QuarterCarParams, make_sprung_stepper, make_unsprung_stepper

#: Recorded per-sample signals of :class:`PlantRecord`.
SIGNALS: tuple[str, ...] = (
    "t_s",
    "Z_s_m",
    "Zdot_s_mps",
    "Z_us_m",
    "Zdot_us_mps",
    "Zddot_s_mps2",
    "F_d_N",
    "i_cmd_A",
    "i_eff_A",
    "Z_r_m",
)


@dataclass
class PlantRecord:
    """Sampled plant signals (one value per plant step, at the start of the step),
    electrical energy of the run (Eq. 8.2) [J] and controller statistics (one value per
    control step)."""

    signals: dict[str, np.ndarray]
    energy_J: float
    solve_time_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    status: list[str] = field(default_factory=list)
    iterations: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    wall_time_s: float = 0.0

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    @property
    def real_time_factor(self) -> float:
        """Simulated time / wall time of the whole run (> 1: faster than real time)."""
        t = self.signals["t_s"]
        sim = float(t[-1] - t[0] + (t[1] - t[0])) if t.size > 1 else 0.0
        return sim / self.wall_time_s if self.wall_time_s > 0 else float("inf")


class QuarterCarPlant:
    """Method-2 quarter car + MR damper stepped at ``dt_s`` (see module docstring)."""

    def __init__(
        self,
        damper: MRDamper,
        params: QuarterCarParams | None = None,
        dt_s: float = 1e-3,
        state0: np.ndarray | None = None,
    ) -> None:
        if not (np.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s: expected a positive plant step in s, got {dt_s}")
        self.params = params or QuarterCarParams()
        self.dt_s = float(dt_s)
        self.damper = damper
        self.sprung = make_sprung_stepper(self.params)
        self.unsprung = make_unsprung_stepper(self.params)
        if state0 is not None:
            x = np.asarray(state0, dtype=float).ravel()
            if x.size != 4:
                raise ValueError(f"state0: expected [Z_s, Zdot_s, Z_us, Zdot_us], got {x.size} values")
            self.sprung.state = x[0:2]
            self.unsprung.state = x[2:4]

    def nmpc_state(self) -> np.ndarray:
        """Controller measurement in :data:`mr_cosim.components.control.nmpc.prediction.STATE_NAMES` order."""
        d = self.damper.get_state()
        out = np.empty(N_STATE)
        out[0:2] = self.sprung.state
        out[2:4] = self.unsprung.state
        out[4], out[5], out[6] = d["i_eff_A"], d["v_prev_mps"], d["accel_sign"]
        return out

    def step(self, i_cmd_A: float, z_r_m: float) -> tuple[float, float]:
        """One plant step with current ``i_cmd_A`` and road ``z_r_m`` held; returns
        ``(F_d [N], Zddot_s [m/s^2])`` at the start of the step."""
        zs, vs = self.sprung.state
        zus, vus = self.unsprung.state
        x_rel, v_rel = zs - zus, vs - vus
        f_d = self.damper.force(x_rel, v_rel)
        u_s = np.array([f_d, zus, vus])
        zdd_s = float(self.sprung.output(u_s)[6])
        self.damper.step(x_rel, v_rel, i_cmd_A, self.dt_s)
        self.sprung.step(u_s, self.dt_s)
        self.unsprung.step(np.array([f_d, zs, z_r_m]), self.dt_s)
        return f_d, zdd_s


def _record(n: int) -> dict[str, np.ndarray]:
    return {name: np.zeros(n) for name in SIGNALS}


def _store(rec: dict[str, np.ndarray], k: int, t: float, plant: QuarterCarPlant, i_cmd: float, z_r: float) -> None:
    zs, vs = plant.sprung.state
    zus, vus = plant.unsprung.state
    rec["t_s"][k], rec["Z_s_m"][k], rec["Zdot_s_mps"][k] = t, zs, vs
    rec["Z_us_m"][k], rec["Zdot_us_mps"][k] = zus, vus
    rec["i_cmd_A"][k], rec["i_eff_A"][k], rec["Z_r_m"][k] = i_cmd, plant.damper.i_eff_A, z_r


def simulate_open_loop(plant: QuarterCarPlant, currents_A: np.ndarray, road_m: np.ndarray) -> PlantRecord:
    """Replay a given current sequence and sampled road (one value per plant step).

    This is the plant the NMPC prediction must reproduce (same inputs, same damper code,
    same discretisation).
    """
    cur = np.asarray(currents_A, dtype=float).ravel()
    road = np.asarray(road_m, dtype=float).ravel()
    if cur.size != road.size:
        raise ValueError(f"currents_A ({cur.size}) and road_m ({road.size}) must have one value per plant step each")
    rec = _record(cur.size)
    e0 = plant.damper.energy_J
    t0 = time.perf_counter()
    for k in range(cur.size):
        _store(rec, k, k * plant.dt_s, plant, cur[k], road[k])
        rec["F_d_N"][k], rec["Zddot_s_mps2"][k] = plant.step(cur[k], road[k])
    return PlantRecord(rec, plant.damper.energy_J - e0, wall_time_s=time.perf_counter() - t0)


def simulate_closed_loop(
    plant: QuarterCarPlant,
    road: Any,
    t_end_s: float,
    controller: QuarterCarNMPC | None = None,
    constant_current_A: float = 0.0,
) -> PlantRecord:
    """Closed-loop run over ``[0, t_end_s)`` on ``road`` (anything with ``height(t)``).

    With ``controller=None`` the damper gets ``constant_current_A`` (MRPassive soft 0 A /
    hard 1 A, Section 6.2).  Otherwise the NMPC is called every
    ``controller.settings.hold_samples`` plant steps with the plant measurement and the road
    preview, its current held in between (Eq. 6.8).  The plant continues from its present
    state (run a flat road first to start from the passive equilibrium); time restarts at 0.
    """
    if not (np.isfinite(t_end_s) and t_end_s > 0):
        raise ValueError(f"t_end_s: expected a positive end time in s, got {t_end_s}")
    dt = plant.dt_s
    n = int(round(t_end_s / dt))
    rec = _record(n)
    times, status, iters = [], [], []
    i_cmd = float(constant_current_A)
    if controller is not None:
        if abs(controller.settings.dt_s - dt) > 1e-12:
            raise ValueError(f"controller dt_s ({controller.settings.dt_s}) must equal the plant step ({dt})")
        controller.reset()
        hold, n_prev = controller.settings.hold_samples, controller.settings.n_samples
    e0 = plant.damper.energy_J
    t_wall = time.perf_counter()
    for k in range(n):
        t = k * dt
        if controller is not None and k % hold == 0:
            res = controller.step(plant.nmpc_state(), preview_heights(road, t, n_prev, dt, first_index=0))
            i_cmd = res.current_A
            times.append(res.solve_time_s)
            status.append(res.status)
            iters.append(res.iterations)
        z_r = float(road.height(t))
        _store(rec, k, t, plant, i_cmd, z_r)
        rec["F_d_N"][k], rec["Zddot_s_mps2"][k] = plant.step(i_cmd, z_r)
    wall = time.perf_counter() - t_wall
    return PlantRecord(rec, plant.damper.energy_J - e0, np.asarray(times), status, np.asarray(iters, dtype=int), wall)


def record_outputs(rec: PlantRecord) -> np.ndarray:
    """The seven sprung-system outputs of Eq. 4.7 (7 x N) from a plant record."""
    zs, zus = rec["Z_s_m"], rec["Z_us_m"]
    vs, vus = rec["Zdot_s_mps"], rec["Zdot_us_mps"]
    return np.vstack([zs, zus, zs - zus, vs, vus, vs - vus, rec["Zddot_s_mps2"]])


def passive_output_scales(plant: QuarterCarPlant, road: Any, t_end_s: float, current_A: float = 0.0) -> np.ndarray:
    """Eq. 6.20 normalisation: twice the absolute maxima of the MRPassive response.

    Runs ``plant`` (from its present state) at constant ``current_A`` over ``road`` for
    ``t_end_s`` and applies :func:`mr_cosim.components.control.nmpc.quarter_car.output_scales`.
    """
    return output_scales(record_outputs(simulate_closed_loop(plant, road, t_end_s, constant_current_A=current_A)))
