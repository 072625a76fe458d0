"""Semi-active suspension controllers (thesis Chapters 6-7): pure control laws, no FMI.

See :mod:`components.controllers.base` for the common ``step(measurements, dt)`` contract.
"""
from components.controllers.adaptive_pid import AdaptiveGains, AdaptivePID
from components.controllers.current_map import INVERTIBLE_MODELS, ForceToCurrent
from components.controllers.full_car import PITCH_SIGN, ROLL_SIGN, AdaptiveCascadePID, FullCarPID
from components.controllers.passive import HARD_CURRENT_A, HARD_LIMIT_S, HardCurrentLimitWarning, MRPassive
from components.controllers.pid import PID, PIDLoop
from components.controllers.skyhook import HOOK_KINDS, HOOK_VARIANTS, HookController, hook_force_demand

__all__ = ["AdaptiveCascadePID", "AdaptiveGains", "AdaptivePID", "ForceToCurrent", "FullCarPID",
           "HARD_CURRENT_A", "HARD_LIMIT_S", "HOOK_KINDS", "HOOK_VARIANTS", "HardCurrentLimitWarning",
           "HookController", "INVERTIBLE_MODELS", "MRPassive", "PID", "PIDLoop", "PITCH_SIGN", "ROLL_SIGN",
           "hook_force_demand"]
