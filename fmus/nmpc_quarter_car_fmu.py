"""Quarter-car NMPC controller FMU (thesis Sections 6.6.1-6.6.4): the MR-damper current with preview.

A thin wrapper over :class:`mr_cosim.components.control.nmpc.quarter_car.QuarterCarNMPC` (on-road prediction,
Fig. 6.5, Eqs. 6.9-6.14 and 6.20) and :class:`mr_cosim.components.control.nmpc.offroad.OffroadQuarterCarNMPC`
(off-road prediction, Section 6.6.4: P-LUT sinkage at a held slip, Eqs. 6.21-6.27), chosen by the
``prediction`` parameter (``on_road`` / ``off_road``).  The casadi solver is built in ``exitInitializationMode``
once per process and parameter set (:func:`built_controller`: later instances, fmi2Reset and
``setFMUstate`` re-initialisations reuse it with their own warm start); JIT compilation is the optional ``jit`` parameter (off: compiling costs seconds).

**Off-road prediction** (``off_road``, :mod:`mr_cosim.components.control.nmpc.offroad`): each 1 ms prediction
sample solves the damper force, wheel load and P-LUT sinkage together (implicit, the fixed point
the iterative master converges to in one macro step of TyreSoil + SprungBody + MRDamper), with
the slip held constant over the horizon (Section 6.6.4).  ``slip_source = measured`` (default)
takes the slip from the input ``sr_measured`` (connect TyreSoil's ``slip``
output), sampled at each solve; ``slip_source = parameter`` uses the parameter ``slip`` (the
input is then unused -- as with ``on_road``, where scenarios give it a constant, since the
master requires every input to be connected or set).  ``slope`` is the terrain slope of the sinkage geometry (set it equal to
TyreSoil's ``slope``), ``sr_eq_plant`` TyreSoil's ``sr_eq`` and ``sr_eq_controller`` the
linearisation slip of Eqs. 6.21-6.27 (thesis 0.2).  ``n_knots`` P-LUT knots around the present
load enter the solver (the sinkage is the table exactly inside that window).  The off-road solver
is the condensed horizon of :class:`mr_cosim.components.control.nmpc.offroad.OffroadQuarterCarNMPC`; with ``codegen``
(default on) its functions are compiled to C once and cached by a hash of the generated code
(:mod:`mr_cosim.codegen`; interpreted, same results, without a C compiler).  ``solve_time`` /
``solve_cpu_time`` report each solve's wall-clock and CPU time, ``compiled`` whether C runs.

**Inputs** (measurements, SI): ``Z_s``, ``Zdot_s`` (SprungBody), ``Z_us``, ``Zdot_us`` (Wheel or
TyreSoil), ``I_eff`` (MRDamper: the effective, lagged current -- the controller knows what it
commanded, so its copy of the lag model equals the damper's), ``accel_sign`` (MRDamper; used by
the hysteretic NonlinHBV prediction models only), ``Z_r`` (road under the wheel now) and the
preview ``preview[1]`` ... ``preview[30]`` = road at ``t + k * preview_spacing`` (RoadSource's
``preview[k]``, ``first_index = 1``).  Always 30 preview inputs (RoadSource's count); the NMPC reads
the first ``ceil(horizon / preview_spacing)`` of them -- with the defaults (dual rate, N_p = 10,
1 ms samples, 10 ms spacing) ``preview[1]`` ... ``preview[10]``, i.e. one per controller step,
the thesis's 10 preview steps.

**Road samples of the prediction.**  The prediction runs at ``dt`` (1 ms) over
``N = N_p * hold_samples`` samples; its road inputs are the preview knots
``[Z_r, preview[1], ...]`` at ``[0, spacing, ...]`` interpolated linearly (``numpy.interp``) to
the sample times: ``t + j dt, j = 0 ... N-1`` on road (road at samples k ... k+N-1, Fig. 6.5 ZOH
inputs) and ``t + j dt, j = 1 ... N`` off road (:func:`mr_cosim.components.control.nmpc.offroad.predict_offroad`
takes the road at samples k+1 ... k+N).  With 10 ms spacing the last off-road sample is exactly
``preview[N_p]``.

**Hysteresis memory.**  The prediction state ``v_prev`` (previous deflection rate) is taken as
the present ``Zdot_s - Zdot_us``, so the acceleration sign at the first sample is the measured
``accel_sign``; exact for NVEP/modNVEP (they ignore it), one-sample approximate for NonlinHBV.

**Normalisation (Eq. 6.20).**  ``y_scale[1..7]`` (for
``[Z_s, Z_us, Z_s - Z_us, Zdot_s, Zdot_us, Zdot_s - Zdot_us, Zddot_s]``); all 0 (default) = twice
the absolute maxima of the MRPassive (``I_passive``) on-road quarter-car response to the thesis's
0.02 m step bump at ``scale_speed`` (30 mph), from the settled static equilibrium
(:func:`mr_cosim.components.vehicle.closed_loop.passive_output_scales`); the off-road prediction uses the
same scales unless set.

**Step semantics (dual rate, Eq. 6.8).**  The controller samples on the grid
``t_start + m * hold_samples * dt``: ``doStep(t, h)`` solves the NMPC when ``t`` is at or past the
next grid point (inputs at ``t``), and ``I_cmd`` after the step is the first optimal move, held
until the next solve; a communication step equal to the controller period (10 ms, the
orchestrator's ``step`` for this component) solves every step, a finer one (e.g. 1 ms) solves
every ``hold_samples``-th.  ``I_cmd`` has no direct feed-through (it changes only in
``doStep``), so the master samples the measurements at the start of the controller step, as for a
slower component.  Before the first solve ``I_cmd = I_passive`` (MRPassive, 0 A).

**Failure.**  On a solver failure or non-finite data the component holds the last applied current
(MRPassive before the first success): ``I_cmd`` is always finite and inside ``[I_min, I_max]``;
``status`` = 2 reports it and ``n_failed`` counts it.  Non-finite *inputs* are an fmi2Error
(:mod:`mr_cosim.fmus.slave_base`).  The full controller state (warm-start moves, last current, next
solve time, statistics) is part of the FMU state.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mr_cosim.codegen import compile_functions
from mr_cosim.components.control.nmpc.offroad import N_KNOTS_DEFAULT, OffroadQuarterCarNMPC
from mr_cosim.components.control.nmpc.prediction import OUTPUT_NAMES, discretise_quarter_car, prediction_damper_force
from mr_cosim.components.control.nmpc.quarter_car import Q_TABLE_8_1, R_TABLE_8_1, NMPCSettings, QuarterCarNMPC
from mr_cosim.components.damper.mr_damper import MRDamper as DamperComponent
from mr_cosim.components.road.profiles import FlatRoad, StepBump
from mr_cosim.components.terrain.slope import check_slope
from mr_cosim.components.terrain.soil import soil_names
from mr_cosim.components.vehicle.closed_loop import QuarterCarPlant, passive_output_scales, simulate_closed_loop
from mr_cosim.components.vehicle.quarter_car import QuarterCarParams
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
from mr_cosim.fmus.soil_plut import soil_plut
from mr_cosim.fmus.variables import array_names, input_, output, parameter

PREDICTIONS = ("on_road", "off_road")
#: Where the off-road prediction takes its held slip from.
SLIP_SOURCES = ("measured", "parameter")
THIRTY_MPH_MPS = 13.4112
_DEFAULT = QuarterCarParams()
_SCALE_NAMES = array_names("y_scale", len(OUTPUT_NAMES))
_Q_NAMES = array_names("Q", len(OUTPUT_NAMES))
PREVIEW_NAMES = array_names("preview", N_PREVIEW_MAX)
STATE_INPUTS = ("Z_s", "Zdot_s", "Z_us", "Zdot_us", "I_eff", "accel_sign")


def passive_bump_scales(
    damper: DamperComponent, params: QuarterCarParams, dt_s: float, speed_mps: float, current_A: float
) -> np.ndarray:
    """Eq. 6.20 scales from the MRPassive on-road response to the 0.02 m step bump (Section 8.3):
    1 s settling on a flat road at ``current_A``, then 3 s over the bump."""
    plant = QuarterCarPlant(damper, params, dt_s=dt_s)
    simulate_closed_loop(plant, FlatRoad(), 1.0, constant_current_A=current_A)
    return passive_output_scales(plant, StepBump.for_speed(speed_mps), 3.0, current_A=current_A)


class QuarterCarNMPCController(NMPCControllerSlave):
    """Quarter-car NMPC of the MR-damper current with road preview (on-road or off-road prediction)."""

    DESCRIPTION = "Quarter-car NMPC of the MR damper current with road preview, dual rate (thesis Sec. 6.6)"
    VARIABLES = (
        parameter(
            "prediction",
            "on_road",
            "1",
            f"prediction model, one of {', '.join(PREDICTIONS)} (off_road: Section 6.6.4 P-LUT sinkage)",
            type="String",
        ),
        parameter(
            "N_p",
            10,
            "1",
            f"prediction steps at the controller rate (thesis N_p); horizon = "
            f"N_p * hold_samples * dt, within the {N_PREVIEW_MAX} preview inputs",
            type="Integer",
        ),
        parameter(
            "hold_samples",
            10,
            "1",
            "prediction samples each move is held: 10 = dual rate (10 ms "
            "controller, 1 ms prediction), 1 = single rate (Section 6.6.2)",
            type="Integer",
        ),
        parameter(
            "n_moves_max",
            10,
            "1",
            "control-horizon cap (optimised moves = min(N_p, n_moves_max); MRPassive beyond)",
            type="Integer",
        ),
        parameter("dt", 1e-3, "s", "prediction sample time (plant step)"),
        *(
            parameter(n, float(q), "1", f"output weight Q of {OUTPUT_NAMES[i]} (Eq. 6.20, Table 8.1)")
            for i, (n, q) in enumerate(zip(_Q_NAMES, Q_TABLE_8_1))
        ),
        parameter("R", R_TABLE_8_1, "1", "move weight R [1/A2] (Eq. 6.20, Table 8.1)"),
        *(
            parameter(
                n,
                0.0,
                "1",
                f"normalisation of {OUTPUT_NAMES[i]} in Eq. 6.20 (SI unit of the "
                f"output); all 0 = twice the passive bump-response maxima",
            )
            for i, n in enumerate(_SCALE_NAMES)
        ),
        parameter(
            "scale_speed",
            THIRTY_MPH_MPS,
            "m/s",
            "vehicle speed of the bump response that sets the automatic normalisation",
        ),
        *solver_parameters("Eqs. 6.13-6.14"),
        parameter(
            "codegen",
            True,
            "1",
            "off-road: compile the solver's functions to C once and cache them by "
            "a hash of the code (falls back to interpreted without a C compiler)",
            type="Boolean",
        ),
        parameter("m_s", _DEFAULT.m_s, "kg", "sprung (quarter body) mass, Table 4.1"),
        parameter("m_us", _DEFAULT.m_us, "kg", "unsprung (wheel) mass, Table 4.1"),
        parameter("K_c", _DEFAULT.K_c, "N/m", "suspension spring stiffness, Table 4.1"),
        parameter("K_t", _DEFAULT.K_t, "N/m", "tyre vertical stiffness, Table 4.1 (on-road prediction)"),
        parameter("soil", "dry_sand", "1", f"off-road: soil, one of {', '.join(soil_names())}", type="String"),
        parameter(
            "plut_file",
            "",
            "1",
            "off-road: P-LUT file (.npz), name in resources/data or absolute path; "
            "empty = the cached thesis-grid table of the soil",
            type="String",
        ),
        parameter(
            "slip_source",
            "measured",
            "1",
            "off-road: slip held over the horizon (Section 6.6.4), "
            f"one of {', '.join(SLIP_SOURCES)} (measured: input sr_measured; parameter: slip)",
            type="String",
        ),
        parameter("slip", 0.2, "1", "off-road: slip ratio held over the horizon when slip_source = parameter"),
        parameter("slope", 0.0, "rad", "off-road: terrain slope of the sinkage geometry (TyreSoil slope)"),
        parameter(
            "n_knots",
            N_KNOTS_DEFAULT,
            "1",
            "off-road: P-LUT load knots around the present load given to the solver",
            type="Integer",
        ),
        parameter("sr_eq_plant", 0.0, "1", "off-road: slip of the plant's static equilibrium (TyreSoil sr_eq)"),
        parameter(
            "sr_eq_controller",
            0.2,
            "1",
            "off-road: slip of the controller's linearisation equilibrium (Eqs. 6.21-6.27)",
        ),
        input_("Z_s", 0.0, "m", "sprung-mass displacement from static equilibrium"),
        input_("Zdot_s", 0.0, "m/s", "sprung-mass velocity"),
        input_("Z_us", 0.0, "m", "unsprung-mass displacement from static equilibrium"),
        input_("Zdot_us", 0.0, "m/s", "unsprung-mass velocity"),
        input_("I_eff", 0.0, "A", "effective (lagged) damper current"),
        input_("accel_sign", 1.0, "1", "damper acceleration sign +1/-1 (NonlinHBV prediction only)"),
        input_("Z_r", 0.0, "m", "road height under the wheel now"),
        input_(
            "sr_measured",
            0.2,
            "1",
            "off-road: measured slip ratio (TyreSoil slip), held over the horizon when slip_source = measured",
        ),
        *(
            input_(n, 0.0, "m", f"previewed road height {k} preview_spacing ahead of Z_r")
            for k, n in enumerate(PREVIEW_NAMES, start=1)
        ),
        output(
            "I_cmd", "A", "commanded damper current: first optimal move, held until the next solve, in [I_min, I_max]"
        ),
        *solver_outputs("current"),
    )

    # ------------------------------------------------------------------ parameters
    def _settings(self) -> NMPCSettings:
        return NMPCSettings(
            q=tuple(self.positive(n, allow_zero=True) for n in _Q_NAMES),
            r=self.positive("R", allow_zero=True),
            **self.horizon_settings(),
        )

    def _scales(
        self, damper_table: Any, model: str, params: QuarterCarParams, s: NMPCSettings, tau: float, f_max: float
    ) -> np.ndarray:
        given = np.array([self.positive(n, allow_zero=True) for n in _SCALE_NAMES])
        if np.all(given == 0.0):
            damper = DamperComponent(
                model, damper_table, tau_s=tau, f_max_N=f_max, i_min_A=s.i_min_A, i_max_A=s.i_max_A, warn_on_clip=False
            )
            return passive_bump_scales(damper, params, s.dt_s, self.positive("scale_speed"), s.i_passive_A)
        bad = [n for n, v in zip(_SCALE_NAMES, given) if not v > 0.0]
        if bad:
            raise ParameterError(
                bad[0], "a normalisation > 0 (or every y_scale 0 for the automatic one)", self.values[bad[0]]
            )
        return given

    def initialise(self) -> None:
        prediction = self.choice("prediction", PREDICTIONS)
        s = self._settings()
        model = self.choice("model", NMPC_MODELS)
        table = load_damper_table(self.data_file("data_file"), model)
        tau, f_max = self.positive("tau"), self.positive("f_max")
        params = QuarterCarParams(
            m_s=self.positive("m_s"), m_us=self.positive("m_us"), K_c=self.positive("K_c"), K_t=self.positive("K_t")
        )
        self.off_road = prediction == "off_road"
        self._preview_used = PREVIEW_NAMES[: self.preview_knots(s.n_samples, s.dt_s, self.off_road)]
        files = [self.data_file("data_file")]
        codegen = bool(self.values["codegen"])
        if self.off_road:
            slip = self.in_range("slip", -1.0, 1.0)
            self.slip_measured = self.choice("slip_source", SLIP_SOURCES) == "measured"
            try:
                slope = check_slope(float(self.values["slope"]))
            except ValueError as exc:
                raise ParameterError(
                    "slope", f"a slope within the TyreSoil limits ({exc})", self.values["slope"]
                ) from None
            n_knots = self.integer("n_knots", 2, 100_000)
            sr_eq_plant = self.in_range("sr_eq_plant", -1.0, 1.0)
            sr_eq_controller = self.in_range("sr_eq_controller", -1.0, 1.0)
            plut = self._plut()
            if str(self.values["plut_file"]):
                files.append(self.data_file("plut_file"))

        def build() -> Any:
            scales = self._scales(table, model, params, s, tau, f_max)
            discrete = discretise_quarter_car(params, s.dt_s, tau)
            force = prediction_damper_force(model, table)
            if self.off_road:
                return OffroadQuarterCarNMPC(
                    discrete,
                    plut,
                    params,
                    force,
                    f_max,
                    scales,
                    slip,
                    s,
                    sr_eq_plant=sr_eq_plant,
                    sr_eq_controller=sr_eq_controller,
                    slope_rad=slope,
                    n_knots=n_knots,
                    compile_functions=compile_functions if codegen else None,
                )
            return QuarterCarNMPC(discrete, force, f_max, scales, s)

        self.start(built_controller(self, tuple(files), build), s, {"I_cmd": s.i_passive_A})

    def _plut(self) -> Any:
        return soil_plut(self)

    # ------------------------------------------------------------------ stepping
    def measured_state(self) -> np.ndarray:
        """Prediction state ``[Z_s, Zdot_s, Z_us, Zdot_us, i_eff, v_prev, accel_sign]`` from the inputs."""
        v = self.values
        zs, vs, zus, vus = (float(v[n]) for n in ("Z_s", "Zdot_s", "Z_us", "Zdot_us"))
        sign = 1.0 if float(v["accel_sign"]) >= 0.0 else -1.0
        return np.array([zs, vs, zus, vus, float(v["I_eff"]), vs - vus, sign])

    def preview_samples(self) -> np.ndarray:
        """Road at the prediction samples (module docstring) from ``Z_r`` and the preview inputs."""
        ahead = np.array([float(self.values[n]) for n in self._preview_used])
        return road_samples(float(self.values["Z_r"]), ahead, self.spacing_s, self._sample_times)

    def solve(self) -> Any:
        if self.off_road and self.slip_measured:
            return self.nmpc.step(self.measured_state(), self.preview_samples(), float(self.values["sr_measured"]))
        return self.nmpc.step(self.measured_state(), self.preview_samples())

    def command_values(self, result: Any) -> dict[str, float]:
        return {"I_cmd": float(np.clip(result.current_A, self.settings.i_min_A, self.settings.i_max_A))}
