"""The vehicle in rooms: ``modes`` (the mode machine and one object per flight mode),
``mission_runner`` (items to paths and progress), ``takeoff`` (launch detection and the
climb), ``failsafes`` (the table), ``mixer``, ``rc`` (sticks and the mode switch),
``arming`` (arming and home), ``persist`` (in-flight restart) and ``core`` (the wiring,
:class:`Vehicle`)."""

from autopilot.vehicle.core import VEHICLE_PARAMS, NonFiniteOutput, Vehicle, all_params
from autopilot.vehicle.modes import Mode, Severity

__all__ = ["Mode", "Severity", "Vehicle", "VEHICLE_PARAMS", "all_params", "NonFiniteOutput"]
