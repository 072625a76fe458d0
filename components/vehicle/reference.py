"""Monolithic reference simulator: vehicle + MR damper + current lag as one ODE (docs/models.md §3).

The whole quarter car (Eqs. 4.1-4.5) or full car (Eqs. 4.18-4.25) is integrated together with
the damper model (Chapter 3), the first-order current lag ``di_eff/dt = (i_cmd - i_eff)/tau``
(Section 3.5, tau = 3 ms) and, for the modified Bouc-Wen model, its internal states ``y, z``,
with :func:`scipy.integrate.solve_ivp` at tight tolerances.  It measures the error of the
co-simulation (sampled, zero-order-hold coupling of FMUs) later on.

Solver.  The default is ``LSODA`` (rtol 1e-10, atol 1e-12): the system is mildly stiff (the
1.1 A pre-yield slope ``C_pr ~ 8e4 N s/m`` on the 35 kg wheel is an eigenvalue near
``-2.4e3 1/s``; Bouc-Wen's ``z`` relaxes faster still) while most of the time it is not;
LSODA switches between Adams (non-stiff) and BDF (stiff) automatically and needs no
user Jacobian (solver timings in docs/design-notes.md).
``Radau``/``BDF`` remain available (``method=``) for very stiff Bouc-Wen parameter sets.
The right-hand side is only piecewise smooth (yield kinks, saturation, road breakpoints):
integration restarts at the ``breakpoints`` the caller gives (bump start/end, current steps)
and ``max_step`` keeps the step below the shortest input feature.

Hysteretic NonlinHBV / modNonlinHBV: the force depends on the sign ``s`` of the piston
acceleration ``a_rel = d(v_rel)/dt``, which itself depends on the force: an algebraic loop.
It is resolved explicitly as a hybrid system.  With every other input fixed,
``a_rel = a_0 - G F_d`` (``G = 1/m_s + 1/m_us`` for the quarter car, the positive-definite
matrix ``-C_v B_F`` for the full car).  For ``C_pr > C_po`` and ``V_0 >= 0`` the accelerating
branch never exceeds the decelerating one (``F(+1) <= F(-1)``), so ``a(+1) >= a(-1)`` and
at least one sign is consistent with the acceleration it produces:

* only ``+1`` consistent (``a(-1) > 0``) -> ``+1``; only ``-1`` consistent (``a(+1) < 0``)
  -> ``-1``;
* both consistent (``a(-1) <= 0 <= a(+1)``, inside the hysteresis band) -> keep the
  previous sign (hysteresis memory).

The sign is therefore a discrete state held over each integration segment; a terminal event
``s a_rel(s) + eps_a = 0`` (crossing downwards) ends the segment when the held sign stops
being consistent, the sign flips (and, for the full car, any other damper made inconsistent
by the jump flips too) and integration restarts.  ``eps_a = 1e-7 m/s^2`` is a switching
hysteresis that keeps a restart from re-triggering at once where both branches coincide
(post-yield); it delays a switch by ``eps_a / jerk`` (well below 1 ns here).

Results are dicts of numpy arrays on the requested output grid (see
:func:`simulate_quarter_car`, :func:`simulate_full_car`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from mr_cosim.components.vehicle import full_car as fc
from mr_cosim.components.vehicle import quarter_car as qc
from mr_cosim.components.vehicle.discretise import StateSpace
from mr_cosim.components.vehicle.reference_dampers import CallableDamper, DamperLaw, LinearDamper, MRDamperLaw
from mr_cosim.components.vehicle.reference_inputs import current_function, road_breakpoints, road_functions

FloatArray = NDArray[np.float64]

#: Switching hysteresis of the acceleration-sign events [m/s^2] (see module docstring).
ACCEL_SIGN_EPS_MPS2 = 1e-7
#: Default electrical supply voltage of Eq. 8.2 [V].
DEFAULT_VOLTAGE_V = 12.0


# =============================================================================== core
@dataclass(frozen=True)
class _Plant:
    """Method 1 system plus the rows that pick damper deflections/rates."""

    ss: StateSpace
    n: int  # number of dampers
    Cx: FloatArray  # (n, nx) damper deflection x_rel
    Cv: FloatArray  # (n, nx) damper rate v_rel
    K_t: FloatArray  # (n,) tyre stiffnesses [N/m]
    wheel_rows: FloatArray  # (n,) indices of the wheel heights in the state vector


def _quarter_plant(p: qc.QuarterCarParams) -> _Plant:
    ss = qc.method1_state_space(p)
    Cx = ss.C[[ss.output_index("x_rel")]]
    Cv = ss.C[[ss.output_index("v_rel")]]
    return _Plant(ss, 1, Cx, Cv, np.array([p.K_t]), np.array([1]))


def _full_plant(p: fc.FullCarParams) -> _Plant:
    ss = fc.method1_state_space(p)
    Cx = ss.C[[ss.output_index(f"x_rel_{c}") for c in fc.CORNERS]]
    Cv = ss.C[[ss.output_index(f"v_rel_{c}") for c in fc.CORNERS]]
    return _Plant(ss, 4, Cx, Cv, np.asarray(p.K_t), np.arange(6, 10))


@dataclass(frozen=True)
class _Settings:
    """Solver and plant settings of one reference run (see :func:`simulate_quarter_car`)."""

    rtol: float
    atol: float
    method: str
    max_step: float
    tau_s: float
    i_min_A: float
    i_max_A: float
    voltage_V: float
    max_sign_switches: int

    def check(self) -> None:
        for name in ("rtol", "atol", "max_step", "tau_s"):
            val = getattr(self, name)
            if not (math.isfinite(val) and val > 0.0):
                raise ValueError(f"{name} must be a finite value > 0, got {val!r}")


@dataclass(frozen=True)
class _Layout:
    """Where everything sits in the ODE state:
    ``[vehicle (nx) | i_eff (n) | internal (sum n_int) | E_el (n) | W_d (n) | W_road]``."""

    nx: int
    n: int
    n_int: tuple[int, ...]
    o_i: int
    o_int: int
    int_slices: tuple[slice, ...]
    o_e: int
    o_wd: int
    o_wr: int

    @property
    def n_y(self) -> int:
        return self.o_wr + 1

    @classmethod
    def of(cls, plant: _Plant, dampers: Sequence[DamperLaw]) -> _Layout:
        nx, n = plant.ss.n_states, plant.n
        n_int = tuple(int(d.n_internal) for d in dampers)
        o_i, o_int = nx, nx + n
        slices, pos = [], o_int
        for k in range(n):
            slices.append(slice(pos, pos + n_int[k]))
            pos += n_int[k]
        return cls(nx, n, n_int, o_i, o_int, tuple(slices), pos, pos + n, pos + 2 * n)


def _check_dampers(plant: _Plant, dampers: Sequence[DamperLaw]) -> None:
    if len(dampers) != plant.n:
        raise ValueError(f"damper: expected 1 law or {plant.n} laws, got {len(dampers)}")
    for d in dampers:
        if not isinstance(d, DamperLaw):
            raise TypeError(f"damper: {d!r} does not implement the DamperLaw protocol")


def _output_grid(t_end: float, t_out: ArrayLike | None) -> FloatArray:
    """The output times: ``t_out``, or the 1 ms plant grid ending exactly at ``t_end``."""
    if t_out is None:
        t_grid = np.arange(int(math.floor(t_end / 1e-3 + 1e-9)) + 1) * 1e-3
        t_grid = t_grid[t_grid < t_end - 1e-12]
        t_grid = np.append(t_grid, t_end)
    else:
        t_grid = np.asarray(t_out, dtype=float).ravel()
    if t_grid.size == 0 or np.any(np.diff(t_grid) <= 0) or t_grid[0] < 0 or t_grid[-1] > t_end + 1e-12:
        raise ValueError("t_out must be strictly increasing within [0, t_end] s")
    return t_grid


def _initial_state(
    plant: _Plant, lay: _Layout, x0: ArrayLike | None, i_eff0: ArrayLike | None, i_min_A: float
) -> FloatArray:
    y0 = np.zeros(lay.n_y)
    if x0 is not None:
        x0 = np.asarray(x0, dtype=float).ravel()
        if x0.shape != (lay.nx,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"x0 must hold {lay.nx} finite values {plant.ss.state_names}")
        y0[: lay.nx] = x0
    y0[lay.o_i : lay.o_int] = i_min_A if i_eff0 is None else np.broadcast_to(np.asarray(i_eff0, dtype=float), (lay.n,))
    if not np.all(np.isfinite(y0)):
        raise ValueError("i_eff0 must be finite")
    return y0


class _ReferenceODE:
    """Right-hand side, damper forces and acceleration-sign events of the monolithic system."""

    def __init__(self, plant: _Plant, dampers: Sequence[DamperLaw], road: Any, current: Any, st: _Settings) -> None:
        self.plant, self.dampers, self.st = plant, list(dampers), st
        self.lay = _Layout.of(plant, dampers)
        self.height, self.rate = road_functions(road, plant.n)
        self.i_cmd_fn = current_function(current, plant.n, st.i_min_A, st.i_max_A)
        self.uses_current = any(d.uses_current for d in dampers)
        self.hyst = np.array([d.uses_accel_sign for d in dampers])
        self.any_internal = any(self.lay.n_int)
        n = plant.n
        # one stateless law at every corner: evaluate the four forces in one vectorised call
        self.shared_law = (
            dampers[0]
            if n > 1
            and all(d is dampers[0] for d in dampers)
            and hasattr(dampers[0], "forces")
            and dampers[0].n_internal == 0
            else None
        )
        self._u = np.empty(2 * n)
        self._accel_key: Any = None
        self._accel_value: Any = None

    def forces(self, t: float, y: FloatArray, signs: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(F_d, x_rel, v_rel)`` of every damper at state ``y``."""
        lay, d = self.lay, self.dampers
        x = y[: lay.nx]
        xr = self.plant.Cx @ x
        vr = self.plant.Cv @ x
        if self.shared_law is not None:
            F = self.shared_law.forces(xr, vr, y[lay.o_i : lay.o_int], signs)
        elif lay.n == 1:
            F = np.array(
                [d[0].force(float(xr[0]), float(vr[0]), float(y[lay.o_i]), float(signs[0]), y[lay.int_slices[0]])]
            )
        else:
            F = np.array(
                [d[k].force(xr[k], vr[k], y[lay.o_i + k], signs[k], y[lay.int_slices[k]]) for k in range(lay.n)]
            )
        return F, xr, vr

    def rhs(self, t: float, y: FloatArray, signs: FloatArray) -> FloatArray:
        lay, plant = self.lay, self.plant
        n, nx = lay.n, lay.nx
        F, xr, vr = self.forces(t, y, signs)
        zr = self.height(t)
        self._u[:n] = F
        self._u[n:] = zr
        dy = np.empty(lay.n_y)
        dy[:nx] = plant.ss.A @ y[:nx] + plant.ss.B @ self._u
        i_eff = y[lay.o_i : lay.o_int]
        if self.uses_current:
            dy[lay.o_i : lay.o_int] = (self.i_cmd_fn(t) - i_eff) / self.st.tau_s
            dy[lay.o_e : lay.o_wd] = self.st.voltage_V * np.abs(i_eff)
        else:
            dy[lay.o_i : lay.o_int] = 0.0
            dy[lay.o_e : lay.o_wd] = 0.0
        if self.any_internal:
            for k in range(n):
                if lay.n_int[k]:
                    dy[lay.int_slices[k]] = self.dampers[k].internal_rate(xr[k], vr[k], i_eff[k], y[lay.int_slices[k]])
        dy[lay.o_wd : lay.o_wr] = F * vr
        # power the road puts into the tyres: sum K_t (Z_r - Z_w) Zdot_r [W]
        dy[lay.o_wr] = (
            float(np.sum(plant.K_t * (zr - y[plant.wheel_rows]) * self.rate(t))) if self.rate is not None else 0.0
        )
        return dy

    def accel_rel(self, t: float, y: FloatArray, signs: FloatArray) -> FloatArray:
        """Relative piston accelerations; memoised, since solve_ivp evaluates every damper's
        event at the same ``(t, y)``."""
        key = (t, y.tobytes(), signs.tobytes())
        if self._accel_key == key:
            return self._accel_value
        F, _, _ = self.forces(t, y, signs)
        nx = self.lay.nx
        xdot = self.plant.ss.A @ y[:nx] + self.plant.ss.B @ np.concatenate([F, self.height(t)])
        self._accel_key, self._accel_value = key, self.plant.Cv @ xdot
        return self._accel_value

    def resolve_signs(self, t: float, y: FloatArray, signs: FloatArray) -> FloatArray:
        """Flip every hysteretic damper whose held sign is inconsistent (see module doc)."""
        signs = signs.copy()
        for _ in range(2 * self.lay.n + 1):
            g = signs * self.accel_rel(t, y, signs) + ACCEL_SIGN_EPS_MPS2
            bad = self.hyst & (g <= 1e-3 * ACCEL_SIGN_EPS_MPS2)
            if not np.any(bad):
                break
            k = int(np.argmax(bad))  # flip one at a time: coupling may settle the others
            signs[k] = -signs[k]
        return signs

    def events(self) -> list[Callable[..., float]] | None:
        """One terminal event per hysteretic damper: its acceleration sign turns inconsistent."""
        if not np.any(self.hyst):
            return None
        evs = []
        for k in np.flatnonzero(self.hyst):

            def ev(t: float, y: FloatArray, s: FloatArray, k: int = int(k)) -> float:
                return float(s[k] * self.accel_rel(t, y, s)[k] + ACCEL_SIGN_EPS_MPS2)

            ev.terminal = True
            ev.direction = -1
            evs.append(ev)
        return evs

    def switch_signs(self, sol: Any, signs: FloatArray) -> tuple[float, FloatArray, FloatArray]:
        """After a sign event: ``(t_event, y_event, new signs)``."""
        fired = [(float(te[0]), j, ye[0]) for j, (te, ye) in enumerate(zip(sol.t_events, sol.y_events)) if len(te)]
        te, j_ev, ye = min(fired, key=lambda f: f[0])
        new = self.resolve_signs(te, ye, signs)
        k_ev = int(np.flatnonzero(self.hyst)[j_ev])
        if new[k_ev] == signs[k_ev]:  # numerically grazing: flip the trigger anyway
            forced = signs.copy()
            forced[k_ev] = -forced[k_ev]
            new = self.resolve_signs(te, ye, forced)
            new[k_ev] = forced[k_ev]
        return te, ye, new


