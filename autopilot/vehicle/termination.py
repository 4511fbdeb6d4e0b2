"""Flight termination (MAV_CMD_DO_FLIGHTTERMINATION), as ArduPlane's advanced failsafe ends
a flight: the throttle cut and the surfaces at their termination setting (aileron,
elevator and rudder at SERVOn_MAX, the throttle at its idle end), held until the command
clears it. Only armed, and only where AFS_ENABLE allows it: a ground station's button
must not drop an aircraft nobody meant to be droppable.
"""

from __future__ import annotations

from autopilot.params import ParamSpec
from autopilot.vehicle.mixer import ServoChannel

__all__ = ["PARAMS", "termination_pulses"]

PARAMS = (
    ParamSpec("AFS_ENABLE", 0, 0, 1, "", "flight termination allowed (MAV_CMD_DO_FLIGHTTERMINATION)", integer=True),
)


def termination_pulses(channels: tuple[ServoChannel, ...]) -> tuple[float, ...]:
    """Aileron, elevator, throttle, rudder pulses of a terminated flight."""
    ail, elev, thr, rud = channels
    idle = thr.max_us if thr.reversed else thr.min_us
    return (ail.max_us, elev.max_us, idle, rud.max_us)
