"""Skyhook, groundhook and hybrid semi-active control (thesis Section 2.5.2, Eqs. 2.2-2.5).

Measurements (SI, positive up, docs/ARCHITECTURE.md): body velocity ``Zdot_s`` [m/s], wheel
velocity ``Zdot_us`` [m/s], damper deflection ``x_rel = Z_s - Z_us`` [m] and rate ``v_rel`` [m/s].
The damper force ``F_d`` resists extension (``F_d = c v_rel`` for a viscous damper), so an ideal
sky damper on the body (``-c_sky Zdot_s``) needs ``F_d = c_sky Zdot_s`` and an ideal ground
damper on the wheel (``-c_gnd Zdot_us``) needs ``F_d = -c_gnd Zdot_us``; a semi-active damper can
only give them while they have the sign of ``v_rel``:

* skyhook (Eq. 2.2): on while ``Zdot_s v_rel > 0``;
* groundhook (Eq. 2.3): on while ``-Zdot_us v_rel > 0``;
* hybrid (Eqs. 2.4-2.5): ``K_hyb = mu K_sky + (1 - mu) K_gnd``.  Eq. 2.5 as printed lists both
  switching conditions with overlapping cases; we use the Soliman & Kaldas (2019) reading it
  cites: each hook contributes its share while its own condition holds,
  ``K = mu K_sky [Zdot_s v_rel > 0] + (1 - mu) K_gnd [-Zdot_us v_rel > 0]`` (= ``K_hyb`` when
  both hold, Eq. 2.4), never below ``K_min``.  ``mu = 1`` is skyhook, ``mu = 0`` groundhook.

Variants: ``on_off`` demands the damping coefficient of Eqs. 2.2-2.5, ``F = K v_rel``;
``continuous`` demands the ideal hook force itself (``c_sky Zdot_s``, ``-c_gnd Zdot_us`` or their
``mu`` blend) while the condition holds and ``K_min v_rel`` otherwise.  The force demand is
mapped to a current through the damper model (:class:`ForceToCurrent`, Section 3.5), so the
command is always within ``[i_min_A, i_max_A]``; a zero or non-dissipative demand (hook off
without minimum damping, ``v_rel = 0``) gives ``i_min_A``.  The law is memoryless (no state).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import ClassVar

from mr_cosim.components.control.classical.base import Controller, check_dt, nonneg
from mr_cosim.components.control.classical.current_map import ForceToCurrent

HOOK_KINDS = ("skyhook", "groundhook", "hybrid")
HOOK_VARIANTS = ("on_off", "continuous")


def hook_conditions(zdot_s: float, zdot_us: float, v_rel: float) -> tuple[bool, bool]:
    """(skyhook on, groundhook on): ``Zdot_s v_rel > 0`` (Eq. 2.2), ``-Zdot_us v_rel > 0`` (Eq. 2.3)."""
    return zdot_s * v_rel > 0.0, -zdot_us * v_rel > 0.0


def hook_force_demand(
    kind: str,
    variant: str,
    zdot_s: float,
    zdot_us: float,
    v_rel: float,
    *,
    c_sky: float,
    c_gnd: float,
    c_min: float,
    mu: float,
) -> float:
    """Demanded damper force [N] of Eqs. 2.2-2.5 (see the module docstring for the variants)."""
    if kind not in HOOK_KINDS:
        raise ValueError(f"kind: expected one of {HOOK_KINDS}, got {kind!r}")
    if variant not in HOOK_VARIANTS:
        raise ValueError(f"variant: expected one of {HOOK_VARIANTS}, got {variant!r}")
    w_sky = {"skyhook": 1.0, "groundhook": 0.0, "hybrid": mu}[kind]
    sky_on, gnd_on = hook_conditions(zdot_s, zdot_us, v_rel)
    if variant == "on_off":
        k = w_sky * c_sky * sky_on + (1.0 - w_sky) * c_gnd * gnd_on
        return max(k, c_min) * v_rel
    force = w_sky * c_sky * zdot_s * sky_on - (1.0 - w_sky) * c_gnd * zdot_us * gnd_on
    floor = c_min * v_rel
    if not (sky_on and w_sky > 0.0) and not (gnd_on and w_sky < 1.0):
        return floor
    # both terms have the sign of v_rel when on: keep at least the minimum damping
    return force if abs(force) >= abs(floor) else floor


class HookController(Controller):
    """Skyhook / groundhook / hybrid law (Eqs. 2.2-2.5) mapped to a current through the damper model."""

    MEASUREMENTS: ClassVar[tuple[str, ...]] = ("Zdot_s", "Zdot_us", "x_rel", "v_rel")

    def __init__(
        self,
        mapper: ForceToCurrent,
        kind: str = "skyhook",
        variant: str = "on_off",
        *,
        c_sky: float = 3000.0,
        c_gnd: float = 3000.0,
        c_min: float = 0.0,
        mu: float = 0.5,
    ) -> None:
        super().__init__(mapper.i_min_A, mapper.i_max_A)
        if kind not in HOOK_KINDS:
            raise ValueError(f"kind: expected one of {HOOK_KINDS}, got {kind!r}")
        if variant not in HOOK_VARIANTS:
            raise ValueError(f"variant: expected one of {HOOK_VARIANTS}, got {variant!r}")
        self.mapper = mapper
        self.kind = kind
        self.variant = variant
        self.c_sky = nonneg("c_sky", c_sky)
        self.c_gnd = nonneg("c_gnd", c_gnd)
        self.c_min = nonneg("c_min", c_min)
        mu = float(mu)
        if not (math.isfinite(mu) and 0.0 <= mu <= 1.0):
            raise ValueError(f"mu: expected a ratio in [0, 1], got {mu!r}")
        self.mu = mu

    def force_demand(self, measurements: Mapping[str, float]) -> float:
        m = self.measurements(measurements)
        return hook_force_demand(
            self.kind,
            self.variant,
            m["Zdot_s"],
            m["Zdot_us"],
            m["v_rel"],
            c_sky=self.c_sky,
            c_gnd=self.c_gnd,
            c_min=self.c_min,
            mu=self.mu,
        )

    def output(self, measurements: Mapping[str, float]) -> float:
        m = self.measurements(measurements)
        force = hook_force_demand(
            self.kind,
            self.variant,
            m["Zdot_s"],
            m["Zdot_us"],
            m["v_rel"],
            c_sky=self.c_sky,
            c_gnd=self.c_gnd,
            c_min=self.c_min,
            mu=self.mu,
        )
        if force * m["v_rel"] <= 0.0:  # hook off without minimum damping, or v_rel = 0: lowest current
            return self.i_min_A
        accel_sign = 1.0 if m["v_rel"] >= 0.0 else -1.0  # HBV laws: loading branch of the motion
        return self.clip(self.mapper.current(force, m["x_rel"], m["v_rel"], accel_sign))

    def step(self, measurements: Mapping[str, float], dt: float) -> float:
        check_dt(dt)
        return self.output(measurements)
