"""RoadSource FMU: road height, rate and preview at the communication points (thesis Ch. 8).

Road types (``road_type``): ``flat``; ``step_bump`` (Eq. 8.1, half-cosine rise of ``height``
over ``rise_time`` from ``start``); ``round_bump`` (step minus a step delayed ``fall_delay``,
Section 8.2); ``iso8608`` (seeded random road of class ``road_class`` driven at ``speed``,
SPEC Section 5).  A ``rise_time`` / ``fall_delay`` of 0 means "from the speed" (rise length
0.5 m and fall length 0.5096 m over ``speed``, :mod:`components.road`).

Outputs at time t: ``Z_r`` and ``Zdot_r`` under the axle, ``Z_r_rear`` / ``Zdot_r_rear`` under
the rear axle (the same track delayed by ``wheelbase / speed``, Section 8.2) and the preview
``preview[k] = Z_r(t + k * preview_spacing)``, k = 1 ... N (:mod:`components.preview`,
``first_index = 1``: strictly ahead of ``Z_r``).  With ``rear_axle = true`` the primary outputs
and the preview refer to the rear axle (a rear-corner quarter car).  There is no internal
state: outputs are exact functions of time, so any communication step size is exact.
"""
from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from components.preview import preview_heights
from components.road import (
    RISE_LENGTH_M,
    ROUND_BUMP_FALL_LENGTH_M,
    THESIS_BUMP_HEIGHT_M,
    THESIS_BUMP_START_S,
    road_from_dict,
)
from fmus.slave_base import ParameterError, SubsystemSlave
from fmus.variables import array_names, output, parameter

ROAD_TYPES = ("flat", "step_bump", "round_bump", "iso8608")
ROAD_CLASSES = tuple("ABCDEFGH")
#: Number of preview outputs preview[1] ... preview[N].
N_PREVIEW = 30
THIRTY_MPH_MPS = 13.4112


class RoadSource(SubsystemSlave):
    """Road profile source with rear-axle delay and an N-point preview."""

    DESCRIPTION = "Road source: step/round bump (Eq. 8.1) or ISO 8608 road, rear-axle delay, preview"
    N_PREVIEW: ClassVar[int] = N_PREVIEW
    VARIABLES = (
        parameter("road_type", "step_bump", "1", f"road profile, one of {', '.join(ROAD_TYPES)}", type="String"),
        parameter("height", THESIS_BUMP_HEIGHT_M, "m", "bump height A (Eq. 8.1)"),
        parameter("start", THESIS_BUMP_START_S, "s", "bump onset t_b (Eq. 8.1)"),
        parameter("rise_time", 0.0, "s", "bump rise time t_e; 0 = rise length 0.5 m / speed"),
        parameter("fall_delay", 0.0, "s", "round-bump fall delay; 0 = 0.5096 m / speed"),
        parameter("speed", THIRTY_MPH_MPS, "m/s", "vehicle speed (bump timing, ISO road, rear delay)"),
        parameter("road_class", "C", "1", "ISO 8608 road class A ... H", type="String"),
        parameter("seed", 0, "1", "ISO 8608 random-phase seed (>= 0)", type="Integer"),
        parameter("start_distance", 0.0, "m", "ISO 8608: distance along the profile at t = 0"),
        parameter("wheelbase", 2.7, "m", "front-to-rear axle distance for the rear-axle delay"),
        parameter("rear_axle", False, "1", "primary outputs and preview refer to the rear axle",
                  type="Boolean"),
        parameter("preview_spacing", 0.01, "s", "time between preview points"),
        output("Z_r", "m", "road height under the axle, positive up"),
        output("Zdot_r", "m/s", "road height rate under the axle"),
        output("Z_r_rear", "m", "road height under the rear axle (delayed by wheelbase / speed)"),
        output("Zdot_r_rear", "m/s", "road height rate under the rear axle"),
        *(output(name, "m", f"previewed road height {k} preview_spacing ahead of Z_r")
          for k, name in enumerate(array_names("preview", N_PREVIEW), start=1)),
    )

    def _road_spec(self) -> dict[str, Any]:
        kind = self.choice("road_type", ROAD_TYPES)
        speed = self.positive("speed")
        road_class = str(self.values["road_class"]).upper()
        if road_class not in ROAD_CLASSES:  # checked for every road type: a bad value is a bad value
            raise ParameterError("road_class", f"one of {list(ROAD_CLASSES)}", self.values["road_class"])
        seed = int(self.values["seed"])
        if seed < 0:
            raise ParameterError("seed", "an integer >= 0", seed)
        if kind == "flat":
            return {"type": "flat"}
        if kind == "iso8608":
            return {"type": "iso8608", "road_class": road_class, "seed": seed, "speed_mps": speed,
                    "start_distance_m": self.finite("start_distance")}
        spec: dict[str, Any] = {"type": kind, "height_m": self.finite("height"), "start_s": self.finite("start")}
        rise = self.positive("rise_time", allow_zero=True)
        fall = self.positive("fall_delay", allow_zero=True) if kind == "round_bump" else 0.0
        spec["rise_time_s"] = rise if rise > 0.0 else RISE_LENGTH_M / speed
        if kind == "round_bump":
            spec["fall_delay_s"] = fall if fall > 0.0 else ROUND_BUMP_FALL_LENGTH_M / speed
            if spec["fall_delay_s"] < spec["rise_time_s"]:
                raise ParameterError("fall_delay", f"a delay >= the rise time {spec['rise_time_s']} s",
                                     spec["fall_delay_s"])
        return spec

    def initialise(self) -> None:
        self.road = road_from_dict(self._road_spec())
        self.rear_delay_s = self.positive("wheelbase") / self.positive("speed")
        self.spacing_s = self.positive("preview_spacing")
        self.lag_s = self.rear_delay_s if bool(self.values["rear_axle"]) else 0.0
        self._preview_names = array_names("preview", N_PREVIEW)
        self._write_outputs(self._time)

    def _write_outputs(self, t: float) -> None:
        t_axle = t - self.lag_s
        t_rear = t - self.rear_delay_s
        self.values["Z_r"] = float(self.road.height(t_axle))
        self.values["Zdot_r"] = float(self.road.rate(t_axle))
        self.values["Z_r_rear"] = float(self.road.height(t_rear))
        self.values["Zdot_r_rear"] = float(self.road.rate(t_rear))
        ahead = preview_heights(self.road, t_axle, N_PREVIEW, self.spacing_s, first_index=1)
        for name, value in zip(self._preview_names, np.asarray(ahead, dtype=float)):
            self.values[name] = float(value)

    def step(self, t: float, dt: float) -> None:
        self._write_outputs(t + dt)

    def get_internal_state(self) -> Any:
        return {}  # outputs are functions of the communication time, which the base saves

    def set_internal_state(self, state: Any) -> None:
        return None
