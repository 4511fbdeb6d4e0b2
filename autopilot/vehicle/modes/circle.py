"""CIRCLE (1) and LOITER (12): a clockwise orbit of LOITER_RAD whose circle passes through
where the mode was entered, tangent to the course then (ArduPlane's CIRCLE circles without a
position; here both orbit, CIRCLE being the RC short failsafe's mode), at the altitude held."""

from __future__ import annotations

import math

from autopilot.guidance.paths import Circle
from autopilot.vehicle.modes.base import FlightMode, Mode


class CircleMode(FlightMode):
    number = Mode.CIRCLE
    needs_position = True
    allows_arming = False  # it would climb away from the ground at once
    autonomous = True

    def path(self) -> Circle:
        nav, radius = self.v.nav, self.v.params["LOITER_RAD"]
        course = nav.course_rad  # clockwise orbit: centre one radius to the right
        return Circle(nav.north_m - radius * math.sin(course), nav.east_m + radius * math.cos(course), radius, True)
