"""The null board: a :class:`~hal.contracts.Board` whose clock and samples the caller sets.

ArduPilot's ``AP_HAL_Empty`` fills the slots a target does not have; this one also lets a test
(or a bench) play the world: it sets the clock, puts samples into each sensor's mailbox and
reads back what the autopilot wrote to the servos. Nothing here touches a device, a socket
or the wall clock, so vehicle logic runs in process, deterministically.
"""

from __future__ import annotations

from hal.clock import SteppedClock
from hal.contracts import CORE_SENSORS, Board
from hal.mailbox import SensorMailboxes

__all__ = ["RecordingServos", "RecordingRelays", "NullBoard"]

SERVO_COUNT = 8  # the four flight channels and four outputs of their own
RELAY_COUNT = 4


class RecordingServos:
    """Keeps the last pulses written and counts the writes."""

    def __init__(self) -> None:
        self.pulses_us: tuple[float, ...] | None = None
        self.writes = 0

    def write(self, pulses_us: tuple[float, ...]) -> None:
        self.pulses_us = tuple(pulses_us)
        self.writes += 1


class RecordingRelays:
    """Keeps each relay's state and every change, (relay, on)."""

    def __init__(self, count: int = RELAY_COUNT) -> None:
        self.count = count
        self.states = [False] * count
        self.changes: list[tuple[int, bool]] = []

    def set(self, relay: int, on: bool) -> None:
        if self.states[relay] != on:
            self.changes.append((relay, on))
        self.states[relay] = on


class NullBoard(SensorMailboxes):
    """Mailboxes for every sensor, a manual clock and recording servos; ``board`` is the
    contract the autopilot takes."""

    def __init__(self, name: str = "null", with_truth: bool = False, with_battery: bool = False) -> None:
        super().__init__()
        self.clock = SteppedClock()
        self.servos = RecordingServos()
        self.relays = RecordingRelays()
        self.board = Board(
            name=name,
            clock=self.clock,
            imu=self.imu,
            gnss=self.gnss,
            baro=self.baro,
            airspeed=self.airspeed,
            servos=self.servos,
            rc=self.rc,
            servo_count=SERVO_COUNT,
            relays=self.relays,
            truth=self.truth if with_truth else None,
            battery=self.battery if with_battery else None,
            sensors_present=CORE_SENSORS | ({"battery"} if with_battery else set()),
        )
