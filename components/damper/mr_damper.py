"""MR damper: model dispatch and the stateful :class:`MRDamper` (thesis Chapter 3).

This module is the damper's public face. It re-exports the pure force laws
(:mod:`mr_cosim.components.damper.models`), the parameter tables (:mod:`mr_cosim.components.damper.table`) and
the current lag (:mod:`mr_cosim.components.damper.current_lag`), and adds

* :func:`model_force` - force of any model from ``(x, v, accel_sign | (y, z), params)``;
* :func:`smooth_force_function` - ``f(x, v, i_eff)`` for NVEP/modNVEP/Linear on numpy or
  casadi, table interpolation included (what the NMPC prediction calls);
* :class:`MRDamper` - the stateful damper used by FMUs, the reference simulator and the
  benchmarks: first-order current lag (exact ZOH), current clipping (flagged and warned),
  acceleration sign from the previous velocity, Bouc-Wen internal states (backward Euler),
  force saturation and the electrical energy of Eq. 8.2.

Step semantics (FMI co-simulation style): over ``[t, t + dt]`` every input (``x_rel``,
``v_rel``, ``i_cmd``) is held (zero-order hold); the state is advanced to ``t + dt`` and the
returned force is the saturated model force at the inputs given and the state at ``t + dt``
(``i_eff(t + dt)``, acceleration sign from ``v_rel`` versus the previous call's ``v_rel``,
Bouc-Wen ``y, z`` at ``t + dt``). :meth:`MRDamper.force` evaluates the same expression at
the present state without advancing, so ``force(x, v)`` right after ``step(x, v, ...)``
returns the step's force.

Sign convention: ``x_rel = Z_s - Z_us`` [m], ``v_rel = Zdot_s - Zdot_us`` [m/s] (extension
positive), ``F_d`` [N] positive when resisting extension (docs/ARCHITECTURE.md).

The ``"Linear"`` model (``F = C_d v``, the thesis's *Linear Damping* case, Section 8.3) has a
current-independent one-row table: the commanded current changes neither its parameters nor
its force, but :class:`MRDamper` still lags, clips and counts that current in the energy of
Eq. 8.2 (the coil would still draw it). The thesis's Linear Damping case commands 0 A, so its
energy is 0 J.

No file I/O here: tables are passed in. The shipped default tables are loaded by
``mr_cosim.datafiles.default_damper_table(model)`` / ``mr_cosim.datafiles.default_mr_damper(model)``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from typing import Any

from mr_cosim.components.damper.backend import MATH, Backend, resolve_backend
from mr_cosim.components.damper.current_lag import (
    CURRENT_MAX_A,
    CURRENT_MIN_A,
    SUPPLY_VOLTAGE_V,
    TAU_S,
    CurrentClippedWarning,
    clip_current,
    lag_derivative,
    lag_energy_J,
    lag_step,
)
from mr_cosim.components.damper.models import (
    F_MAX_N,
    accel_sign_update,
    bouc_wen_backward_euler,
    bouc_wen_force,
    bouc_wen_state_derivative,
    bouc_wen_ydot,
    bouc_wen_zdot,
    linear_force,
    mod_nonlin_hbv_force,
    mod_nvep_force,
    nonlin_hbv_force,
    nvep_force,
    saturate_force,
    yield_velocities,
)
from mr_cosim.components.damper.table import MODEL_NAMES, PARAM_SPECS, DamperTable, param_names

__all__ = [
    "MODEL_NAMES",
    "SMOOTH_MODELS",
    "HYSTERETIC_SIGN_MODELS",
    "PARAM_SPECS",
    "F_MAX_N",
    "TAU_S",
    "CURRENT_MIN_A",
    "CURRENT_MAX_A",
    "SUPPLY_VOLTAGE_V",
    "STATE_KEYS",
    "BW_MAX_SUBSTEP_S",
    "DamperTable",
    "MRDamper",
    "CurrentClippedWarning",
    "param_names",
    "model_force",
    "smooth_force_function",
    "nonlin_hbv_force",
    "mod_nonlin_hbv_force",
    "nvep_force",
    "mod_nvep_force",
    "linear_force",
    "bouc_wen_force",
    "bouc_wen_ydot",
    "bouc_wen_zdot",
    "bouc_wen_state_derivative",
    "bouc_wen_backward_euler",
    "yield_velocities",
    "saturate_force",
    "accel_sign_update",
    "clip_current",
    "lag_step",
    "lag_derivative",
    "lag_energy_J",
]

#: Models whose force is a smooth function of (x, v, params): usable with casadi symbols.
#: "Linear" is smooth too, so the NMPC prediction accepts it, but its force does not depend on
#: the current: an NMPC predicting with it has no control authority (dF/di = 0) and commands
#: 0 A throughout (docs/design-notes.md).
SMOOTH_MODELS: tuple[str, ...] = ("NVEP", "modNVEP", "Linear")
#: Models that need the sign of the piston acceleration (from state).
HYSTERETIC_SIGN_MODELS: tuple[str, ...] = ("NonlinHBV", "modNonlinHBV")

#: Default largest Bouc-Wen backward-Euler sub-step [s]: 4 sub-steps per 1 ms step (the
#: accuracy behind the choice: docs/design-notes.md, ``benchmarks/damper_speed.py``).
BW_MAX_SUBSTEP_S: float = 2.5e-4

#: Keys of :meth:`MRDamper.get_state` (all plain floats).
STATE_KEYS: tuple[str, ...] = (
    "time_s",  # simulated time advanced by step() [s]
    "i_eff_A",  # effective (lagged) current [A]
    "v_prev_mps",  # v_rel of the previous step() [m/s]
    "accel_sign",  # +1 / -1: sign of the piston acceleration used by (mod)NonlinHBV
    "bw_y_m",  # Bouc-Wen internal displacement y [m]
    "bw_z_m",  # Bouc-Wen evolutionary variable z [m]
    "energy_J",  # electrical energy E = int V i_eff dt (Eq. 8.2) [J]
    "force_N",  # force returned by the last step() [N]
    "n_current_clipped",  # number of step() calls whose i_cmd was clipped to the bounds
)


def model_force(
    model: str,
    x: Any,
    v: Any,
    p: Mapping[str, Any],
    *,
    accel_sign: Any = 1.0,
    y: Any = 0.0,
    z: Any = 0.0,
    f_max_N: float | None = None,
    xp: Backend | None = None,
) -> Any:
    """Force [N] of ``model`` at deflection ``x`` [m], rate ``v`` [m/s] and parameters ``p``.

    ``accel_sign`` is used by NonlinHBV/modNonlinHBV (Eqs. 3.7/3.8), ``y``/``z`` [m] by
    BoucWen; the others ignore them (Linear also ignores ``x``). With ``f_max_N`` the force is saturated (Section 6.6.1).
    This is the right-hand side a continuous-time reference needs, together with
    :func:`bouc_wen_state_derivative` and :func:`mr_cosim.components.damper.current_lag.lag_derivative`.
    """
    if model == "NonlinHBV":
        f = nonlin_hbv_force(v, accel_sign, p, xp=xp)
    elif model == "modNonlinHBV":
        f = mod_nonlin_hbv_force(v, accel_sign, p, xp=xp)
    elif model == "NVEP":
        f = nvep_force(x, v, p, xp=xp)
    elif model == "modNVEP":
        f = mod_nvep_force(x, v, p, xp=xp)
    elif model == "BoucWen":
        f = bouc_wen_force(x, v, y, z, p)
    elif model == "Linear":
        f = linear_force(v, p, xp=xp)
    else:
        raise ValueError(f"model: expected one of {MODEL_NAMES}, got {model!r}")
    if f_max_N is not None:
        f = saturate_force(f, f_max_N, xp=resolve_backend(xp, f))
    return f


def smooth_force_function(table: DamperTable, f_max_N: float | None = F_MAX_N) -> Callable[[Any, Any, Any], Any]:
    """``f(x, v, i_eff) -> F_d`` [N] for a smooth model's table, numpy or casadi alike.

    The table is interpolated at ``i_eff`` (clipped to its range) with
    :meth:`DamperTable.at`, then the model's law (NVEP, modNVEP or Linear, dispatched by
    :func:`model_force`) is applied and the force saturated at ``f_max_N`` (``None``:
    unsaturated). The same code serves plant and NMPC prediction.
    """
    if table.model not in SMOOTH_MODELS:
        raise ValueError(f"table.model: smooth_force_function needs one of {SMOOTH_MODELS}, got {table.model!r}")
    model = table.model

    def force(x: Any, v: Any, i_eff: Any) -> Any:
        b = resolve_backend(None, x, v, i_eff)
        f = model_force(model, x, v, table.at(i_eff, xp=b), xp=b)
        return f if f_max_N is None else saturate_force(f, f_max_N, xp=b)

    return force


def _finite(name: str, value: Any) -> float:
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a finite float, got {value!r}") from None
    if not math.isfinite(f):
        raise ValueError(f"{name}: expected a finite float, got {value!r}")
    return f


class MRDamper:
    """Stateful MR damper: current lag, clipping, hysteresis state, saturation, energy.

    Parameters
    ----------
    model: one of :data:`MODEL_NAMES`.
    table: :class:`DamperTable` of that model (the shipped defaults come from
        ``mr_cosim.datafiles.default_damper_table``).
    tau_s: current-lag time constant [s] (Section 3.5, 0.003 s).
    f_max_N: force saturation [N] (Section 6.6.1, 8896 N).
    i_min_A, i_max_A: current bounds [A] (0 ... 1.1 A); commands outside are clipped, counted
        in ``n_current_clipped``, flagged in :attr:`last_current_clipped` and (once per
        instance, if ``warn_on_clip``) reported with a :class:`CurrentClippedWarning`.
    voltage_V: supply voltage of Eq. 8.2 [V] (12 V).
    bw_max_substep_s: largest backward-Euler sub-step of the Bouc-Wen states [s].
    i_eff0_A: initial effective current [A] (default ``i_min_A``).
    """

    def __init__(
        self,
        model: str,
        table: DamperTable,
        *,
        tau_s: float = TAU_S,
        f_max_N: float = F_MAX_N,
        i_min_A: float = CURRENT_MIN_A,
        i_max_A: float = CURRENT_MAX_A,
        voltage_V: float = SUPPLY_VOLTAGE_V,
        bw_max_substep_s: float = BW_MAX_SUBSTEP_S,
        warn_on_clip: bool = True,
        i_eff0_A: float | None = None,
    ) -> None:
        if model not in MODEL_NAMES:
            raise ValueError(f"model: expected one of {MODEL_NAMES}, got {model!r}")
        if not isinstance(table, DamperTable):
            raise TypeError(f"table: expected a DamperTable, got {type(table).__name__}")
        if table.model != model:
            raise ValueError(f"table: holds {table.model!r} parameters, model is {model!r}")
        for name, val in (
            ("tau_s", tau_s),
            ("f_max_N", f_max_N),
            ("voltage_V", voltage_V),
            ("bw_max_substep_s", bw_max_substep_s),
        ):
            if not (math.isfinite(val) and val > 0.0):
                raise ValueError(f"{name}: expected a finite value > 0, got {val!r}")
        clip_current(0.0, i_min_A, i_max_A)  # validates the bounds
        self.model = model
        self.table = table
        self.tau_s = float(tau_s)
        self.f_max_N = float(f_max_N)
        self.i_min_A = float(i_min_A)
        self.i_max_A = float(i_max_A)
        self.voltage_V = float(voltage_V)
        self.bw_max_substep_s = float(bw_max_substep_s)
        self.warn_on_clip = bool(warn_on_clip)
        self.last_current_clipped = False
        self._warned = False
        i0 = self.i_min_A if i_eff0_A is None else _finite("i_eff0_A", i_eff0_A)
        if not self.i_min_A <= i0 <= self.i_max_A:
            raise ValueError(f"i_eff0_A: expected a current in [{self.i_min_A}, {self.i_max_A}] A, got {i0!r}")
        self._s: dict[str, float] = dict.fromkeys(STATE_KEYS, 0.0)
        self._s["i_eff_A"] = i0
        self._s["accel_sign"] = 1.0
        self._step_compiler: Callable[[int], Any] | None = None
        self._step_kernels: dict[int, Any] = {}
        self._force_kernel: Any = None
        #: Steps the compiled Bouc-Wen step did not converge and the Brent path redid.
        self.kernel_fallbacks = 0

    # ------------------------------------------------------------- compiled twins
    def use_bouc_wen_kernels(
        self, step_compiler: Callable[[int], Any] | None, force_kernel: Any, prepare_dt_s: float | None = None
    ) -> None:
        """Run the Bouc-Wen step and force through compiled twins (``None``, ``None``: interpreted).

        ``step_compiler(n_sub)`` returns a kernel ``(x, v, y0, z0, i0, i_cmd, dt) -> (y, z, ok)``
        of :func:`mr_cosim.components.damper.bouc_wen_step.bouc_wen_step_function` (or ``None``),
        asked once per sub-step count (``prepare_dt_s``: now, for steps of that length [s]);
        ``force_kernel(x, v, y, z, i_eff) -> (F,)`` is
        :func:`~mr_cosim.components.damper.bouc_wen_step.bouc_wen_force_function`'s.
        """
        if self.model != "BoucWen" and (step_compiler is not None or force_kernel is not None):
            raise ValueError(f"use_bouc_wen_kernels: the damper model is {self.model!r}, not 'BoucWen'")
        self._step_compiler = step_compiler
        self._step_kernels = {}
        self._force_kernel = force_kernel
        if step_compiler is not None and prepare_dt_s is not None:
            n_sub = self.sub_steps(_finite("prepare_dt_s", prepare_dt_s))
            self._step_kernels[n_sub] = step_compiler(n_sub)

    def sub_steps(self, dt_s: float) -> int:
        """Backward-Euler sub-steps of the Bouc-Wen states in a step of ``dt_s`` [s]."""
        return max(1, math.ceil(dt_s / self.bw_max_substep_s - 1e-9))

    @property
    def compiled(self) -> bool:
        """True when the Bouc-Wen step and force run compiled."""
        return self._step_compiler is not None and self._force_kernel is not None

    # ---------------------------------------------------------------- state I/O
    def get_state(self) -> dict[str, float]:
        """Copy of the state as a plain ``{key: float}`` dict (keys :data:`STATE_KEYS`)."""
        return dict(self._s)

    def set_state(self, state: Mapping[str, float]) -> None:
        """Restore a state from :meth:`get_state` (all :data:`STATE_KEYS`, finite floats)."""
        missing = [k for k in STATE_KEYS if k not in state]
        extra = sorted(set(state) - set(STATE_KEYS))
        if missing or extra:
            raise ValueError(f"state: missing keys {missing} / unexpected keys {extra}")
        new = {k: _finite(f"state[{k!r}]", state[k]) for k in STATE_KEYS}
        if not self.i_min_A <= new["i_eff_A"] <= self.i_max_A:
            raise ValueError(
                f"state['i_eff_A']: expected a current in [{self.i_min_A}, {self.i_max_A}] A, got {new['i_eff_A']!r}"
            )
        if new["accel_sign"] not in (1.0, -1.0):
            raise ValueError(f"state['accel_sign']: expected +1.0 or -1.0, got {new['accel_sign']!r}")
        self._s = new

    @property
    def i_eff_A(self) -> float:
        """Effective (lagged) current [A]."""
        return self._s["i_eff_A"]

    @property
    def energy_J(self) -> float:
        """Electrical energy consumed so far, Eq. 8.2 [J]."""
        return self._s["energy_J"]

    def params(self) -> dict[str, float]:
        """Model parameters at the present effective current."""
        return self.table.at_scalar(self._s["i_eff_A"])

    # ------------------------------------------------------------------ physics
    def _force(self, x: float, v: float, p: Mapping[str, float], accel_sign: float, y: float, z: float) -> float:
        # x, v and the table row are floats (checked by the callers): plain math, no detection
        if self._force_kernel is not None:
            return self._force_kernel(x, v, y, z, self._s["i_eff_A"])[0]
        f = float(model_force(self.model, x, v, p, accel_sign=accel_sign, y=y, z=z, xp=MATH))
        return min(max(f, -self.f_max_N), self.f_max_N)

    def force(self, x_rel: float, v_rel: float) -> float:
        """Saturated force [N] at the present state without advancing it.

        The acceleration sign is derived from ``v_rel`` against the stored previous velocity
        exactly as :meth:`step` would (a repeated velocity keeps the stored sign).
        """
        x = _finite("x_rel", x_rel)
        v = _finite("v_rel", v_rel)
        s = self._s
        sign = accel_sign_update(v, s["v_prev_mps"], s["accel_sign"])
        p = None if self._force_kernel is not None else self.params()
        return self._force(x, v, p, sign, s["bw_y_m"], s["bw_z_m"])

    def step(self, x_rel: float, v_rel: float, i_cmd: float, dt: float) -> float:
        """Advance by ``dt`` [s] with inputs held and return the force ``F_d`` [N] at ``t + dt``.

        Args: ``x_rel`` deflection [m], ``v_rel`` deflection rate [m/s], ``i_cmd`` commanded
        current [A] (clipped to the bounds), ``dt`` step [s] (> 0).
        """
        x = _finite("x_rel", x_rel)
        v = _finite("v_rel", v_rel)
        dt = _finite("dt", dt)
        if dt <= 0.0:
            raise ValueError(f"dt: expected a step > 0 s, got {dt!r}")
        i_cmd_c, clipped = clip_current(_finite("i_cmd", i_cmd), self.i_min_A, self.i_max_A)
        s = self._s
        self.last_current_clipped = clipped
        if clipped:
            s["n_current_clipped"] += 1.0
            if self.warn_on_clip and not self._warned:
                self._warned = True
                warnings.warn(
                    f"MRDamper: i_cmd={i_cmd!r} A outside [{self.i_min_A}, {self.i_max_A}] A, "
                    f"clipped (counted in state['n_current_clipped']; warned once)",
                    CurrentClippedWarning,
                    stacklevel=2,
                )
        i0 = s["i_eff_A"]
        s["energy_J"] += float(lag_energy_J(i0, i_cmd_c, dt, self.tau_s, self.voltage_V))
        if self.model == "BoucWen":
            s["bw_y_m"], s["bw_z_m"] = self._bouc_wen_states(x, v, i0, i_cmd_c, dt)
        s["i_eff_A"] = lag_step(i0, i_cmd_c, dt, self.tau_s)
        s["accel_sign"] = accel_sign_update(v, s["v_prev_mps"], s["accel_sign"])
        s["v_prev_mps"] = v
        s["time_s"] += dt
        p = None if self._force_kernel is not None else self.params()
        f = self._force(x, v, p, s["accel_sign"], s["bw_y_m"], s["bw_z_m"])
        s["force_N"] = f
        return f

    def _bouc_wen_states(self, x: float, v: float, i0: float, i_cmd: float, dt: float) -> tuple[float, float]:
        """Bouc-Wen ``(y, z)`` [m] at ``t + dt``: ``n_sub`` backward-Euler sub-steps, each after
        the current lag over the sub-step (compiled when installed, else Brent per sub-step)."""
        s = self._s
        n_sub = self.sub_steps(dt)
        if self._step_compiler is not None:
            kernel = self._step_kernels.get(n_sub, False)
            if kernel is False:
                kernel = self._step_kernels[n_sub] = self._step_compiler(n_sub)
            if kernel is not None:
                y, z, ok = kernel(x, v, s["bw_y_m"], s["bw_z_m"], i0, i_cmd, dt)
                if ok:
                    return y, z
                self.kernel_fallbacks += 1
        h = dt / n_sub
        y, z, i_e = s["bw_y_m"], s["bw_z_m"], i0
        for _ in range(n_sub):
            i_e = lag_step(i_e, i_cmd, h, self.tau_s)
            y, z = bouc_wen_backward_euler(x, v, y, z, self.table.at_scalar(i_e), h)
        return y, z
