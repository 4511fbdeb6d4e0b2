"""What every flight mode is: its number, what it allows, and its enter/exit/update hooks.

A mode object (ArduPlane's ``Mode`` class, one ``mode_*.cpp`` each) is built once per
vehicle and kept by the mode machine. It says what it needs and allows — a position
estimate, arming in it, whether the pilot's sticks fly it (the RC short failsafe's modes and
the fence's pilot recovery), and how the control task closes its loops (``control``:
``manual`` sticks to surfaces, ``attitude`` bank/pitch/throttle demands, ``tecs`` a height
and airspeed demand) — and what it flies: ``path`` is the path a path-following mode hands
the guidance law (built inside the navigate task when the follower is reset), ``update``
sets the demands each navigate cycle, ``progress`` accounts for the flight along the path.
``enter`` and ``exit`` run when the mode machine changes to and from it.
"""

from __future__ import annotations

from enum import IntEnum
from typing import TYPE_CHECKING

from autopilot.guidance.common import GuidanceOutput
from autopilot.guidance.paths import Path

if TYPE_CHECKING:
    from autopilot.vehicle.core import Vehicle
    from autopilot.vehicle.landing import Landing

__all__ = ["Mode", "ModeReason", "Severity", "FlightMode"]


class Mode(IntEnum):
    """ArduPlane's custom_mode numbers."""

    MANUAL = 0
    CIRCLE = 1
    STABILIZE = 2
    FBWA = 5
    FBWB = 6
    CRUISE = 7
    AUTO = 10
    RTL = 11
    LOITER = 12
    TAKEOFF = 13
    GUIDED = 15
    INITIALISING = 16


class ModeReason(IntEnum):
    """Why the mode changed: ArduPilot's ``ModeReason`` names and numbers (those used here)."""

    UNKNOWN = 0
    RC_COMMAND = 1
    GCS_COMMAND = 2
    RADIO_FAILSAFE = 3
    BATTERY_FAILSAFE = 4
    GCS_FAILSAFE = 5
    MISSION_END = 8
    FENCE_BREACHED = 10
    FAILSAFE = 25  # a general failsafe (here: a contained internal fault)
    STARTUP = 31
    MISSION_CMD = 41
    FENCE_RETURN_PREVIOUS_MODE = 43
    RADIO_FAILSAFE_RECOVERY = 48
    DEADRECKON_FAILSAFE = 50


class Severity(IntEnum):
    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6


class FlightMode:
    """A mode of the vehicle ``v``; subclasses set the class attributes and override the hooks."""

    number: Mode = Mode.INITIALISING
    needs_position = False  # refused until there is a position estimate (home)
    stick = False  # the pilot's sticks fly it
    kind = "tecs"  # how the control task flies it: "manual", "attitude" or "tecs" (see the module)
    allows_arming = True
    autonomous = False  # flies on its own (HEARTBEAT's GUIDED flag)

    def __init__(self, vehicle: Vehicle) -> None:
        self.v = vehicle

    @property
    def name(self) -> str:
        return self.number.name

    @property
    def control(self) -> str:
        """The control kind now (a takeoff waiting for its launch flies attitude)."""
        return self.kind

    def enter(self, old: Mode) -> None:
        """Entered from ``old`` (announced and the path dropped by the vehicle)."""

    def exit(self, new: Mode) -> None:
        """Left for ``new``."""

    def path(self) -> Path | None:
        """The path to follow (None: no path now; ``update`` decides what flies)."""
        return None

    def update(self, now_us: int, dt: float) -> None:
        """Set the vehicle's demands for this navigate cycle: by default follow ``path``."""
        self.v.fly_path(now_us, dt)

    def progress(self, out: GuidanceOutput, now_us: int) -> None:
        """Account for a guidance step along the path (a mission's items, a path's end)."""

    def current_landing(self) -> Landing | None:
        """The landing this mode flies now (None: none)."""
        return None

    @property
    def taking_off(self) -> bool:
        return False

    @property
    def defers_failsafes(self) -> bool:
        """A takeoff or a landing under way: failsafe actions wait (ArduPlane's)."""
        return self.taking_off or self.current_landing() is not None

    def shown_target(self) -> tuple[float, float] | None:
        """The point a ground station shows as the waypoint (None: the orbit's centre or the
        path's reference point)."""
        return None

    def frame_moved(self, dn: float, de: float) -> None:
        """Home moved: a point this mode keeps in the old frame is at (n + dn, e + de) now."""

    def home_moved(self, dn: float, de: float, dd: float) -> None:
        """Home moved while this mode flies: by default the path in flight and its altitude
        stay where they are (the path is offset, the demand lowered by the frame's rise)."""
        v = self.v
        v.path_offset_ne = (v.path_offset_ne[0] + dn, v.path_offset_ne[1] + de)
        v.demands.alt_rel_m -= dd
