"""Toy scenarios (dicts) written next to the built toy FMUs, plus their analytic references."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.linalg import expm

# stiff split two-mass system: light body 1 on a ground spring, heavy body 2, stiff damper between
M1, K0, M2, K, C, X0 = 1.0, 1000.0, 10.0, 20000.0, 1500.0, 0.01


def two_mass(algorithm: dict | None = None, stop_time: float = 0.3, step: float = 1e-3) -> dict:
    return {
        "name": "stiff two-mass",
        "stop_time": stop_time,
        "step": step,
        "components": {
            "m1": {"fmu": "ToyMass.fmu", "parameters": {"m": M1, "k0": K0, "x0": X0}, "feedthrough": False},
            "m2": {"fmu": "ToyMass.fmu", "parameters": {"m": M2}, "feedthrough": False},
            "spring": {"fmu": "ToySpring.fmu", "parameters": {"k": K, "c": C}},
        },
        "connections": [
            {"from": "m1.x", "to": "spring.x1"},
            {"from": "m1.v", "to": "spring.v1"},
            {"from": "m2.x", "to": "spring.x2"},
            {"from": "m2.v", "to": "spring.v2"},
            {"from": "spring.F1", "to": "m1.F"},
            {"from": "spring.F2", "to": "m2.F"},
        ],
        "algorithm": algorithm or {"name": "iterative"},
        "recording": {"signals": ["m1.x", "m2.x", "spring.F1"]},
    }


def two_mass_reference(t: np.ndarray) -> np.ndarray:
    """Exact solution (matrix exponential) of the monolithic two-mass system: columns x1, x2."""
    a = np.array(
        [[0, 1, 0, 0], [-(K0 + K) / M1, -C / M1, K / M1, C / M1], [0, 0, 0, 1], [K / M2, C / M2, -K / M2, -C / M2]]
    )
    x = np.array([X0, 0.0, 0.0, 0.0])
    dt = np.diff(t, prepend=t[0])
    if not np.allclose(dt[1:], dt[1:].mean() if len(dt) > 1 else 0.0, rtol=1e-9, atol=1e-15):
        return np.array([(expm(a * ti) @ x)[[0, 2]] for ti in t])
    phi = expm(a * (dt[1] if len(dt) > 1 else 0.0))
    x = expm(a * t[0]) @ x
    out = np.empty((len(t), 2))
    for i in range(len(t)):
        out[i] = x[[0, 2]]
        x = phi @ x
    return out


def write(directory: Path, name: str, data: dict) -> Path:
    path = directory / f"{name}.json"
    path.write_text(json.dumps(data, indent=1))
    return path
