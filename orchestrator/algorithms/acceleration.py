"""Interface fixed-point updates for the iterative scheme.

All work on *scaled* residuals ``r / s`` (``s = atol + rtol*|x|`` per interface value), so
signals of different units weigh alike.  ``x`` is the interface guess, ``hx = H(x)`` the outputs
obtained by re-stepping the group with it, ``r = hx - x``.

- :class:`Relaxation`: x ← x + ω r (constant ω).
- :class:`Aitken`: dynamic ω (Irons–Tuck / Küttler & Wall 2008),
  ω_k = −ω_{k−1} · r_{k−1}ᵀ(r_k − r_{k−1}) / ‖r_k − r_{k−1}‖².
- :class:`IQNILS`: interface quasi-Newton with inverse Jacobian from least squares
  (Degroote et al. 2009): V = [Δr], W = [Δx̃]; c = argmin ‖V c + r_k‖; x ← x̃_k + W c, with the
  secant pairs of the last ``reuse_steps`` macro steps kept (:meth:`IQNILS.drop_kept` forgets
  them, for a step that restarts without them).
"""

from __future__ import annotations

from collections import deque

import numpy as np


class Relaxation:
    def __init__(self, omega: float):
        self.omega0 = omega

    def start_step(self, scale: np.ndarray) -> None:
        self.scale = scale

    def update(self, x: np.ndarray, hx: np.ndarray, r: np.ndarray) -> np.ndarray:
        return x + self.omega0 * r

    def drop_kept(self) -> bool:
        """Forget what was kept from earlier macro steps; True if there was anything (none here)."""
        return False

    def end_step(self) -> None:
        pass


class Aitken(Relaxation):
    def start_step(self, scale: np.ndarray) -> None:
        super().start_step(scale)
        self.omega = self.omega0
        self.r_prev: np.ndarray | None = None

    def update(self, x: np.ndarray, hx: np.ndarray, r: np.ndarray) -> np.ndarray:
        rs = r / self.scale
        if self.r_prev is not None:
            d = rs - self.r_prev
            dd = float(d @ d)
            if dd > 0.0:
                self.omega = -self.omega * float(self.r_prev @ d) / dd
        self.r_prev = rs
        return x + self.omega * r


class IQNILS(Relaxation):
    def __init__(self, omega: float, reuse_steps: int, size: int):
        super().__init__(omega)
        self.size = size
        self.old: deque[tuple[list[np.ndarray], list[np.ndarray]]] = deque(maxlen=max(reuse_steps, 0) or None)
        self.reuse_steps = reuse_steps

    def start_step(self, scale: np.ndarray) -> None:
        super().start_step(scale)
        self.V: list[np.ndarray] = []
        self.W: list[np.ndarray] = []
        self.r_prev: np.ndarray | None = None
        self.hx_prev: np.ndarray | None = None

    def update(self, x: np.ndarray, hx: np.ndarray, r: np.ndarray) -> np.ndarray:
        rs = r / self.scale
        if self.r_prev is not None:
            self.V.append(rs - self.r_prev)
            self.W.append(hx - self.hx_prev)
        self.r_prev, self.hx_prev = rs, hx.copy()
        V = self.V[::-1]
        W = self.W[::-1]
        if self.reuse_steps:
            for v_old, w_old in reversed(self.old):
                if len(V) >= self.size:
                    break
                V += v_old
                W += w_old
        if not V:
            return x + self.omega0 * r
        V, W = V[: self.size], W[: self.size]
        c, *_ = np.linalg.lstsq(np.array(V).T, -rs, rcond=1e-12)
        return hx + np.array(W).T @ c

    def drop_kept(self) -> bool:
        """Forget the pairs kept from earlier steps; True if there were any."""
        had = bool(self.old)
        self.old.clear()
        return had

    def end_step(self) -> None:
        if self.reuse_steps and self.V:
            self.old.append((list(reversed(self.V)), list(reversed(self.W))))
