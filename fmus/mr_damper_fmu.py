"""MRDamper FMU: the magnetorheological damper of thesis Chapter 3 over :class:`MRDamper`.

Models NonlinHBV / modNonlinHBV (Eqs. 3.1-3.8), NVEP / modNVEP (Eqs. 3.9-3.17), modified
Bouc-Wen (Section 3.4.2) and Linear (F = C_d v, the thesis's K_d of Tables 8.1/8.2) with current-dependent parameter tables (Section 3.5, read from the
``data_file`` parameter: the shipped ``damper_rd8041.json`` or any file of the same format),
the first-order current lag (tau = 3 ms, exact ZOH), current bounds 0 ... 1.1 A, force
saturation +-8896 N (Section 6.6.1) and the electrical energy E = int V i dt (Eq. 8.2).

Step semantics: over a communication step every input is held; at the end of the step the
effective current, acceleration sign and Bouc-Wen states are at t + dt and ``F_d`` is the
model force at the inputs and that state.  ``F_d`` is positive when it resists extension
(``x_rel = Z_s - Z_us``, ``v_rel = Zdot_s - Zdot_us``).  The full FMU state (current lag,
previous velocity, acceleration sign, Bouc-Wen y and z, energy, clip count) is saved by
``fmi2GetFMUstate``.

With ``codegen`` (the default) a Bouc-Wen damper runs its step and force as C generated from the
same arithmetic (:mod:`mr_cosim.components.damper.bouc_wen_step`), compiled once into the codegen
cache (:func:`mr_cosim.codegen.compile_scalar`); a compiled step that does not converge is redone
by the interpreted Brent path, and without a C compiler the damper runs interpreted throughout.
"""

from __future__ import annotations

import json
from typing import Any

from pythonfmu.enums import Fmi2Status

from mr_cosim.codegen import ScalarKernel, compile_scalar
from mr_cosim.components.damper import mr_damper as damper_model
from mr_cosim.components.damper.bouc_wen_step import bouc_wen_force_function, bouc_wen_step_function
from mr_cosim.components.damper.current_lag import CURRENT_MAX_A, CURRENT_MIN_A, SUPPLY_VOLTAGE_V, TAU_S
from mr_cosim.components.damper.models import F_MAX_N
from mr_cosim.components.damper.mr_damper import BW_MAX_SUBSTEP_S, MODEL_NAMES, DamperTable
from mr_cosim.fmus.slave_base import ParameterError, SubsystemSlave
from mr_cosim.fmus.variables import input_, output, parameter

DEFAULT_DATA_FILE = "damper_rd8041.json"
DEFAULT_MODEL = "modNVEP"


def load_damper_table(path: str, model: str, parameter_name: str = "data_file") -> DamperTable:
    """Read the ``model`` table from a damper data file (``{"models": {model: table}}`` as
    written by ``mr_cosim.datafiles.save_damper_tables``, or one bare table dict)."""
    try:
        with open(path, encoding="utf-8") as handle:
            doc = json.load(handle)
    except (OSError, ValueError) as exc:
        raise ParameterError(parameter_name, "a readable JSON damper table file", f"{path} ({exc})") from None
    tables = doc.get("models") if isinstance(doc, dict) else None
    if isinstance(tables, dict):
        if model not in tables:
            raise ParameterError(parameter_name, f"a file holding a {model!r} table (it holds {sorted(tables)})", path)
        data = tables[model]
    elif isinstance(doc, dict) and "params" in doc:
        data = doc
    else:
        raise ParameterError(parameter_name, "a damper table file with 'models' or 'params'", path)
    try:
        table = DamperTable.from_dict(data)
    except (TypeError, ValueError) as exc:
        raise ParameterError(parameter_name, f"a valid {model} table ({exc})", path) from None
    if table.model != model:
        raise ParameterError(parameter_name, f"a {model!r} table, not {table.model!r}", path)
    return table


def _table_key(table: DamperTable) -> tuple:
    return (
        table.model,
        tuple(table.current_A.tolist()),
        tuple((n, tuple(table.params[n].tolist())) for n in table.names),
    )


_KERNELS: dict[tuple, ScalarKernel | None] = {}


def _bouc_wen_kernel(kind: str, table: DamperTable, number: int, constant: float) -> ScalarKernel | None:
    # one kernel per table and (sub-step count, tau) or f_max in the process, shared by the
    # instances (a call holds the GIL, so its buffers are never used by two at once)
    key = (kind, _table_key(table), number, constant)
    if key not in _KERNELS:
        if kind == "step":
            function = bouc_wen_step_function(table, number, constant)
        else:
            function = bouc_wen_force_function(table, constant)
        _KERNELS[key] = compile_scalar(function, prefix=function.name())
    return _KERNELS[key]


def compile_bouc_wen(damper: damper_model.MRDamper, dt_s: float | None = None) -> bool:
    """Install compiled twins of ``damper``'s Bouc-Wen step and force (the step for steps of
    ``dt_s`` [s] built now, others on first use); True when they run compiled."""
    table, tau = damper.table, damper.tau_s
    force = _bouc_wen_kernel("force", table, 0, damper.f_max_N)
    if force is None:
        return False
    damper.use_bouc_wen_kernels(lambda n_sub: _bouc_wen_kernel("step", table, n_sub, tau), force, dt_s)
    return True


