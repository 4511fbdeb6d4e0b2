"""The failsafe table: one row per failsafe, after ArduPlane's shape.

Theory of operation
-------------------
Each row names a condition on a :class:`FailsafeInputs` snapshot, how long it must hold (a
parameter, or at once), the action (a mode to request, only from the modes listed), the
STATUSTEXT on entry and on recovery, and what recovery does: ``STAY`` keeps the failsafe's
mode (ArduPlane after a long RC or GCS failsafe: the pilot or the GCS must change mode), and
``RESTORE`` gives back the mode the failsafe interrupted if the vehicle is still in the
failsafe's mode (ArduPlane's short failsafe). A row with ``needs_position`` takes its action
only once navigation is healthy; until then it stays entered and waits. Every action waits
the same way while the vehicle defers failsafes: on the ground (no failsafe commands a climb
there), during a takeoff (ArduPlane re-fires a pending long failsafe once it is done) and a
landing (ArduPlane does not failsafe out of one). The
:class:`FailsafeMonitor` turns snapshots into transitions; the vehicle announces them and
asks the mode machine for the modes (with the row's :class:`ModeReason`), so a failsafe
changes mode the same way as anything else.

The rows act on the live mode: :meth:`FailsafeMonitor.update` yields each transition as its
row is decided and reads the mode machine again for the next row, so when two rows enter in
one cycle the second sees the mode the first chose (GCS loss and the dead-reckoning timer
together end in RTL, in either order). A ``RESTORE`` gives the interrupted mode back only
while the row's own action still made the current mode (same mode, same reason): a row that
ends never undoes what another row, the battery failsafe, the fence or the pilot chose since.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from enum import Enum

from autopilot.params import ParamRegistry
from autopilot.vehicle.modes import STICK_MODES, Mode, ModeMachine, ModeReason

__all__ = ["FailsafeInputs", "FailsafeRow", "Recovery", "FAILSAFES", "FailsafeMonitor", "Transition"]


@dataclass(frozen=True, slots=True)
class FailsafeInputs:
    rc_lost: bool = False  # a receiver (or a GCS joystick) was seen and is now silent
    gcs_lost: bool = False  # no GCS heartbeat for FS_LONG_TMO, after one was seen (FS_GCS_ENABL)
    gps_lost: bool = False  # no usable fix for EKF_GPS_TMO_S: dead reckoning
    gps_glitch: bool = False  # fixes rejected by the innovation gate
    airspeed_failed: bool = False  # the pitot disagrees with GPS and wind: synthetic airspeed
    baro_failed: bool = False  # no baro sample through the estimator's gates lately: GPS altitude
    baro_glitch: bool = False  # baro samples refused lately
    stale: frozenset[str] = frozenset()  # sensors silent or frozen for FS_STALE_S
    internal_fault: bool = False  # a flight-critical task raised or produced a non-finite value


class Recovery(Enum):
    STAY = "stay in the failsafe mode"
    RESTORE = "restore the interrupted mode"


ALL_MODES = frozenset(Mode) - {Mode.INITIALISING}


@dataclass(frozen=True)
class FailsafeRow:
    name: str
    condition: Callable[[FailsafeInputs], bool]
    delay_param: str | None  # seconds the condition must hold; None: at once
    action: Mode | None  # mode requested on entry (None: announce only)
    acts_in: frozenset[Mode]  # the modes from which the action is taken
    message: str
    recovery: Recovery
    recovery_message: str
    needs_position: bool = False  # the action waits for a position estimate
    reason: ModeReason = ModeReason.FAILSAFE  # the mode change's reason on entry
    recovery_reason: ModeReason = ModeReason.UNKNOWN  # ... on a RESTORE


FAILSAFES: tuple[FailsafeRow, ...] = (
    FailsafeRow(
        "rc_short",
        lambda i: i.rc_lost,
        "FS_SHORT_TMO",
        Mode.CIRCLE,
        STICK_MODES,
        "RC short failsafe",
        Recovery.RESTORE,
        "RC short failsafe cleared",
        reason=ModeReason.RADIO_FAILSAFE,
        recovery_reason=ModeReason.RADIO_FAILSAFE_RECOVERY,
    ),
    FailsafeRow(
        "rc_long",
        lambda i: i.rc_lost,
        "FS_LONG_TMO",
        Mode.RTL,
        ALL_MODES - {Mode.AUTO, Mode.RTL},
        "RC long failsafe",
        Recovery.STAY,
        "RC long failsafe cleared",
        reason=ModeReason.RADIO_FAILSAFE,
    ),
    FailsafeRow(
        "gcs",
        lambda i: i.gcs_lost,
        None,
        Mode.RTL,
        ALL_MODES - {Mode.RTL, Mode.MANUAL},
        "GCS failsafe: RTL",
        Recovery.STAY,
        "GCS link regained",
        reason=ModeReason.GCS_FAILSAFE,
    ),
    FailsafeRow(
        "gps", lambda i: i.gps_lost, None, None, frozenset(), "GPS lost: dead reckoning", Recovery.STAY, "GPS regained"
    ),
    FailsafeRow(
        "gps_dead_reckoning",
        lambda i: i.gps_lost,
        "FS_GPS_DR_S",
        Mode.LOITER,
        frozenset({Mode.AUTO}),
        "GPS failsafe: LOITER",
        Recovery.RESTORE,
        "GPS failsafe cleared",
        reason=ModeReason.DEADRECKON_FAILSAFE,
    ),
    FailsafeRow(
        "gps_glitch",
        lambda i: i.gps_glitch,
        None,
        None,
        frozenset(),
        "GPS glitch: fix rejected",
        Recovery.STAY,
        "GPS glitch cleared",
    ),
    FailsafeRow(
        "airspeed",
        lambda i: i.airspeed_failed,
        None,
        None,
        frozenset(),
        "Airspeed failed: synthetic",
        Recovery.STAY,
        "Airspeed recovered",
    ),
    FailsafeRow(
        "baro_glitch",
        lambda i: i.baro_glitch,
        None,
        None,
        frozenset(),
        "Baro glitch: sample rejected",
        Recovery.STAY,
        "Baro glitch cleared",
    ),
    FailsafeRow(
        "baro",
        lambda i: i.baro_failed,
        None,
        None,
        frozenset(),
        "Baro failed: GPS altitude",
        Recovery.STAY,
        "Baro recovered",
    ),
    # A stale IMU is not integrated and the surfaces go to trim until it is fresh (vehicle.control).
    FailsafeRow(
        "stale_imu",
        lambda i: "imu" in i.stale,
        None,
        None,
        frozenset(),
        "Stale sensor: imu",
        Recovery.STAY,
        "Sensor fresh: imu",
    ),
    FailsafeRow(
        "stale_baro",
        lambda i: "baro" in i.stale,
        None,
        None,
        frozenset(),
        "Stale sensor: baro",
        Recovery.STAY,
        "Sensor fresh: baro",
    ),
    FailsafeRow(
        "stale_airspeed",
        lambda i: "airspeed" in i.stale,
        None,
        None,
        frozenset(),
        "Stale sensor: airspeed",
        Recovery.STAY,
        "Sensor fresh: airspeed",
    ),
    FailsafeRow(
        "internal_fault",
        lambda i: i.internal_fault,
        None,
        Mode.RTL,
        ALL_MODES - {Mode.RTL, Mode.MANUAL},
        "Internal fault: wings level, RTL",
        Recovery.STAY,
        "Internal fault cleared",
        needs_position=True,
    ),
)


@dataclass(frozen=True, slots=True)
class Transition:
    row: FailsafeRow
    entered: bool  # False: recovered
    act: bool = False  # take the row's action now
    restore: Mode | None = None  # on recovery: the mode to give back


class FailsafeMonitor:
    def __init__(self, rows: tuple[FailsafeRow, ...] = FAILSAFES) -> None:
        self.rows = rows
        self.active: set[str] = set()
        self._since_us: dict[str, int] = {}
        self._pending_action: set[str] = set()
        self._interrupted: dict[str, Mode] = {}

    def update(
        self,
        inputs: FailsafeInputs,
        now_us: int,
        params: ParamRegistry,
        modes: ModeMachine,
        position_ok: bool,
        defer: bool = False,
    ) -> Iterator[Transition]:
        """The transitions of this cycle, row by row. Apply each before taking the next: the
        next row reads the mode it left. With ``defer`` (on the ground, or a takeoff or a
        landing under way) an action waits, entered, until it may be taken."""
        for row in self.rows:
            name = row.name
            if row.condition(inputs):
                since = self._since_us.setdefault(name, now_us)
                if name not in self.active:
                    held_s = (now_us - since) * 1e-6
                    if row.delay_param is not None and held_s <= params[row.delay_param]:
                        continue
                    self.active.add(name)
                    if row.action is not None and modes.mode in row.acts_in:
                        self._pending_action.add(name)
                    yield Transition(row, True)
                if name in self._pending_action and (position_ok or not row.needs_position) and not defer:
                    self._pending_action.discard(name)
                    if modes.mode in row.acts_in:
                        self._interrupted[name] = modes.mode
                        yield Transition(row, True, act=True)
                continue
            self._since_us.pop(name, None)
            if name in self.active:
                self.active.discard(name)
                self._pending_action.discard(name)
                interrupted = self._interrupted.pop(name, None)
                restore = None
                still_ours = modes.mode == row.action and modes.reason == row.reason
                if row.recovery is Recovery.RESTORE and interrupted is not None and still_ours:
                    restore = interrupted
                yield Transition(row, False, restore=restore)

    def is_active(self, name: str) -> bool:
        return name in self.active
