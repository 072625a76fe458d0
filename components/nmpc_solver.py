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
initial guess is passed per call (warm start).  ``solve`` raises ``RuntimeError`` on a
failure the caller must handle (hold the last feasible current).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

METHODS: tuple[str, ...] = ("gauss-newton", "rti", "ipopt", "sqpmethod")

#: casadi options to JIT-compile a Function with the system C compiler.
JIT_OPTIONS: dict = {"jit": True, "compiler": "shell",
                     "jit_options": {"flags": ["-O1"], "verbose": False}}


class BoxLeastSquaresSolver:
    """``min_U |r(U, p)|^2  s.t.  lb <= U <= ub`` (see module docstring).

    ``U``, ``P``: casadi symbols (SX or MX) of the decision variables and parameters;
    ``resid``: residual expression in them; ``function_options``: casadi Function options
    (e.g. :data:`JIT_OPTIONS`).
    """

    def __init__(self, U: ca.SX | ca.MX, P: ca.SX | ca.MX, resid: ca.SX | ca.MX,
                 lb: np.ndarray, ub: np.ndarray, method: str = "gauss-newton",
                 max_iter: int = 35, tol: float = 1e-5, rtol_cost: float = 1e-6,
                 function_options: dict | None = None) -> None:
        if method not in METHODS:
            raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
        opts = dict(function_options or {})
        n_u = int(U.numel())
        self.n_u, self.n_p = n_u, int(P.numel())
        self.lb = np.asarray(lb, dtype=float).ravel()
        self.ub = np.asarray(ub, dtype=float).ravel()
        if self.lb.size != n_u or self.ub.size != n_u or np.any(self.lb > self.ub):
            raise ValueError(f"lb/ub: expected {n_u} bounds each with lb <= ub")
        self.method, self.max_iter, self.tol, self.rtol_cost = method, max_iter, tol, rtol_cost
        J = ca.sumsqr(resid)
        self._cost = ca.Function("nmpc_cost", [U, P], [J], opts)
        if method in ("gauss-newton", "rti"):
            # residual and its exact forward-mode Jacobian; the Gauss-Newton products
            # J_r^T J_r, J_r^T r as dense matrix products in an MX wrapper (far fewer
            # instructions than expanding them element by element in SX).
            rj = ca.Function("nmpc_residual", [U, P], [resid, ca.jacobian(resid, U)], opts)
            Um, Pm = ca.MX.sym("U", n_u), ca.MX.sym("P", self.n_p)
            r_mx, jr_mx = rj(Um, Pm)
            self._gn = ca.Function("nmpc_gn", [Um, Pm],
                                   [ca.sumsqr(r_mx), 2.0 * ca.mtimes(jr_mx.T, jr_mx),
                                    2.0 * ca.mtimes(jr_mx.T, r_mx)])
            self._qp = ca.conic("nmpc_qp", "qrqp",
                                {"h": ca.Sparsity.dense(n_u, n_u), "a": ca.Sparsity(0, n_u)},
                                {"print_iter": False, "print_header": False,
                                 "print_info": False, "error_on_fail": False})
        else:
            nlp = {"x": U, "p": P, "f": J}
            if method == "ipopt":
                nopts = {"print_time": False, "error_on_fail": False,
                         "ipopt": {"print_level": 0, "sb": "yes", "max_iter": max_iter,
                                   "tol": 1e-6, "warm_start_init_point": "yes"}}
            else:
                nopts = {"print_time": False, "print_header": False, "print_iteration": False,
                         "print_status": False, "error_on_fail": False, "qpsol": "qrqp",
                         "max_iter": max_iter, "tol_du": 1e-6,
                         "qpsol_options": {"print_iter": False, "print_header": False,
                                           "print_info": False, "error_on_fail": False}}
            self._nlp = ca.nlpsol("nmpc_nlp", method, nlp, nopts)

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
        lb, ub = self.lb, self.ub
        u = np.clip(u, lb, ub)
        converged = False
        it = 0
        cost = float("nan")
        for it in range(1, max_iter + 1):
            J, H, g = self._gn(u, p)
            cost = float(J)
            sol = self._qp(h=H, g=g, lbx=lb - u, ubx=ub - u)
            d = np.asarray(sol["x"]).ravel()
            if not (np.all(np.isfinite(d)) and np.isfinite(cost)):
                raise RuntimeError("Gauss-Newton: non-finite cost or QP step")
            slope = float(np.dot(np.asarray(g).ravel(), d))
            alpha = 1.0
            while True:  # Armijo backtracking on the true cost
                trial = np.clip(u + alpha * d, lb, ub)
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
            if (step_norm <= self.tol or float(np.max(np.abs(d))) <= self.tol
                    or decrease <= self.rtol_cost * abs(cost)):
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
