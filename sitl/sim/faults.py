"""Fault kinds and their injectors: what a scenario's ``[[faults]]`` entry does to the flight.

Theory of operation
-------------------
``FaultKind`` names every kind; ``INJECTORS`` maps each to its injector class, whose
``OPTIONS`` are the entry's own keys (type, range, default; the scenario parser checks them)
and whose hooks change what the simulation is about to use, at the point where the real
fault would act:

* ``sensors(imu, gps, t_s, active)`` — the sensor readings, before they are encoded;
* ``packet(packet, active)`` — the MNAV bus bytes of one frame (the bus faults);
* ``rc_lost(active)`` — whether the receiver has lost the transmitter;
* ``throttle(throttle, active)`` — the throttle the motor gets;
* ``SILENCES_GCS`` — a ground station of the runner's (``sitl.runners.gcs_fault``) falls silent
  in the window instead: the link to the daemon is outside the simulator.

Every hook is called every frame with ``active`` (the fault's window holds now), so an
injector that keeps state (a frozen sample, delayed packets) can set it up and release it at
the window's edges. A hook the kind does not override passes its value through. ``minave
sitl``, the fault bench and campaigns all fly through ``sitl.runners.orchestrate.run_sitl``,
which builds the ``Simulation`` that runs these hooks and starts the silent GCS, so a kind
acts the same in all three. The daemon has no fault code: it sees only what a real board
would.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, ClassVar, NamedTuple

from hal.codecs.mnav import GPS_LEN as GPS_PACKET_LEN
from sitl.sim.sensors import GpsReading, ImuReading

__all__ = ["FaultKind", "Fault", "Option", "Injector", "INJECTORS", "make_injectors"]

DEG_LAT_M = 111_320.0  # metres per degree of latitude: a glitch's northward jump
PITOT_LEAK_TAU_S = 1.0  # a blocked pitot's pressure leaks away with this time constant
BUS_REORDER_CHANCE = 0.3  # per delayed frame: the first two queued frames swap
BUS_FLUSH_PACKETS = 4  # after a delay window: at most this many GPS-sized packets' bytes arrive at once


class FaultKind(StrEnum):
    """Every kind; the hooks of a frame run in this order (the sensor faults, then the bus's)."""

    SENSOR_FREEZE = "sensor_freeze"
    PITOT_BLOCKAGE = "pitot_blockage"
    GPS_LOSS = "gps_loss"
    GPS_GLITCH = "gps_glitch"
    IMU_LOSS = "imu_loss"
    BUS_CORRUPTION = "bus_corruption"
    BUS_DELAY = "bus_delay"
    GCS_LINK_LOSS = "gcs_link_loss"
    RC_LOSS = "rc_loss"
    MOTOR_FAILURE = "motor_failure"


class Option(NamedTuple):
    """One of a fault kind's own keys: its type, range and default."""

    type: type
    lo: float
    hi: float
    default: Any


@dataclass(frozen=True)
class Fault:
    kind: FaultKind
    start_s: float
    duration_s: float
    options: dict[str, Any] = field(default_factory=dict)

    def active(self, t_s: float) -> bool:
        return self.start_s <= t_s < self.start_s + self.duration_s


class Injector:
    """Passes everything through; each kind overrides the hooks where it acts."""

    OPTIONS: ClassVar[dict[str, Option]] = {}
    SILENCES_GCS: ClassVar[bool] = False

    def __init__(self, fault: Fault, rng: random.Random) -> None:
        self.fault = fault
        self.rng = rng

    def sensors(
        self, imu: ImuReading, gps: GpsReading | None, t_s: float, active: bool
    ) -> tuple[ImuReading, GpsReading | None]:
        return imu, gps

    def packet(self, packet: bytes, active: bool) -> bytes:
        return packet

    def rc_lost(self, active: bool) -> bool:
        return False

    def throttle(self, throttle: float, active: bool) -> float:
        return throttle


class GpsLoss(Injector):
    """The receiver tracks nothing: no fix for the window."""

    def sensors(self, imu, gps, t_s, active):
        return imu, None if active else gps


class GpsGlitch(Injector):
    """Every fix in the window jumps ``jump_m`` north."""

    OPTIONS = {"jump_m": Option(float, 1.0, 5000.0, 100.0)}

    def sensors(self, imu, gps, t_s, active):
        if active and gps is not None:
            gps = gps._replace(lat_deg=gps.lat_deg + self.fault.options["jump_m"] / DEG_LAT_M)
        return imu, gps


class PitotBlockage(Injector):
    """The pitot's ports block: the dynamic pressure leaks away over about a second."""

    def __init__(self, fault: Fault, rng: random.Random) -> None:
        super().__init__(fault, rng)
        self.blocked_at_s: float | None = None

    def sensors(self, imu, gps, t_s, active):
        if not active:
            self.blocked_at_s = None
            return imu, gps
        if self.blocked_at_s is None:
            self.blocked_at_s = t_s
        leak = math.exp(-(t_s - self.blocked_at_s) / PITOT_LEAK_TAU_S)
        return imu._replace(airspeed_mps=imu.airspeed_mps * leak), gps


class SensorFreeze(Injector):
    """The IMU repeats the last sample it had before the window (a hung sensor process)."""

    def __init__(self, fault: Fault, rng: random.Random) -> None:
        super().__init__(fault, rng)
        self.frozen: ImuReading | None = None

    def sensors(self, imu, gps, t_s, active):
        if active and self.frozen is not None:
            return self.frozen, gps
        self.frozen = imu
        return imu, gps


class ImuLoss(Injector):
    """``percent`` of the frames never reach the autopilot."""

    OPTIONS = {"percent": Option(float, 0.0, 100.0, 50.0)}

    def packet(self, packet, active):
        if active and self.rng.uniform(0, 100) < self.fault.options["percent"]:
            return b""
        return packet


class BusCorruption(Injector):
    """Each bit of the frame flips with probability ``rate`` per byte."""

    OPTIONS = {"rate": Option(float, 0.0, 0.5, 0.001)}

    def packet(self, packet, active):
        if not active or not packet:
            return packet
        data = bytearray(packet)
        for i in range(len(data)):
            if self.rng.random() < self.fault.options["rate"]:
                data[i] ^= 1 << self.rng.randrange(8)
        return bytes(data)


class BusDelay(Injector):
    """Frames arrive ``frames`` late (``reorder``: sometimes swapped); at the window's end the
    backlog arrives at once, as a bus that was stalled would deliver it."""

    OPTIONS = {"frames": Option(int, 1, 50, 3), "reorder": Option(bool, 0, 1, True)}

    def __init__(self, fault: Fault, rng: random.Random) -> None:
        super().__init__(fault, rng)
        self.delayed: list[bytes] = []

    def packet(self, packet, active):
        if active:
            self.delayed.append(packet)
            if len(self.delayed) <= self.fault.options["frames"]:
                return b""
            if self.fault.options["reorder"] and len(self.delayed) > 1 and self.rng.random() < BUS_REORDER_CHANCE:
                self.delayed[0], self.delayed[1] = self.delayed[1], self.delayed[0]
            return self.delayed.pop(0)
        if self.delayed:
            flushed = b"".join(self.delayed) + packet
            self.delayed.clear()
            return flushed[-GPS_PACKET_LEN * BUS_FLUSH_PACKETS :]
        return packet


class GcsLinkLoss(Injector):
    """The ground station's link goes silent (a GCS of the runner's; the simulator does nothing)."""

    SILENCES_GCS = True


class RcLoss(Injector):
    """The receiver loses the transmitter: the PPM decoder reports no signal."""

    def rc_lost(self, active):
        return active


class MotorFailure(Injector):
    """The motor stops: the throttle has no effect."""

    def throttle(self, throttle, active):
        return 0.0 if active else throttle


INJECTORS: dict[FaultKind, type[Injector]] = {
    FaultKind.GPS_LOSS: GpsLoss,
    FaultKind.GPS_GLITCH: GpsGlitch,
    FaultKind.PITOT_BLOCKAGE: PitotBlockage,
    FaultKind.IMU_LOSS: ImuLoss,
    FaultKind.BUS_CORRUPTION: BusCorruption,
    FaultKind.BUS_DELAY: BusDelay,
    FaultKind.GCS_LINK_LOSS: GcsLinkLoss,
    FaultKind.RC_LOSS: RcLoss,
    FaultKind.MOTOR_FAILURE: MotorFailure,
    FaultKind.SENSOR_FREEZE: SensorFreeze,
}


def make_injectors(faults: tuple[Fault, ...] | list[Fault], rng: random.Random) -> list[Injector]:
    """One injector per fault entry, in ``FaultKind`` order (entries of one kind: file order)."""
    order = list(FaultKind)
    return [INJECTORS[f.kind](f, rng) for f in sorted(faults, key=lambda f: order.index(f.kind))]