class _Samples:
    """The solution at the output grid, each time kept once."""

    def __init__(self, t_grid: FloatArray) -> None:
        self.t_grid = t_grid
        self.recorded = np.zeros(t_grid.size, dtype=bool)
        self.t: list[float] = []
        self.y: list[FloatArray] = []
        self.s: list[FloatArray] = []

    def add(self, ts: FloatArray, ys: FloatArray, s: FloatArray) -> None:
        idx = np.searchsorted(self.t_grid, ts)
        for j, t_j in enumerate(ts):
            i = idx[j]
            if i < self.t_grid.size and self.t_grid[i] == t_j and not self.recorded[i]:
                self.recorded[i] = True
                self.t.append(float(t_j))
                self.y.append(ys[:, j].copy())
                self.s.append(s.copy())

    def arrays(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        if not np.all(self.recorded):
            raise RuntimeError("reference: some output times were not reached")
        T, Y, S = np.array(self.t), np.array(self.y).T, np.array(self.s).T
        if not np.all(np.isfinite(Y)):
            raise FloatingPointError(
                "reference: the solution became non-finite; check the damper parameters, inputs and tolerances"
            )
        order = np.argsort(T, kind="stable")
        return T[order], Y[:, order], S[:, order]


def _integrate(ode: _ReferenceODE, y0: FloatArray, stops: list[float], samples: _Samples) -> int:
    """solve_ivp from breakpoint to breakpoint, restarting at every acceleration-sign switch;
    returns the number of switches."""
    st = ode.st
    signs = np.ones(ode.lay.n)
    if np.any(ode.hyst):
        signs = ode.resolve_signs(0.0, y0, signs)
    t0, y, n_switch = 0.0, y0, 0
    for stop in stops:
        while t0 < stop:
            inside = samples.t_grid[(samples.t_grid >= t0) & (samples.t_grid <= stop)]
            sol = solve_ivp(
                ode.rhs,
                (t0, stop),
                y,
                method=st.method,
                t_eval=np.union1d(inside, [t0, stop]),
                args=(signs,),
                rtol=st.rtol,
                atol=st.atol,
                max_step=st.max_step,
                events=ode.events(),
            )
            if sol.status < 0:
                raise RuntimeError(f"reference integration failed after t={t0} s: {sol.message}")
            samples.add(sol.t, sol.y, signs)
            if sol.status != 1:
                t0, y = stop, sol.y[:, -1]
                continue
            # a hysteretic damper's acceleration sign became inconsistent
            te, ye, new = ode.switch_signs(sol, signs)
            n_switch += int(np.sum(new != signs))
            if n_switch > st.max_sign_switches:
                raise RuntimeError(
                    f"reference: more than {st.max_sign_switches} acceleration-sign switches "
                    f"by t={te:.6g} s (chattering hysteretic damper?); raise "
                    "max_sign_switches or check the damper parameters"
                )
            signs, t0, y = new, te, ye
    return n_switch


def _simulate(
    plant: _Plant,
    dampers: Sequence[DamperLaw],
    current: Any,
    road: Any,
    t_end: float,
    t_out: ArrayLike | None,
    x0: ArrayLike | None,
    i_eff0: ArrayLike | None,
    breakpoints: Sequence[float],
    st: _Settings,
) -> dict[str, FloatArray]:
    _check_dampers(plant, dampers)
    if not (math.isfinite(t_end) and t_end > 0.0):
        raise ValueError(f"t_end must be a finite value > 0, got {t_end!r}")
    st.check()
    ode = _ReferenceODE(plant, dampers, road, current, st)
    samples = _Samples(_output_grid(t_end, t_out))
    y0 = _initial_state(plant, ode.lay, x0, i_eff0, st.i_min_A)
    stops = sorted(
        {float(b) for b in [*breakpoints, *road_breakpoints(road)] if 0.0 < float(b) < t_end} | {float(t_end)}
    )
    n_switch = _integrate(ode, y0, stops, samples)
    T, Y, S = samples.arrays()
    return _collect(ode, T, Y, S, n_switch)


def _collect(ode: _ReferenceODE, T: FloatArray, Y: FloatArray, S: FloatArray, n_switch: int) -> dict[str, FloatArray]:
    plant, lay, dampers = ode.plant, ode.lay, ode.dampers
    n, nx = lay.n, lay.nx
    nt = T.size
    F = np.empty((nt, n))
    ZR = np.empty((nt, n))
    IC = np.empty((nt, n))
    for j in range(nt):
        F[j] = ode.forces(T[j], Y[:, j], S[:, j])[0]
        ZR[j] = ode.height(T[j])
        IC[j] = ode.i_cmd_fn(T[j])
    U = np.concatenate([F, ZR], axis=1)
    out_vehicle = plant.ss.C @ Y[:nx] + plant.ss.D @ U.T
    xdot = plant.ss.A @ Y[:nx] + plant.ss.B @ U.T
    res: dict[str, FloatArray] = {"t": T}
    for k, name in enumerate(plant.ss.state_names):
        res[name] = Y[k].copy()
    for k, name in enumerate(plant.ss.output_names):
        res.setdefault(name, out_vehicle[k].copy())
    squeeze = (lambda a: a[:, 0]) if n == 1 else (lambda a: a)
    res["Z_r"] = squeeze(ZR)
    res["F_d"] = squeeze(F)
    res["i_cmd"] = squeeze(IC)
    res["i_eff"] = squeeze(Y[lay.o_i : lay.o_int].T)
    res["a_rel"] = squeeze((plant.Cv @ xdot).T)
    if any(d.uses_accel_sign for d in dampers):
        res["accel_sign"] = squeeze(S.T)
    for k, d in enumerate(dampers):
        if d.n_internal == 2:
            suffix = "" if n == 1 else f"_{fc.CORNERS[k]}"
            res[f"bw_y{suffix}"] = Y[lay.int_slices[k]][0].copy()
            res[f"bw_z{suffix}"] = Y[lay.int_slices[k]][1].copy()
    res["energy_J"] = squeeze(Y[lay.o_e : lay.o_wd].T)
    res["damper_work_J"] = squeeze(Y[lay.o_wd : lay.o_wr].T)
    if ode.rate is not None:
        res["road_work_J"] = Y[lay.o_wr].copy()
    res["n_sign_switches"] = np.asarray(n_switch)
    return res


# =============================================================================== public API
def _laws(damper: DamperLaw | Sequence[DamperLaw], n: int) -> list[DamperLaw]:
    if isinstance(damper, (list, tuple)):
        return list(damper)
    return [damper] * n


def simulate_quarter_car(
    damper: DamperLaw,
    current: Callable[[float], float] | float = 0.0,
    road: Any = None,
    t_end: float = 3.0,
    t_out: ArrayLike | None = None,
    params: qc.QuarterCarParams = qc.QuarterCarParams(),
    x0: ArrayLike | None = None,
    i_eff0: float | None = None,
    breakpoints: Sequence[float] = (),
    rtol: float = 1e-10,
    atol: float = 1e-12,
    method: str = "LSODA",
    max_step: float = 1e-3,
    tau_s: float = 0.003,
    i_min_A: float = 0.0,
    i_max_A: float = 1.1,
    voltage_V: float = DEFAULT_VOLTAGE_V,
    max_sign_switches: int = 100_000,
) -> dict[str, FloatArray]:
    """Monolithic quarter car (Eqs. 4.1-4.5) + damper + current lag, integrated with solve_ivp.

    Args:
        damper: a :class:`DamperLaw` (:class:`LinearDamper`, :class:`MRDamperLaw`, ...).
        current: commanded current [A], constant or ``f(t)``; clipped to
            ``[i_min_A, i_max_A]`` (the result's ``i_cmd`` is the clipped command).
        road: object with ``height(t)`` [m] (and ``rate(t)`` [m/s] to get ``road_work_J``)
            such as :class:`mr_cosim.components.road.profiles.StepBump`, or a callable ``t -> Z_r``.
        t_end: end time [s]; ``t_out`` output times [s] (default 1 ms grid).
        x0: initial ``[Z_s, Z_us, Zdot_s, Zdot_us]`` (default: equilibrium, zeros).
        i_eff0: initial effective current [A] (default ``i_min_A``, as
            :class:`mr_cosim.components.damper.mr_damper.MRDamper` starts).
        breakpoints: times [s] where the inputs are not smooth (restart points), added to
            :func:`road_breakpoints` of ``road`` (e.g. current steps).
        rtol, atol, method, max_step: solve_ivp settings (see module docstring).
        tau_s: current-lag time constant [s]; voltage_V: Eq. 8.2 supply voltage [V].
        max_sign_switches: guard against a chattering hysteretic damper (RuntimeError).

    Returns a dict of numpy arrays over ``t``: the states and the Eq. 4.5 outputs by name
    (``Z_s, Z_us, Zdot_s, Zdot_us, x_rel, v_rel, Zdd_s, Zdd_us``), ``Z_r``, ``F_d`` [N],
    ``i_cmd``, ``i_eff`` [A], ``a_rel`` [m/s^2], ``accel_sign`` (hysteretic models),
    ``bw_y``, ``bw_z`` [m] (BoucWen), ``energy_J`` (Eq. 8.2, ``int V i_eff dt``),
    ``damper_work_J`` (``int F_d v_rel dt``, dissipated), ``road_work_J`` (when the road has
    a rate) and the 0-d ``n_sign_switches``.
    """
    if road is None:
        raise ValueError("road: a road (e.g. mr_cosim.components.road.profiles.StepBump()) is required")
    return _simulate(
        _quarter_plant(params),
        _laws(damper, 1),
        current,
        road,
        t_end,
        t_out,
        x0,
        i_eff0,
        breakpoints,
        _Settings(rtol, atol, method, max_step, tau_s, i_min_A, i_max_A, voltage_V, max_sign_switches),
    )


def simulate_full_car(
    damper: DamperLaw | Sequence[DamperLaw],
    current: Callable[[float], ArrayLike] | ArrayLike = 0.0,
    road: Any = None,
    t_end: float = 3.0,
    t_out: ArrayLike | None = None,
    params: fc.FullCarParams = fc.FullCarParams(),
    x0: ArrayLike | None = None,
    i_eff0: ArrayLike | None = None,
    breakpoints: Sequence[float] = (),
    rtol: float = 1e-10,
    atol: float = 1e-12,
    method: str = "LSODA",
    max_step: float = 1e-3,
    tau_s: float = 0.003,
    i_min_A: float = 0.0,
    i_max_A: float = 1.1,
    voltage_V: float = DEFAULT_VOLTAGE_V,
    max_sign_switches: int = 100_000,
) -> dict[str, FloatArray]:
    """Monolithic 7-DoF full car (Eqs. 4.18-4.25) + four dampers + current lags.

    ``damper`` is one law (used at every corner) or four (FL, FR, RL, RR); ``current`` a
    constant, 4 values or ``f(t) -> 4 values`` [A]; ``road`` an object with ``height(t)`` (and
    ``rate(t)``) returning 4 corner heights, a :class:`mr_cosim.components.road.profiles.FullCarRoad`
    (``corner_heights``/``corner_rates``), or a callable ``t -> 4 heights``.
    Per-damper signals (``F_d``, ``i_eff``, ``i_cmd``, ``Z_r``, ``a_rel``, ``accel_sign``,
    ``energy_J``, ``damper_work_J``) have shape ``(n_t, 4)``; vehicle states and Eq. 4.25
    outputs are 1-D by name (``Z_b``, ``phi``, ``theta``, ``Z_w_FL``, ``x_rel_FL``, ...).
    Other arguments as in :func:`simulate_quarter_car`.
    """
    if road is None:
        raise ValueError("road: a four-corner road (e.g. mr_cosim.components.road.profiles.FullCarRoad) is required")
    return _simulate(
        _full_plant(params),
        _laws(damper, 4),
        current,
        road,
        t_end,
        t_out,
        x0,
        i_eff0,
        breakpoints,
        _Settings(rtol, atol, method, max_step, tau_s, i_min_A, i_max_A, voltage_V, max_sign_switches),
    )


__all__ = [
    "ACCEL_SIGN_EPS_MPS2",
    "CallableDamper",
    "DEFAULT_VOLTAGE_V",
    "DamperLaw",
    "LinearDamper",
    "MRDamperLaw",
    "road_breakpoints",
    "simulate_full_car",
    "simulate_quarter_car",
]
