"""Box-constrained least-squares NLP solver shared by the quarter- and full-car NMPCs.

The NMPC cost of thesis Eq. 6.20 is a sum of squares ``J(U) = |r(U, p)|^2`` of smooth
residuals (Q-weighted normalised outputs over the horizon and R-weighted moves) with simple
bounds ``lb <= U <= ub`` on the current moves (0 ... 1.1 A).  Methods:

* ``"gauss-newton"`` (default): SQP with the Gauss-Newton Hessian ``2 J_r^T J_r`` (positive
  semi-definite, so every QP is convex) and gradient ``2 J_r^T r`` from exact casadi forward
  derivatives, a dense box QP per iteration (casadi ``conic`` with qrqp), Armijo
  backtracking on the true cost; stops when the step or the relative cost decrease is below
  tolerance, or at the iteration cap (thesis: 35);
* ``"rti"``: one such iteration per control step (real-time iteration);
* ``"ipopt"`` / ``"sqpmethod"``: casadi ``nlpsol`` with the exact Hessian, for comparison.

Everything is built once; the changing data (state, preview) are parameters ``p`` and the
initial guess is passed per call (warm start).  A horizon may instead hand over its own cost and
Gauss-Newton functions (:meth:`BoxLeastSquaresSolver.from_functions`, the condensed off-road
horizon), and a :data:`FunctionCompiler` may swap both for compiled C (``mr_cosim.codegen``).  ``solve`` raises ``RuntimeError`` on a
failure the caller must handle (hold the last feasible current).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

METHODS: tuple[str, ...] = ("gauss-newton", "rti", "ipopt", "sqpmethod")

#: ``compile(functions) -> compiled functions | None``: code generation hook (the caller owns any
#: files and the compiler; ``None`` = keep the interpreted functions).
FunctionCompiler = Callable[[Sequence[ca.Function]], "Sequence[ca.Function] | None"]

#: casadi options to JIT-compile a Function with the system C compiler.
JIT_OPTIONS: dict = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O1"], "verbose": False}}


class BoxLeastSquaresSolver:
    """``min_U |r(U, p)|^2  s.t.  lb <= U <= ub`` (see module docstring).

    ``U``, ``P``: casadi symbols (SX or MX) of the decision variables and parameters;
    ``resid``: residual expression in them; ``function_options``: casadi Function options
    (e.g. :data:`JIT_OPTIONS`); ``compile_functions``: :data:`FunctionCompiler` for the cost and
    Gauss-Newton functions.
    """

    def __init__(
        self,
        U: ca.SX | ca.MX,
        P: ca.SX | ca.MX,
        resid: ca.SX | ca.MX,
        lb: np.ndarray,
        ub: np.ndarray,
        method: str = "gauss-newton",
        max_iter: int = 35,
        tol: float = 1e-5,
        rtol_cost: float = 1e-6,
        function_options: dict | None = None,
        compile_functions: FunctionCompiler | None = None,
    ) -> None:
        opts = dict(function_options or {})
        self._setup(int(U.numel()), int(P.numel()), lb, ub, method, max_iter, tol, rtol_cost)
        J = ca.sumsqr(resid)
        self._cost = ca.Function("nmpc_cost", [U, P], [J], opts)
        if method in ("gauss-newton", "rti"):
            # residual and its exact forward-mode Jacobian; the Gauss-Newton products
            # J_r^T J_r, J_r^T r as dense matrix products in an MX wrapper (far fewer
            # instructions than expanding them element by element in SX).
            rj = ca.Function("nmpc_residual", [U, P], [resid, ca.jacobian(resid, U)], opts)
            Um, Pm = ca.MX.sym("U", self.n_u), ca.MX.sym("P", self.n_p)
            r_mx, jr_mx = rj(Um, Pm)
            self._gn = ca.Function(
                "nmpc_gn", [Um, Pm], [ca.sumsqr(r_mx), 2.0 * ca.mtimes(jr_mx.T, jr_mx), 2.0 * ca.mtimes(jr_mx.T, r_mx)]
            )
            self._compile(compile_functions)
        else:
            nlp = {"x": U, "p": P, "f": J}
            if method == "ipopt":
                nopts = {
                    "print_time": False,
                    "error_on_fail": False,
                    "ipopt": {
                        "print_level": 0,
                        "sb": "yes",
                        "max_iter": max_iter,
                        "tol": 1e-6,
                        "warm_start_init_point": "yes",
                    },
                }
            else:
                nopts = {
                    "print_time": False,
                    "print_header": False,
                    "print_iteration": False,
                    "print_status": False,
                    "error_on_fail": False,
                    "qpsol": "qrqp",
                    "max_iter": max_iter,
                    "tol_du": 1e-6,
                    "qpsol_options": {
                        "print_iter": False,
                        "print_header": False,
                        "print_info": False,
                        "error_on_fail": False,
                    },
                }
            self._nlp = ca.nlpsol("nmpc_nlp", method, nlp, nopts)

    @classmethod
    def from_functions(
        cls,
        cost: ca.Function,
        gauss_newton: ca.Function,
        lb: np.ndarray,
        ub: np.ndarray,
        method: str = "gauss-newton",
        max_iter: int = 35,
        tol: float = 1e-5,
        rtol_cost: float = 1e-6,
        compile_functions: FunctionCompiler | None = None,
    ) -> BoxLeastSquaresSolver:
        """Solver over given functions ``cost(U, P) -> J`` and ``gauss_newton(U, P) -> (J, H, g)``
        (``H = 2 J_r^T J_r``, ``g = 2 J_r^T r``; e.g. a condensed horizon that propagates its own
        sensitivities).  Gauss-Newton / RTI only."""
        if method not in ("gauss-newton", "rti"):
            raise ValueError(
                f"method: expected 'gauss-newton' or 'rti' for a Gauss-Newton function pair, got {method!r}"
            )
        self = cls.__new__(cls)
        self._setup(int(cost.size1_in(0)), int(cost.size1_in(1)), lb, ub, method, max_iter, tol, rtol_cost)
        self._cost, self._gn = cost, gauss_newton
        self.trial_gauss_newton = True
        self._compile(compile_functions)
        return self

    def _setup(
        self,
        n_u: int,
        n_p: int,
        lb: np.ndarray,
        ub: np.ndarray,
        method: str,
        max_iter: int,
        tol: float,
        rtol_cost: float,
    ) -> None:
        if method not in METHODS:
            raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
        self.n_u, self.n_p = n_u, n_p
        self.lb = np.asarray(lb, dtype=float).ravel()
        self.ub = np.asarray(ub, dtype=float).ravel()
        if self.lb.size != n_u or self.ub.size != n_u or np.any(self.lb > self.ub):
            raise ValueError(f"lb/ub: expected {n_u} bounds each with lb <= ub")
        self.method, self.max_iter, self.tol, self.rtol_cost = method, max_iter, tol, rtol_cost
        #: Evaluate full Gauss-Newton steps with the Gauss-Newton function (reused by the next
        #: iteration when accepted); set for :meth:`from_functions` (condensed horizons).
        self.trial_gauss_newton = False
        #: True when the cost / Gauss-Newton functions run as compiled C (``compile_functions``).
        self.compiled = False
        if method in ("gauss-newton", "rti"):
            self._qp = ca.conic(
                "nmpc_qp",
                "qrqp",
                {"h": ca.Sparsity.dense(n_u, n_u), "a": ca.Sparsity(0, n_u)},
                {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False},
            )

    def _compile(self, compile_functions: FunctionCompiler | None) -> None:
        """Swap the cost and Gauss-Newton functions for compiled ones (same names, inputs and
        outputs) when ``compile_functions`` gives them; ``None`` from it keeps the interpreted."""
        if compile_functions is None:
            return
        compiled = compile_functions([self._cost, self._gn])
        if compiled is not None:
            self._cost, self._gn = compiled
            self.compiled = True

    def cost(self, u: np.ndarray, p: np.ndarray) -> float:
        return float(self._cost(u, p))

    def gauss_newton_terms(self, u: np.ndarray, p: np.ndarray) -> tuple:
        """``(J, H, g)`` of the Gauss-Newton model at ``u`` (Gauss-Newton / RTI only)."""
        return self._gn(u, p)

    def solve(self, guess: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float, int, bool]:
        """``(U*, J(U*), iterations, converged)`` from ``guess``; raises RuntimeError on failure."""
        if self.method in ("gauss-newton", "rti"):
            return self._gauss_newton(np.asarray(guess, dtype=float), p)
        return self._nlpsol(np.asarray(guess, dtype=float), p)

    def _gauss_newton(self, u: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float, int, bool]:
        max_iter = 1 if self.method == "rti" else self.max_iter
        # full steps evaluated with the Gauss-Newton function when it costs about as much as the
        # cost (condensed horizons): an accepted step then starts the next iteration for free
        trial_gn = self.trial_gauss_newton and max_iter > 1
        lb, ub = self.lb, self.ub
        u = np.clip(u, lb, ub)
        converged = False
        it = 0
        cost = float("nan")
        terms = None
        for it in range(1, max_iter + 1):  # noqa: B007 - the count is reported after the loop
            J, H, g = terms if terms is not None else self._gn(u, p)
            cost = float(J)
            sol = self._qp(h=H, g=g, lbx=lb - u, ubx=ub - u)
            d = np.asarray(sol["x"]).ravel()
            if not (np.all(np.isfinite(d)) and np.isfinite(cost)):
                raise RuntimeError("Gauss-Newton: non-finite cost or QP step")
            slope = float(np.dot(np.asarray(g).ravel(), d))
            alpha = 1.0
            while True:  # Armijo backtracking on the true cost
                trial = np.clip(u + alpha * d, lb, ub)
                if trial_gn and alpha == 1.0:
                    terms = self._gn(trial, p)
                    c_trial = float(terms[0])
                else:
                    terms = None
                    c_trial = float(self._cost(trial, p))
                if c_trial <= cost + 1e-4 * alpha * slope or alpha < 1e-3:
                    break
                alpha *= 0.5
            if not c_trial <= cost:  # no descent along the Gauss-Newton step: stationary
                converged = True
                break
            step_norm = float(np.max(np.abs(trial - u)))
            decrease = cost - c_trial
            u, cost = trial, c_trial
            if step_norm <= self.tol or float(np.max(np.abs(d))) <= self.tol or decrease <= self.rtol_cost * abs(cost):
                converged = True
                break
        if self.method == "rti":
            converged = True  # one iteration per step is the method, not a cap
        return u, cost, it, converged

    def _nlpsol(self, u: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float, int, bool]:
        sol = self._nlp(x0=u, p=p, lbx=self.lb, ubx=self.ub)
        stats = self._nlp.stats()
        iters = int(stats.get("iter_count", 0))
        ret = str(stats.get("return_status", ""))
        moves = np.asarray(sol["x"]).ravel()
        cost = float(sol["f"])
        if not stats.get("success", False) and "max" not in ret.lower():
            raise RuntimeError(f"NLP failed: {ret}")
        return moves, cost, iters, bool(stats.get("success", False))


class SolveOrHold:
    """Warm start and failure rule shared by the NMPC components (quarter car, off-road, full car).

    Keeps the previous optimal moves (warm start: shifted by one move, last move repeated) and
    the currents last applied.  :meth:`solve` runs ``solver`` from the shifted guess; on
    non-finite parameters, a solver ``RuntimeError`` or a non-finite result it *holds*: every
    move is the last applied current (MRPassive ``passive_A`` before the first success) and
    the status is ``"failed_hold"``; otherwise the moves are clipped to the solver's bounds and
    the status is ``"optimal"`` or ``"max_iter"``.  The applied currents are always finite and
    within the bounds.  ``group``: currents per move (1 quarter car, 4 full car; moves are
    move-major).  :meth:`get_state` / :meth:`set_state` are the memory an FMU saves.
    """

    def __init__(self, solver: BoxLeastSquaresSolver, passive_A: float, group: int = 1) -> None:
        if not (isinstance(group, int) and group >= 1 and solver.n_u % group == 0):
            raise ValueError(f"group: expected an integer >= 1 dividing {solver.n_u} moves, got {group!r}")
        if not (np.all(solver.lb <= passive_A) and np.all(passive_A <= solver.ub)):
            raise ValueError(f"passive_A: expected a current within the bounds, got {passive_A!r}")
        self.solver, self.passive_A, self.group = solver, float(passive_A), group
        self.reset()

    def reset(self) -> None:
        """Forget the warm start; hold MRPassive until the first successful solve."""
        self._moves = np.full(self.solver.n_u, self.passive_A)
        self._last = np.full(self.group, self.passive_A)

    @property
    def moves(self) -> np.ndarray:
        """Moves of the last step (copy)."""
        return self._moves.copy()

    @property
    def last(self) -> np.ndarray:
        """Currents applied at the last step (copy, ``group`` values)."""
        return self._last.copy()

    def shifted_guess(self) -> np.ndarray:
        """Warm start: previous moves shifted by one move, last move repeated."""
        g = self.group
        return np.concatenate([self._moves[g:], self._moves[-g:]])

    def get_state(self) -> dict[str, np.ndarray]:
        return {"moves": self.moves, "last": self.last}

    def set_state(self, state: dict) -> None:
        """Restore :meth:`get_state` (shapes and bounds checked)."""
        moves = np.asarray(state["moves"], dtype=float).ravel()
        last = np.asarray(state["last"], dtype=float).ravel()
        if moves.shape != self._moves.shape or last.shape != self._last.shape:
            raise ValueError(
                f"NMPC state: expected {self._moves.size} moves and {self._last.size} "
                f"last currents, got {moves.size} and {last.size}"
            )
        lo, hi = float(np.min(self.solver.lb)), float(np.max(self.solver.ub))
        if not (np.all(np.isfinite(moves)) and np.all(np.isfinite(last)) and np.all((last >= lo) & (last <= hi))):
            raise ValueError("NMPC state: moves and last currents must be finite and within the bounds")
        self._moves, self._last = moves.copy(), last.copy()

    def solve(self, p: np.ndarray | None) -> tuple[np.ndarray, str, int, float, float]:
        """``(moves, status, iterations, solve_time_s, cost)``; ``p = None`` means invalid data."""
        t0 = time.perf_counter()
        guess = self.shifted_guess()
        status, iters, cost, moves = "failed_hold", 0, float("nan"), guess
        if p is not None and np.all(np.isfinite(p)):
            try:
                moves, cost, iters, converged = self.solver.solve(guess, p)
                if np.all(np.isfinite(moves)) and np.isfinite(cost):
                    status = "optimal" if converged else "max_iter"
            except RuntimeError:
                status = "failed_hold"
        dt = time.perf_counter() - t0
        if status == "failed_hold":
            moves = np.tile(self._last, self.solver.n_u // self.group)
        else:
            moves = np.clip(moves, self.solver.lb, self.solver.ub)
        self._moves, self._last = moves, moves[: self.group].copy()
        return moves.copy(), status, int(iters), dt, float(cost)
