"""Full-car NMPC controller FMU (thesis Section 7.3): four MR-damper currents with road preview.

A thin wrapper over :class:`mr_cosim.components.control.nmpc.full_car.FullCarNMPC` (prediction of Fig. 7.3,
Eqs. 7.2-7.3 with the plant's damper law and current lag per corner; cost Eq. 6.20 over the 25
body outputs of Eq. 4.29 with Q of Section 7.3.2 (1000 on the heave acceleration) and
R = diag(1, 1, 1, 1)).  Built in ``exitInitializationMode`` once per process and parameter set
(:func:`mr_cosim.fmus.nmpc_quarter_car_fmu.built_controller`).  Corners are
``FL, FR, RL, RR`` (:data:`mr_cosim.components.vehicle.full_car.CORNERS`).

**Inputs**: body states ``Z_b, phi, theta, Zdot_b, phidot, thetadot`` (FullCarBody), per corner
``Z_w_<c>``, ``Zdot_w_<c>`` (Wheel ``Z_us``/``Zdot_us``), ``I_eff_<c>``, ``accel_sign_<c>``
(MRDamper), ``v_rel_<c>`` (FullCarBody; taken as the hysteresis memory ``v_prev``, see
:mod:`mr_cosim.fmus.nmpc_quarter_car_fmu`), the road under each wheel ``Z_r_<c>`` and its preview
``preview_<c>[1]`` ... ``preview_<c>[30]`` at ``k * preview_spacing`` ahead (front corners from a
RoadSource, rear ones from a RoadSource with ``rear_axle = true``).  The prediction's road samples
at ``t + j dt, j = 0 ... N-1`` (on-road ZOH inputs, as :func:`mr_cosim.components.control.nmpc.full_car.simulate_full_car`)
are the preview knots interpolated linearly (:func:`mr_cosim.fmus.nmpc_quarter_car_fmu.road_samples`).

**Normalisation**: ``y_scale[1..25]`` for the 25 outputs; all 0 (default) = twice the passive
(``I_passive``) maxima of the plant's response to the thesis's 0.02 m step bump at ``scale_speed``
(90 km/h) on both tracks (:func:`mr_cosim.components.control.nmpc.full_car.full_car_output_scales`: unweighted
outputs that never move get 1).

**Step semantics, failure, state**: as :mod:`mr_cosim.fmus.nmpc_quarter_car_fmu` -- a controller grid of
``hold_samples * dt``, outputs ``I_cmd_<c>`` held between solves and without direct feed-through,
failures hold the last feasible currents (``status`` = 2), always finite and in bounds; the warm
start, last currents and grid time are part of the FMU state.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mr_cosim.components.control.nmpc.full_car import (
    FC_OUTPUT_NAMES,
    Q_SECTION_7_3_2,
    R_SECTION_7_3_2,
    FullCarNMPC,
    FullCarNMPCSettings,
    discretise_full_car,
    full_car_output_scales,
)
from mr_cosim.components.control.nmpc.prediction import prediction_damper_force
from mr_cosim.components.damper.mr_damper import MRDamper as DamperComponent
from mr_cosim.components.road.profiles import FlatRoad, FullCarRoad, StepBump
from mr_cosim.components.vehicle.full_car import CORNERS, FullCarParams
from mr_cosim.components.vehicle.full_car_loop import FullCarPlant, simulate_full_car
from mr_cosim.fmus.mr_damper_fmu import load_damper_table
from mr_cosim.fmus.nmpc_common import (
    N_PREVIEW_MAX,
    NMPC_MODELS,
    NMPCControllerSlave,
    built_controller,
    road_samples,
    solver_outputs,
    solver_parameters,
)
from mr_cosim.fmus.slave_base import ParameterError
from mr_cosim.fmus.variables import array_names, input_, output, parameter

BODY_INPUTS = ("Z_b", "phi", "theta", "Zdot_b", "phidot", "thetadot")
_BODY_UNITS = ("m", "rad", "rad", "m/s", "rad/s", "rad/s")
_Q_NAMES = array_names("Q", len(FC_OUTPUT_NAMES))
_SCALE_NAMES = array_names("y_scale", len(FC_OUTPUT_NAMES))
PREVIEW_NAMES = {c: array_names(f"preview_{c}", N_PREVIEW_MAX) for c in CORNERS}
NINETY_KMH_MPS = 25.0


def _corner_inputs() -> list[Any]:
    out = []
    for c in CORNERS:
        out += [
            input_(f"Z_w_{c}", 0.0, "m", f"wheel {c} displacement from static equilibrium"),
            input_(f"Zdot_w_{c}", 0.0, "m/s", f"wheel {c} velocity"),
            input_(f"I_eff_{c}", 0.0, "A", f"effective (lagged) damper current {c}"),
            input_(f"accel_sign_{c}", 1.0, "1", f"damper {c} acceleration sign (NonlinHBV prediction only)"),
            input_(f"v_rel_{c}", 0.0, "m/s", f"damper {c} deflection rate (hysteresis memory)"),
            input_(f"Z_r_{c}", 0.0, "m", f"road height under wheel {c} now"),
        ]
        out += [
            input_(n, 0.0, "m", f"previewed road height under wheel {c}, {k} preview_spacing ahead")
            for k, n in enumerate(PREVIEW_NAMES[c], start=1)
        ]
    return out


class FullCarNMPCController(NMPCControllerSlave):
    """Full-car NMPC of the four MR-damper currents with road preview (thesis Section 7.3)."""

    DESCRIPTION = "Full-car NMPC of the four MR damper currents with road preview, dual rate (thesis Sec. 7.3)"
    VARIABLES = (
        parameter(
            "N_p", 3, "1", "prediction steps at the controller rate (thesis N_p, Table 8.10: 2 ... 5)", type="Integer"
        ),
        parameter("hold_samples", 10, "1", "prediction samples each move is held (10 = dual rate)", type="Integer"),
        parameter("n_moves_max", 10, "1", "control-horizon cap per corner", type="Integer"),
        parameter("dt", 1e-3, "s", "prediction sample time (plant step)"),
        *(
            parameter(n, float(q), "1", f"output weight Q of {FC_OUTPUT_NAMES[i]} (Section 7.3.2)")
            for i, (n, q) in enumerate(zip(_Q_NAMES, Q_SECTION_7_3_2))
        ),
        *(
            parameter(f"R_{c}", float(r), "1", f"move weight R of corner {c} [1/A2] (Section 7.3.2)")
            for c, r in zip(CORNERS, R_SECTION_7_3_2)
        ),
        *(
            parameter(
                n,
                0.0,
                "1",
                f"normalisation of {FC_OUTPUT_NAMES[i]} in Eq. 6.20 (SI unit of the output); "
                "all 0 = twice the passive bump-response maxima",
            )
            for i, n in enumerate(_SCALE_NAMES)
        ),
        parameter(
            "scale_speed",
            NINETY_KMH_MPS,
            "m/s",
            "vehicle speed of the bump response that sets the automatic normalisation",
        ),
        *solver_parameters("Eq. 7.1, Section 3.5"),
        parameter("wheelbase", 2.7, "m", "axle distance of the automatic-normalisation bump response"),
        *(input_(n, 0.0, u, f"body state {n}") for n, u in zip(BODY_INPUTS, _BODY_UNITS)),
        *_corner_inputs(),
        *(
            output(
                f"I_cmd_{c}",
                "A",
                f"commanded damper current {c}: first optimal move, held until the next solve, in [I_min, I_max]",
            )
            for c in CORNERS
        ),
        *solver_outputs("currents"),
    )

    def _settings(self) -> FullCarNMPCSettings:
        q = tuple(self.positive(n, allow_zero=True) for n in _Q_NAMES)
        if not any(w > 0 for w in q):
            raise ParameterError("Q", "at least one output weight Q[1..25] > 0", 0.0)
        return FullCarNMPCSettings(
            q=q, r=tuple(self.positive(f"R_{c}", allow_zero=True) for c in CORNERS), **self.horizon_settings()
        )

    def _scales(self, table: Any, model: str, s: FullCarNMPCSettings, tau: float, f_max: float) -> np.ndarray:
        given = np.array([self.positive(n, allow_zero=True) for n in _SCALE_NAMES])
        if np.any(given != 0.0):
            bad = [n for n, v in zip(_SCALE_NAMES, given) if not v > 0.0]
            if bad:
                raise ParameterError(
                    bad[0], "a normalisation > 0 (or every y_scale 0 for the automatic one)", self.values[bad[0]]
                )
            return given
        dampers = tuple(
            DamperComponent(
                model, table, tau_s=tau, f_max_N=f_max, i_min_A=s.i_min_A, i_max_A=s.i_max_A, warn_on_clip=False
            )
            for _ in CORNERS
        )
        plant = FullCarPlant(dampers, FullCarParams(), dt_s=s.dt_s)
        wheelbase = self.positive("wheelbase")
        speed = self.positive("scale_speed")
        simulate_full_car(plant, FullCarRoad(FlatRoad(), wheelbase, speed), 1.0, constant_current_A=s.i_passive_A)
        run = simulate_full_car(
            plant, FullCarRoad(StepBump.for_speed(speed), wheelbase, speed), 3.0, constant_current_A=s.i_passive_A
        )
        return full_car_output_scales(run["Y"][: len(FC_OUTPUT_NAMES)], s.q)

    def initialise(self) -> None:
        s = self._settings()
        model = self.choice("model", NMPC_MODELS)
        table = load_damper_table(self.data_file("data_file"), model)
        tau, f_max = self.positive("tau"), self.positive("f_max")
        self._need = self.preview_knots(s.n_samples, s.dt_s, False)

        def build() -> FullCarNMPC:
            scales = self._scales(table, model, s, tau, f_max)
            return FullCarNMPC(
                discretise_full_car(FullCarParams(), s.dt_s, tau),
                prediction_damper_force(model, table),
                f_max,
                scales,
                s,
            )

        self.start(
            built_controller(self, (self.data_file("data_file"),), build),
            s,
            {f"I_cmd_{c}": s.i_passive_A for c in CORNERS},
        )

    def measured_state(self) -> np.ndarray:
        """The 26 prediction states (:data:`mr_cosim.components.control.nmpc.full_car.FC_STATE_NAMES`) from the inputs."""
        v = self.values
        corner = lambda base: [float(v[f"{base}_{c}"]) for c in CORNERS]  # noqa: E731
        signs = [1.0 if x >= 0.0 else -1.0 for x in corner("accel_sign")]
        return np.array(
            [
                *(float(v[n]) for n in BODY_INPUTS),
                *corner("Z_w"),
                *corner("Zdot_w"),
                *corner("I_eff"),
                *corner("v_rel"),
                *signs,
            ]
        )

    def preview_samples(self) -> np.ndarray:
        """4 x N road samples of the prediction (corners FL, FR, RL, RR)."""
        rows = []
        for c in CORNERS:
            ahead = np.array([float(self.values[n]) for n in PREVIEW_NAMES[c][: self._need]])
            rows.append(road_samples(float(self.values[f"Z_r_{c}"]), ahead, self.spacing_s, self._sample_times))
        return np.vstack(rows)

    def solve(self) -> Any:
        return self.nmpc.step(self.measured_state(), self.preview_samples())

    def command_values(self, result: Any) -> dict[str, float]:
        cur = np.clip(np.asarray(result.currents_A, dtype=float), self.settings.i_min_A, self.settings.i_max_A)
        return {f"I_cmd_{c}": float(i) for c, i in zip(CORNERS, cur)}