class MRDamper(SubsystemSlave):
    """MR damper (thesis Chapter 3): force from deflection, rate and commanded current."""

    DESCRIPTION = "MR damper: NonlinHBV/modNonlinHBV/NVEP/modNVEP/Bouc-Wen/Linear with current lag (thesis Ch. 3)"
    VARIABLES = (
        parameter("model", DEFAULT_MODEL, "1", f"damper model, one of {', '.join(MODEL_NAMES)}", type="String"),
        parameter(
            "data_file",
            DEFAULT_DATA_FILE,
            "1",
            "damper parameter table file (JSON): a name shipped in resources/data or an absolute path",
            type="String",
        ),
        parameter("tau", TAU_S, "s", "current-lag time constant, Section 3.5"),
        parameter("f_max", F_MAX_N, "N", "force saturation magnitude, Section 6.6.1"),
        parameter("I_min", CURRENT_MIN_A, "A", "lowest current; commands below are clipped"),
        parameter("I_max", CURRENT_MAX_A, "A", "highest current; commands above are clipped"),
        parameter("voltage", SUPPLY_VOLTAGE_V, "V", "supply voltage of the energy integral, Eq. 8.2"),
        parameter("bw_max_substep", BW_MAX_SUBSTEP_S, "s", "largest backward-Euler sub-step of the Bouc-Wen states"),
        parameter("I_eff0", CURRENT_MIN_A, "A", "initial effective current"),
        parameter(
            "codegen",
            True,
            "1",
            "BoucWen: compile the step and force to C once and cache them by a hash of the code "
            "(interpreted, same results to rounding, without a C compiler; other models ignore it)",
            type="Boolean",
        ),
        input_("x_rel", 0.0, "m", "suspension deflection Z_s - Z_us (extension positive)"),
        input_("v_rel", 0.0, "m/s", "suspension deflection rate Zdot_s - Zdot_us"),
        input_("I_cmd", 0.0, "A", "commanded coil current (clipped to [I_min, I_max])"),
        output(
            "F_d",
            "N",
            "damper force, positive when resisting extension (saturated at f_max)",
            depends_on=("x_rel", "v_rel"),
        ),
        output("I_eff", "A", "effective (lagged) coil current"),
        output("energy", "J", "electrical energy consumed since the start, Eq. 8.2"),
        output("accel_sign", "1", "sign of the piston acceleration used by (mod)NonlinHBV (+1/-1)"),
        output("n_current_clipped", "1", "number of steps whose current command was clipped"),
    )

    def initialise(self) -> None:
        model = self.choice("model", MODEL_NAMES)
        table = load_damper_table(self.data_file("data_file"), model)
        i_min, i_max = self.current_bounds()
        i_eff0 = self.in_range("I_eff0", i_min, i_max)
        self.damper = damper_model.MRDamper(
            model,
            table,
            tau_s=self.positive("tau"),
            f_max_N=self.positive("f_max"),
            i_min_A=i_min,
            i_max_A=i_max,
            voltage_V=self.positive("voltage"),
            bw_max_substep_s=self.positive("bw_max_substep"),
            warn_on_clip=False,
            i_eff0_A=i_eff0,
        )
        if model == "BoucWen" and bool(self.values["codegen"]):
            compile_bouc_wen(self.damper, self.DEFAULT_STEP_S)  # the usual 1 ms step built here
        self.refresh_outputs()
        self._write_state_outputs()

    def _write_state_outputs(self) -> None:
        state = self.damper.get_state()
        self.values["I_eff"] = state["i_eff_A"]
        self.values["energy"] = state["energy_J"]
        self.values["accel_sign"] = state["accel_sign"]
        self.values["n_current_clipped"] = state["n_current_clipped"]

    def refresh_outputs(self) -> None:
        # only F_d feeds through (x_rel, v_rel); the state outputs are unchanged by new inputs
        self.values["F_d"] = self.damper.force(float(self.values["x_rel"]), float(self.values["v_rel"]))

    def step(self, t: float, dt: float) -> None:
        self.values["F_d"] = self.damper.step(
            float(self.values["x_rel"]), float(self.values["v_rel"]), float(self.values["I_cmd"]), dt
        )
        self._write_state_outputs()
        if self.damper.last_current_clipped and self.values["n_current_clipped"] == 1.0:  # first clip
            self.log(
                f"I_cmd = {self.values['I_cmd']!r} A outside [{self.damper.i_min_A}, "
                f"{self.damper.i_max_A}] A was clipped (counted in n_current_clipped; logged once)",
                Fmi2Status.warning,
            )

    def get_internal_state(self) -> Any:
        return {"damper": self.damper.get_state(), "last_current_clipped": self.damper.last_current_clipped}

    def set_internal_state(self, state: Any) -> None:
        self.damper.set_state(state["damper"])
        self.damper.last_current_clipped = bool(state["last_current_clipped"])
