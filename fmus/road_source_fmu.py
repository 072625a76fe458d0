"""RoadSource FMU: road height, rate and preview at the communication points (thesis Ch. 8).

Road types (``road_type``): ``flat``; ``step_bump`` (Eq. 8.1, half-cosine rise of ``height``
over ``rise_time`` from ``start``); ``round_bump`` (step minus a step delayed ``fall_delay``,
Section 8.2); ``iso8608`` (seeded random road of class ``road_class`` driven at ``speed``,
docs/models.md §6).  A ``rise_time`` / ``fall_delay`` of 0 means "from the speed" (rise length
0.5 m and fall length 0.5096 m over ``speed``, :mod:`mr_cosim.components.road.profiles`); ``profile``: a measured
distance-height profile file (``profile_file``, CSV/Parquet, columns ``profile_distance_column`` /
``profile_height_column`` [m], heights times ``profile_height_scale``; :mod:`mr_cosim.fmus.road_profile_file`)
driven at ``speed`` from ``start_distance``, linear between samples
(:class:`mr_cosim.components.road.profiles.MeasuredProfile`).  The rear axle and the preview sample the same profile;
before the profile's first sample its first height is held, and a run whose front axle and preview
would pass its end stops at initialisation with the length it needs.

Outputs at time t: ``Z_r`` and ``Zdot_r`` under the axle, ``Z_r_rear`` / ``Zdot_r_rear`` under
the rear axle (the same track delayed by ``wheelbase / speed``, Section 8.2) and the preview
``preview[k] = Z_r(t + k * preview_spacing)``, k = 1 ... N (:mod:`mr_cosim.components.road.preview`,
``first_index = 1``: strictly ahead of ``Z_r``).  With ``rear_axle = true`` the primary outputs
and the preview refer to the rear axle (a rear-corner quarter car).  There is no internal
state: outputs are exact functions of time, so any communication step size is exact.

Outputs are evaluated on demand: ``Z_r``, ``Zdot_r``, ``Z_r_rear``, ``Zdot_r_rear`` and the
preview block are each computed at ``fmi2DoStep`` only once the master has read them (a master
that reads only ``Z_r`` pays one road evaluation per step, not 4 + 30); an output not read
since the step is computed, for the FMU's present time, when it is read.  The values are the
same as eager evaluation; finiteness is checked where they are computed (``fmi2DoStep`` for
outputs already read, else the ``fmi2GetReal`` that first reads them, which then records an
error naming the output).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from mr_cosim.components.road.preview import preview_offsets
from mr_cosim.components.road.profiles import (
    RISE_LENGTH_M,
    ROUND_BUMP_FALL_LENGTH_M,
    THESIS_BUMP_HEIGHT_M,
    THESIS_BUMP_START_S,
    ProfileAtSpeed,
    road_from_dict,
)
from mr_cosim.fmus.road_profile_file import ProfileFileError, read_road_profile
from mr_cosim.fmus.slave_base import ParameterError, SubsystemSlave
from mr_cosim.fmus.variables import array_names, output, parameter

ROAD_TYPES = ("flat", "step_bump", "round_bump", "iso8608", "profile")
ROAD_CLASSES = tuple("ABCDEFGH")
#: Number of preview outputs preview[1] ... preview[N].
N_PREVIEW = 30
THIRTY_MPH_MPS = 13.4112
#: Outputs evaluated one by one (the preview block is evaluated as one vectorised group).
SCALAR_OUTPUTS = ("Z_r", "Zdot_r", "Z_r_rear", "Zdot_r_rear")
_PREVIEW = "preview"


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
        parameter("start_distance", 0.0, "m", "ISO 8608 / profile: distance along the profile at t = 0"),
        parameter(
            "profile_file",
            "",
            "1",
            "profile: distance-height file (CSV/Parquet), absolute, in the "
            "working directory or shipped (e.g. road_profile_iso8608_C.csv)",
            type="String",
        ),
        parameter("profile_distance_column", "distance_m", "1", "profile: distance column [m]", type="String"),
        parameter("profile_height_column", "height_m", "1", "profile: height column", type="String"),
        parameter("profile_height_scale", 1.0, "1", "profile: factor from the height column to m (1e-3 for mm)"),
        parameter("wheelbase", 2.7, "m", "front-to-rear axle distance for the rear-axle delay"),
        parameter("rear_axle", False, "1", "primary outputs and preview refer to the rear axle", type="Boolean"),
        parameter("preview_spacing", 0.01, "s", "time between preview points"),
        output("Z_r", "m", "road height under the axle, positive up"),
        output("Zdot_r", "m/s", "road height rate under the axle"),
        output("Z_r_rear", "m", "road height under the rear axle (delayed by wheelbase / speed)"),
        output("Zdot_r_rear", "m/s", "road height rate under the rear axle"),
        *(
            output(name, "m", f"previewed road height {k} preview_spacing ahead of Z_r")
            for k, name in enumerate(array_names("preview", N_PREVIEW), start=1)
        ),
    )

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._stale: set[str] = set()  # output groups not evaluated at the present time

    def _road_spec(self) -> dict[str, Any]:
        kind = self.choice("road_type", ROAD_TYPES)
        speed = self.positive("speed")
        road_class = str(self.values["road_class"]).upper()
        if road_class not in ROAD_CLASSES:  # checked for every road type: a bad value is a bad value
            raise ParameterError("road_class", f"one of {list(ROAD_CLASSES)}", self.values["road_class"])
        seed = int(self.values["seed"])
        if seed < 0:
            raise ParameterError("seed", "an integer >= 0", seed)
        if kind in ("flat", "profile"):
            return {"type": kind}
        if kind == "iso8608":
            return {
                "type": "iso8608",
                "road_class": road_class,
                "seed": seed,
                "speed_mps": speed,
                "start_distance_m": self.finite("start_distance"),
            }
        spec: dict[str, Any] = {"type": kind, "height_m": self.finite("height"), "start_s": self.finite("start")}
        rise = self.positive("rise_time", allow_zero=True)
        fall = self.positive("fall_delay", allow_zero=True) if kind == "round_bump" else 0.0
        spec["rise_time_s"] = rise if rise > 0.0 else RISE_LENGTH_M / speed
        if kind == "round_bump":
            spec["fall_delay_s"] = fall if fall > 0.0 else ROUND_BUMP_FALL_LENGTH_M / speed
            if spec["fall_delay_s"] < spec["rise_time_s"]:
                raise ParameterError(
                    "fall_delay", f"a delay >= the rise time {spec['rise_time_s']} s", spec["fall_delay_s"]
                )
        return spec

    def setup_experiment(self, start_time: float, stop_time: float | None, tolerance: float | None) -> None:
        self._stop_time = stop_time
        super().setup_experiment(start_time, stop_time, tolerance)

    def _measured_road(self) -> ProfileAtSpeed:
        speed = self.positive("speed")
        try:
            profile = read_road_profile(
                self.data_file("profile_file"),
                str(self.values["profile_distance_column"]),
                str(self.values["profile_height_column"]),
                self.finite("profile_height_scale"),
            )
        except ProfileFileError as err:
            raise ParameterError(
                "profile_file", f"a usable road profile file ({err})", self.values["profile_file"]
            ) from None
        road = ProfileAtSpeed(profile, speed, self.finite("start_distance"))
        stop = getattr(self, "_stop_time", None)
        if stop is not None and math.isfinite(stop):
            need = road.start_distance_m + speed * (stop + N_PREVIEW * self.positive("preview_spacing"))
            if need > profile.end_m:
                raise ParameterError(
                    "profile_file",
                    f"a profile reaching {need:.6g} m (start_distance + speed x "
                    f"(stop time {stop:g} s + preview {N_PREVIEW} x preview_spacing)); it ends at "
                    f"{profile.end_m:.6g} m",
                    self.values["profile_file"],
                )
        return road

    def initialise(self) -> None:
        spec = self._road_spec()
        self.road = self._measured_road() if spec["type"] == "profile" else road_from_dict(spec)
        self.rear_delay_s = self.positive("wheelbase") / self.positive("speed")
        self.spacing_s = self.positive("preview_spacing")
        self.lag_s = self.rear_delay_s if bool(self.values["rear_axle"]) else 0.0
        self._preview_names = array_names("preview", N_PREVIEW)
        # preview_times' offsets, checked and built once (t + offsets gives its same floats per step)
        self._preview_offsets = preview_offsets(N_PREVIEW, self.spacing_s, first_index=1)
        #: output group -> its output names; value reference -> group (built once)
        self._group_names: dict[str, tuple[str, ...]] = {n: (n,) for n in SCALAR_OUTPUTS}
        self._group_names[_PREVIEW] = tuple(self._preview_names)
        group_of = {n: g for g, names in self._group_names.items() for n in names}
        self._group_of_vr = {vr: group_of[sv.name] for vr, sv in self.vars.items() if sv.name in group_of}
        self._subscribed: list[str] = []  # groups read by the master: evaluated at every step
        self._checked: list[str] = []  # their output names (finiteness-checked at every step)
        self._t_out = self._time
        for group in self._group_names:  # everything at t0 (exitInitializationMode checks all)
            self._evaluate(group)
        self._stale = set()

    def _evaluate(self, group: str) -> None:
        """Write the outputs of ``group`` for the present time ``self._t_out``."""
        values = self.values
        t_axle = self._t_out - self.lag_s
        if group == "Z_r":
            values["Z_r"] = float(self.road.height(t_axle))
        elif group == "Zdot_r":
            values["Zdot_r"] = float(self.road.rate(t_axle))
        elif group == "Z_r_rear":
            values["Z_r_rear"] = float(self.road.height(self._t_out - self.rear_delay_s))
        elif group == "Zdot_r_rear":
            values["Zdot_r_rear"] = float(self.road.rate(self._t_out - self.rear_delay_s))
        else:
            ahead = np.asarray(self.road.height(t_axle + self._preview_offsets), dtype=float)  # preview_heights
            values.update(zip(self._preview_names, ahead.tolist()))

    def step(self, t: float, dt: float) -> None:
        self._t_out = t + dt
        for group in self._subscribed:
            self._evaluate(group)
        self._stale = set(self._group_names).difference(self._subscribed)

    def _check_outputs(self, where: str) -> bool:
        if self._phase == "stepping" and where == "doStep":
            return self._all_finite(self._checked, "output", where)  # the ones evaluated
        return super()._check_outputs(where)

    def get_real(self, vrs: list[int]) -> list[float]:
        if self._stale and self._error is None:
            group_of = self._group_of_vr
            wanted = self._stale.intersection([group_of.get(vr) for vr in vrs])
            if wanted:
                self._evaluate_on_demand(wanted)
        return super().get_real(vrs)

    def _evaluate_on_demand(self, groups: set[str]) -> None:
        """Evaluate groups read for the first time since the last step and subscribe them."""
        for group in sorted(groups):
            try:
                self._evaluate(group)
            except Exception as exc:  # noqa: BLE001 - must never reach pythonfmu's C++ layer
                self._fail(f"getReal: evaluating {group} at t={self._t_out!r} s failed: {type(exc).__name__}: {exc}")
                return
            self._stale.discard(group)
            if group not in self._subscribed:
                self._subscribed.append(group)
                self._checked.extend(self._group_names[group])
            if not self._all_finite(list(self._group_names[group]), "output", "getReal"):
                return

    def get_internal_state(self) -> Any:
        return {}  # outputs are functions of the communication time, which the base saves

    def set_internal_state(self, state: Any) -> None:
        # the restored values may predate a subscription: re-evaluate every group on demand
        self._t_out = self._time
        self._stale = set(self._group_names)
