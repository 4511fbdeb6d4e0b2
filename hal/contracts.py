"""The hardware contracts: timestamped samples and one Protocol per resource.

Every sample is a frozen, slotted dataclass whose first field is ``t_us``, the board
clock's time of the measurement in microseconds, with units in every field name. Axes are
body FRD (x forward, y right, z down) and local NED. A reader's ``read()`` returns the
newest sample not yet returned, or None when nothing new arrived: the autopilot never
blocks on a sensor and treats a long silence as a fault. The autopilot imports these
names only; backends (``hal.mnav``, ``hal.linux``, ``hal.null``) implement them and a
builder per target returns a :class:`Board` that is passed into the autopilot.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

__all__ = [
    "ImuSample",
    "AhrsSample",
    "GnssSample",
    "BaroSample",
    "AirspeedSample",
    "BatterySample",
    "Battery",
    "CORE_SENSORS",
    "RcSample",
    "Clock",
    "Imu",
    "Ahrs",
    "Gnss",
    "Baro",
    "Airspeed",
    "ServoOutput",
    "RelayOutput",
    "RcInput",
    "ByteLink",
    "Board",
    "TruthSample",
    "TruthSource",
]


@dataclass(frozen=True, slots=True)
class ImuSample:
    t_us: int
    accel_mps2: tuple[float, float, float]  # specific force, body FRD (level: z = -9.8)
    gyro_rads: tuple[float, float, float]  # body rates p, q, r
    mag_gauss: tuple[float, float, float] | None = None
    temp_c: float = float("nan")


@dataclass(frozen=True, slots=True)
class AhrsSample:
    """An attitude reported by the sensor's own filter (the CHR-6d's pitch and roll)."""

    t_us: int
    roll_rad: float
    pitch_rad: float


@dataclass(frozen=True, slots=True)
class GnssSample:
    t_us: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vel_ned_mps: tuple[float, float, float]
    fix_type: int  # 0 none, 2 2-D, 3 3-D (u-blox gpsFix)
    num_sats: int = 255  # 255 = unknown
    tow_ms: int = 0
    h_acc_m: float = float("nan")


@dataclass(frozen=True, slots=True)
class BaroSample:
    t_us: int
    pressure_pa: float
    temp_c: float
    pressure_alt_m: float  # ISA, p0 = 101325 Pa


@dataclass(frozen=True, slots=True)
class AirspeedSample:
    t_us: int
    airspeed_mps: float  # equivalent airspeed from the pitot
    diff_pressure_pa: float = float("nan")


@dataclass(frozen=True, slots=True)
class BatterySample:
    """The battery sense as an ADC sees it: the voltage and current monitor outputs at the
    pins, volts; the autopilot's calibration (BATT_VOLT_MULT, BATT_AMP_PERVLT) makes them volts
    and amperes. NaN current: no current sense."""

    t_us: int
    voltage_pin_v: float
    current_pin_v: float = float("nan")


@dataclass(frozen=True, slots=True)
class RcSample:
    t_us: int
    channels_us: tuple[int, ...]  # pulse widths, 1000-2000 us
    signal: bool  # False: the receiver reports no signal


@dataclass(frozen=True, slots=True)
class TruthSample:
    """The simulator's truth, for the SITL switch that judges the law apart from the
    estimator. Never produced on real hardware."""

    t_us: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vel_ned_mps: tuple[float, float, float]
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    airspeed_mps: float
    wind_ne_mps: tuple[float, float]


class Clock(Protocol):
    """Monotonic microseconds. On SITL lockstep the simulator drives it."""

    def now_us(self) -> int: ...


class Imu(Protocol):
    def read(self) -> ImuSample | None: ...


class Ahrs(Protocol):
    def read(self) -> AhrsSample | None: ...


class Gnss(Protocol):
    def read(self) -> GnssSample | None: ...


class Baro(Protocol):
    def read(self) -> BaroSample | None: ...


class Airspeed(Protocol):
    def read(self) -> AirspeedSample | None: ...


class Battery(Protocol):
    def read(self) -> BatterySample | None: ...


class RcInput(Protocol):
    def read(self) -> RcSample | None: ...


class TruthSource(Protocol):
    def read(self) -> TruthSample | None: ...


class ServoOutput(Protocol):
    """Pulse widths in microseconds per output channel (aileron, elevator, throttle,
    rudder, ...). ``write`` latches the values; the backend sends them at its frame rate."""

    def write(self, pulses_us: tuple[float, ...]) -> None: ...


class RelayOutput(Protocol):
    """On/off outputs (GPIO pins driving relays, a camera's shutter, a release): ``count``
    of them, numbered from 0; ``set`` drives one at once."""

    count: int

    def set(self, relay: int, on: bool) -> None: ...


class ByteLink(Protocol):
    """A byte pipe (the XBee serial port, a UDP socket): non-blocking reads."""

    def read(self) -> bytes: ...

    def write(self, data: bytes) -> None: ...

    def close(self) -> None: ...


CORE_SENSORS = frozenset({"imu", "gnss", "baro", "airspeed", "rc"})  # every board has these; "battery" may join


@dataclass
class Board:
    """Everything the autopilot may touch on one target."""

    name: str
    clock: Clock
    imu: Imu
    gnss: Gnss
    baro: Baro
    airspeed: Airspeed
    servos: ServoOutput
    rc: RcInput
    ahrs: Ahrs | None = None
    truth: TruthSource | None = None
    battery: Battery | None = None
    # The servo channels ``servos.write`` drives: aileron, elevator, throttle (the ESC) and
    # rudder first, then outputs of their own (DO_SET_SERVO, a camera trigger, a release).
    servo_count: int = 4
    relays: RelayOutput | None = None
    # Pump the backends: blocks at most ``timeout_s`` for new input; returns True if the
    # board's clock advanced (lockstep) or new data arrived.
    poll: Callable[[float], bool] = field(default=lambda timeout_s: False)
    # Flushes the servo commands once control has written them (a serial packet; on the
    # lockstep bus, the reply to the frame: sent once per frame however often it is called).
    end_cycle: Callable[[], None] = field(default=lambda: None)
    lockstep: bool = False
    finished: Callable[[], bool] = field(default=lambda: False)
    close: Callable[[], None] = field(default=lambda: None)
    stats: Callable[[], dict] = field(default=lambda: {})
    sensors_present: frozenset[str] = CORE_SENSORS
