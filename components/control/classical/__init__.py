"""Semi-active suspension controllers (thesis Chapters 6-7): pure control laws, no FMI.

See :mod:`mr_cosim.components.control.classical.base` for the common ``step(measurements, dt)`` contract.
"""

from mr_cosim.components.control.classical.adaptive_pid import AdaptiveGains, AdaptivePID
from mr_cosim.components.control.classical.current_map import INVERTIBLE_MODELS, ForceToCurrent
from mr_cosim.components.control.classical.full_car import PITCH_SIGN, ROLL_SIGN, AdaptiveCascadePID, FullCarPID
from mr_cosim.components.control.classical.passive import (
    HARD_CURRENT_A,
    HARD_LIMIT_S,
    HardCurrentLimitWarning,
    MRPassive,
)
from mr_cosim.components.control.classical.pid import PID, PIDLoop
from mr_cosim.components.control.classical.skyhook import HOOK_KINDS, HOOK_VARIANTS, HookController, hook_force_demand

__all__ = [
    "AdaptiveCascadePID",
    "AdaptiveGains",
    "AdaptivePID",
    "ForceToCurrent",
    "FullCarPID",
    "HARD_CURRENT_A",
    "HARD_LIMIT_S",
    "HOOK_KINDS",
    "HOOK_VARIANTS",
    "HardCurrentLimitWarning",
    "HookController",
    "INVERTIBLE_MODELS",
    "MRPassive",
    "PID",
    "PIDLoop",
    "PITCH_SIGN",
    "ROLL_SIGN",
    "hook_force_demand",
]
