"""The camera trigger, as ArduPilot's AP_Camera drives a servo or relay shutter.

A photo is a pulse on the board's outputs: CAM_TRIGG_TYPE 0 holds servo output CAM_SERVO_CH
at CAM_SERVO_ON for CAM_DURATION, then CAM_SERVO_OFF; type 1 holds relay 0 at CAM_RELAY_ON
for CAM_DURATION, then the other level. Photos closer than CAM_MIN_INTERVAL to the last
are not taken (counted as missed). What asks for photos: DO_SET_CAM_TRIGG_DIST (a photo
every p1 metres flown, measured on the navigation estimate; p3 1 one at once; 0 stops),
DO_DIGICAM_CONTROL (p5 shoot: one now), IMAGE_START_CAPTURE (one every p2 seconds, p3 of
them or until IMAGE_STOP_CAPTURE). Each photo becomes a :class:`Feedback` (the estimate's
position, altitudes, attitude and the image index): the link sends CAMERA_FEEDBACK for each
from ``outbox``, and ``events`` keeps the latest for a logger to read.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

from autopilot.params import ParamRegistry, ParamSpec

if TYPE_CHECKING:
    from autopilot.estimation.state import NavState
    from autopilot.vehicle.outputs import AuxOutputs

__all__ = ["PARAMS", "Camera", "Feedback"]

PARAMS = (
    ParamSpec("CAM_TRIGG_TYPE", 0, 0, 1, "", "camera shutter: 0 a servo output, 1 relay 0", integer=True),
    ParamSpec("CAM_DURATION", 1.0, 0.0, 5.0, "s", "how long the shutter output is held on"),
    ParamSpec("CAM_SERVO_ON", 1300, 500, 2500, "us", "the shutter servo's pulse while it shoots", integer=True),
    ParamSpec("CAM_SERVO_OFF", 1100, 500, 2500, "us", "the shutter servo's pulse at rest", integer=True),
    ParamSpec("CAM_SERVO_CH", 5, 5, 16, "", "the servo output the shutter is on (CAM_TRIGG_TYPE 0)", integer=True),
    ParamSpec("CAM_RELAY_ON", 1, 0, 1, "", "the relay level that shoots (CAM_TRIGG_TYPE 1)", integer=True),
    ParamSpec("CAM_MIN_INTERVAL", 0.0, 0.0, 10.0, "s", "no photo sooner than this after the last"),
)
EVENTS_KEPT = 4096


@dataclass(frozen=True, slots=True)
class Feedback:
    t_us: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    alt_rel_m: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    image_index: int  # from 1


class Camera:
    def __init__(self, params: ParamRegistry, outputs: AuxOutputs) -> None:
        self.params = params
        self.outputs = outputs
        self.image_count = 0
        self.missed = 0
        self.trigger_distance_m = 0.0
        self._last_at_ne: tuple[float, float] | None = None  # where distance triggering counts from
        self._last_us: int | None = None
        self._shutter_until_us: int | None = None
        self._interval: tuple[float, int, int] | None = None  # (seconds, photos left or -1, next time)
        self.outbox: deque[Feedback] = deque(maxlen=64)  # the link drains it (CAMERA_FEEDBACK)
        self.events: deque[Feedback] = deque(maxlen=EVENTS_KEPT)  # the latest photos, for a logger

    def problem(self) -> str | None:
        """Why a photo cannot be taken on this board (None: it can)."""
        p = self.params
        if int(p["CAM_TRIGG_TYPE"]) == 0:
            return self.outputs.servo_problem(int(p["CAM_SERVO_CH"]), p["CAM_SERVO_ON"])
        return self.outputs.relay_problem(0)

    def set_trigger_distance(self, distance_m: float, now: bool, nav: NavState, now_us: int) -> str | None:
        why = self.problem()
        if why is not None:
            return why
        self.trigger_distance_m = distance_m
        self._last_at_ne = (nav.north_m, nav.east_m)
        if now:
            self.shoot(nav, now_us)
        return None

    def start_capture(self, interval_s: float, count: int, nav: NavState, now_us: int) -> str | None:
        """IMAGE_START_CAPTURE: ``count`` photos (0: until stopped) ``interval_s`` apart; an
        interval of 0 takes the one photo."""
        why = self.problem()
        if why is not None:
            return why
        self.shoot(nav, now_us)
        if interval_s > 0 and count != 1:
            self._interval = (interval_s, count - 1 if count > 0 else -1, now_us + int(interval_s * 1e6))
        return None

    def stop_capture(self) -> None:
        self._interval = None
        self.trigger_distance_m = 0.0

    def shoot(self, nav: NavState, now_us: int) -> bool:
        """One photo now; False (counted) when CAM_MIN_INTERVAL has not passed or the shutter is still open."""
        p = self.params
        if self.problem() is not None:
            return False
        if (self._last_us is not None and (now_us - self._last_us) * 1e-6 < p["CAM_MIN_INTERVAL"]) or (
            self._shutter_until_us is not None
        ):
            self.missed += 1
            return False
        self._last_us = now_us
        self._shutter(True)
        self._shutter_until_us = now_us + max(int(p["CAM_DURATION"] * 1e6), 1)
        self.image_count += 1
        fb = Feedback(
            now_us,
            nav.lat_deg,
            nav.lon_deg,
            nav.alt_msl_m,
            nav.alt_rel_m,
            nav.roll_rad,
            nav.pitch_rad,
            nav.yaw_rad,
            self.image_count,
        )
        self.outbox.append(fb)
        self.events.append(fb)
        return True

    def _shutter(self, on: bool) -> None:
        p = self.params
        if int(p["CAM_TRIGG_TYPE"]) == 0:
            self.outputs.set_servo(int(p["CAM_SERVO_CH"]), p["CAM_SERVO_ON"] if on else p["CAM_SERVO_OFF"])
        else:
            level = bool(p["CAM_RELAY_ON"])
            self.outputs.set_relay(0, int(level if on else not level))

    def update(self, nav: NavState, now_us: int) -> None:
        """Each navigate cycle: close the shutter, and shoot by distance or interval."""
        if self._shutter_until_us is not None and now_us >= self._shutter_until_us:
            self._shutter(False)
            self._shutter_until_us = None
        if self.trigger_distance_m > 0 and self._last_at_ne is not None:
            flown = math.dist((nav.north_m, nav.east_m), self._last_at_ne)
            if flown >= self.trigger_distance_m and self.shoot(nav, now_us):
                self._last_at_ne = (nav.north_m, nav.east_m)
        if self._interval is not None:
            interval_s, left, next_us = self._interval
            if now_us >= next_us:
                self.shoot(nav, now_us)
                left = left - 1 if left > 0 else left
                self._interval = None if left == 0 else (interval_s, left, next_us + int(interval_s * 1e6))
