"""Full-car plant loop (thesis Section 7.3, Fig. 7.3): the Method-2 body and four wheels
(Eqs. 4.26-4.31, exact ZOH steppers) coupled with four stateful MR dampers at the plant step,
every coupling signal held over the step (Jacobi), and its closed loop with a controller.

Units SI; corner order FL, FR, RL, RR (docs/models.md §1).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mr_cosim.components.damper.mr_damper import MRDamper
from mr_cosim.components.vehicle.full_car import (
    BODY_OUTPUTS,
    CORNERS,
    FullCarParams,
    make_body_stepper,
    make_wheel_steppers,
)

_IDX = {n: i for i, n in enumerate(BODY_OUTPUTS)}
_I_XREL = [_IDX[f"x_rel_{c}"] for c in CORNERS]
_I_VREL = [_IDX[f"v_rel_{c}"] for c in CORNERS]
_I_ZC = [_IDX[f"z_corner_{c}"] for c in CORNERS]


class FullCarPlant:
    """Method-2 full car (body + four wheels) with four MRDampers at ``dt_s`` (Jacobi)."""

    def __init__(self, dampers: tuple[MRDamper, ...], params: FullCarParams | None = None, dt_s: float = 1e-3) -> None:
        if len(dampers) != 4:
            raise ValueError("dampers: expected four MRDamper (FL, FR, RL, RR)")
        self.params = params or FullCarParams()
        self.dt_s = float(dt_s)
        self.dampers = tuple(dampers)
        self.body = make_body_stepper(self.params)
        self.wheels = make_wheel_steppers(self.params)

    def nmpc_state(self) -> np.ndarray:
        d = [dm.get_state() for dm in self.dampers]
        return np.concatenate(
            [
                self.body.state,
                [w.state[0] for w in self.wheels],
                [w.state[1] for w in self.wheels],
                [x["i_eff_A"] for x in d],
                [x["v_prev_mps"] for x in d],
                [x["accel_sign"] for x in d],
            ]
        )

    def step(self, currents_A: np.ndarray, road_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One step with currents and corner road heights held; returns (F_d(4), body outputs)."""
        zw = np.array([w.state[0] for w in self.wheels])
        vw = np.array([w.state[1] for w in self.wheels])
        y0 = self.body.output(np.concatenate([np.zeros(4), zw, vw]))
        F = np.array([self.dampers[c].force(y0[_I_XREL[c]], y0[_I_VREL[c]]) for c in range(4)])
        u_b = np.concatenate([F, zw, vw])
        y = self.body.output(u_b)
        for c in range(4):
            self.dampers[c].step(y0[_I_XREL[c]], y0[_I_VREL[c]], float(currents_A[c]), self.dt_s)
        self.body.step(u_b, self.dt_s)
        for c, w in enumerate(self.wheels):
            w.step(np.array([F[c], y[_I_ZC[c]], road_m[c]]), self.dt_s)
        return F, y


def simulate_full_car(
    plant: FullCarPlant, road, t_end_s: float, controller: Any = None, constant_current_A: float = 0.0
) -> dict[str, np.ndarray]:
    """Closed loop on a :class:`mr_cosim.components.road.profiles.FullCarRoad` (``corner_heights(t)``).

    Returns ``t_s``, body outputs ``Y`` (n x N), currents ``I`` (4 x N), forces ``F`` (4 x N),
    ``solve_time_s`` per control step, ``status``, ``energy_J`` (sum over corners, Eq. 8.2).
    """
    dt = plant.dt_s
    n = int(round(t_end_s / dt))
    e0 = sum(d.energy_J for d in plant.dampers)
    Y, currents, F = np.zeros((len(BODY_OUTPUTS), n)), np.zeros((4, n)), np.zeros((4, n))
    cur = np.full(4, float(constant_current_A))
    times, status = [], []
    if controller is not None:
        controller.reset()
        hold, ns = controller.settings.hold_samples, controller.settings.n_samples
    for k in range(n):
        t = k * dt
        if controller is not None and k % hold == 0:
            prev = road.corner_heights(t + dt * np.arange(ns)).T
            res = controller.step(plant.nmpc_state(), prev)
            cur = res.currents_A
            times.append(res.solve_time_s)
            status.append(res.status)
        F[:, k], Y[:, k] = plant.step(cur, road.corner_heights(t))
        currents[:, k] = cur
    return {
        "t_s": dt * np.arange(n),
        "Y": Y,
        "I": currents,
        "F": F,
        "solve_time_s": np.asarray(times),
        "status": status,
        "energy_J": sum(d.energy_J for d in plant.dampers) - e0,
    }
