"""What every NMPC of the project shares (thesis Sections 6.6, 7.3): the checks of its
construction, the solve-or-hold memory with its warm start, and the cost evaluation.

A subclass builds ``self.solver`` (:class:`~mr_cosim.components.control.nmpc.solver.BoxLeastSquaresSolver`)
from its own prediction, then calls :meth:`reset`; it implements ``_params(...)`` (the solver
parameters from the measured state and the preview) and its ``step``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mr_cosim.components.control.nmpc.solver import METHODS, BoxLeastSquaresSolver, SolveOrHold


class HorizonSettings:
    """Checks and horizon sizes shared by the NMPC settings records (dataclasses with the fields
    ``n_p``, ``hold_samples``, ``dt_s``, ``n_moves_max``, ``max_iter``, ``i_min_A``, ``i_max_A``,
    ``i_passive_A`` and ``method``)."""

    def check_horizon(self) -> None:
        """ValueError naming the field for a horizon, bound or method that cannot be used."""
        for name in ("n_p", "hold_samples", "n_moves_max", "max_iter"):
            val = getattr(self, name)
            if not (isinstance(val, (int, np.integer)) and val >= 1):
                raise ValueError(f"{name}: expected an integer >= 1, got {val!r}")
        if not (np.isfinite(self.dt_s) and self.dt_s > 0):
            raise ValueError(f"dt_s: expected a positive step in s, got {self.dt_s}")
        if not (0.0 <= self.i_min_A < self.i_max_A):
            raise ValueError(f"i_min_A/i_max_A: expected 0 <= i_min_A < i_max_A, got {self.i_min_A}, {self.i_max_A}")
        if not (self.i_min_A <= self.i_passive_A <= self.i_max_A):
            raise ValueError(f"i_passive_A: expected within [{self.i_min_A}, {self.i_max_A}] A, got {self.i_passive_A}")
        if self.method not in METHODS:
            raise ValueError(f"method: expected one of {METHODS}, got {self.method!r}")

    @property
    def n_moves(self) -> int:
        """Control-horizon length (optimised moves per current)."""
        return min(self.n_p, self.n_moves_max)

    @property
    def n_samples(self) -> int:
        """Prediction / preview horizon in samples of ``dt_s``."""
        return self.n_p * self.hold_samples

    @property
    def control_period_s(self) -> float:
        """Controller step [s] (Eq. 6.8 ZOH period): one move."""
        return self.hold_samples * self.dt_s


class NMPCBase:
    """Shared construction checks and solve-or-hold memory of an NMPC."""

    #: currents per move (4 for the full car: one per corner)
    currents_per_move: int = 1
    settings: Any
    solver: Any

    def _checked_scales(
        self, model_dt_s: float, output_scales: Any, output_names: tuple[str, ...], f_max_N: float | None = None
    ) -> np.ndarray:
        """The Eq. 6.20 normalisation as an array, after checking the prediction's sample time and
        the force saturation against the settings."""
        if abs(model_dt_s - self.settings.dt_s) > 1e-12:
            raise ValueError(f"model.dt_s ({model_dt_s}) must equal settings.dt_s ({self.settings.dt_s})")
        scales = np.asarray(output_scales, dtype=float).ravel()
        if scales.size != len(output_names) or not np.all(np.isfinite(scales) & (scales > 0)):
            raise ValueError(
                f"output_scales: expected {len(output_names)} positive finite values for "
                f"{output_names}, got {output_scales}"
            )
        if f_max_N is not None and not (np.isfinite(f_max_N) and f_max_N > 0):
            raise ValueError(f"f_max_N: expected a positive force in N, got {f_max_N}")
        return scales

    def _least_squares_solver(self, U: Any, P: Any, resid: Any, opts: dict, compile_functions: Any = None) -> None:
        """``self.solver``: Eq. 6.20's least squares ``|resid(U, P)|^2`` over the moves ``U`` within
        the settings' current bounds, with the settings' method and stopping rules."""
        s = self.settings
        n_u = int(U.numel())
        self.solver = BoxLeastSquaresSolver(
            U,
            P,
            resid,
            np.full(n_u, s.i_min_A),
            np.full(n_u, s.i_max_A),
            s.method,
            s.max_iter,
            s.tol,
            s.rtol_cost,
            opts,
            compile_functions,
        )

    def reset(self) -> None:
        """Forget the warm start; hold MRPassive until the first successful solve (a new
        :class:`~mr_cosim.components.control.nmpc.solver.SolveOrHold`, so shallow copies keep their own memory)."""
        self.memory = SolveOrHold(self.solver, self.settings.i_passive_A, group=self.currents_per_move)

    @property
    def last_current_A(self) -> float:
        """The first current applied at the last control step [A]."""
        return float(self.memory.last[0])

    def shifted_guess(self) -> np.ndarray:
        """Warm start: previous moves shifted by one move, last move repeated."""
        return self.memory.shifted_guess()

    def _params(self, *args: Any) -> np.ndarray:  # pragma: no cover - every NMPC defines it
        raise NotImplementedError

    def cost(self, moves_A: np.ndarray, *args: Any) -> float:
        """Eq. 6.20 cost of ``moves_A`` for the solver parameters of ``args`` (tests, diagnostics)."""
        return self.solver.cost(np.asarray(moves_A, dtype=float).ravel(), self._params(*args))


__all__ = ["HorizonSettings", "NMPCBase"]
