"""The MINAVE I board (Gumstix Overo): build every driver from the [board] config.

Serial ports via pyserial, the BMP085 on I2C via smbus2, the pitot through the IIO ADC,
servos via sysfs PWM (``pwm_channels``: aileron, elevator, throttle, rudder, then any outputs of
their own), relays via sysfs GPIO (``relay_pins``, none by default), RC from the PPM decoder, the
battery sense (when ``battery_voltage_channel`` is set) on the same ADC. A missing device is an
error that names it.
"""

from __future__ import annotations

import time
from collections import Counter
from typing import Any, Protocol

from hal.clock import MonotonicClock
from hal.contracts import CORE_SENSORS, Board

__all__ = ["build_linux_board", "BoardError"]


class _Polled(Protocol):
    """A device driver read by polling (each of the board's sensors and the PPM decoder)."""

    def poll(self) -> None: ...


MAX_GPIO = 1023  # sysfs GPIO numbers of the OMAP3 (the Overo) and then some


class BoardError(RuntimeError):
    """A device of the board could not be opened; the message names it and its setting."""


def _serial(path: str, baud: int, what: str):
    import serial

    try:
        return serial.Serial(path, baudrate=baud, timeout=0)
    except (serial.SerialException, OSError) as err:
        raise BoardError(f"{what} serial port {path} ({baud} baud): {err}") from None


def build_linux_board(cfg: dict[str, Any]) -> Board:
    pins = cfg.get("relay_pins", [])
    if not (isinstance(pins, list) and all(type(p) is int and 0 <= p <= MAX_GPIO for p in pins)):
        raise BoardError(f"[board] relay_pins {pins!r} must be a list of GPIO numbers, 0 to {MAX_GPIO}")
    from hal.linux.airspeed_mpxv7002 import Mpxv7002Airspeed
    from hal.linux.baro_bmp085 import Bmp085Baro
    from hal.linux.battery_adc import AdcBattery
    from hal.linux.gnss_ublox import UbloxGnss
    from hal.linux.iio import AdcError
    from hal.linux.imu_chr6d import Chr6dImu
    from hal.linux.rcin_ppm_serial import PpmSerialRc
    from hal.linux.servo_sysfs_pwm import SysfsPwmServos

    clock = MonotonicClock()
    imu = Chr6dImu(_serial(cfg.get("chr6d_port", "/dev/ttyO0"), 115200, "CHR-6d"), clock)
    gps_port = _serial(cfg.get("gps_port", "/dev/ttyO1"), 9600, "u-blox")
    gnss = UbloxGnss(gps_port, clock, baud=int(cfg.get("gps_baud", 115200)))
    i2c = cfg.get("i2c_bus", 3)
    bus: Any
    try:
        if isinstance(i2c, str) and i2c.startswith("unix:"):
            from hal.linux.i2c_socket import SocketSMBus

            bus = SocketSMBus(i2c[len("unix:") :])  # an emulated bus (SITL)
        else:
            from smbus2 import SMBus

            bus = SMBus(int(i2c))
        baro = Bmp085Baro(bus, clock)
    except (OSError, ValueError) as err:
        raise BoardError(f"BMP085 on I2C bus {i2c!r} ([board] i2c_bus): {err}") from None
    adc = cfg.get("adc_device", "/sys/bus/iio/devices/iio:device0")
    battery = None
    try:
        airspeed = Mpxv7002Airspeed(
            adc, int(cfg.get("adc_channel", 2)), clock, float(cfg.get("pitot_divider", 1.5)), cfg.get("adc_vs_channel")
        )
        if cfg.get("battery_voltage_channel") is not None:
            current = cfg.get("battery_current_channel")
            battery = AdcBattery(
                adc, int(cfg["battery_voltage_channel"]), int(current) if current is not None else None, clock
            )
    except AdcError as err:
        raise BoardError(f"ADC ([board] adc_device, the channels): {err}") from None
    pwm_channels = list(cfg.get("pwm_channels", [0, 1, 2, 3]))
    if len(pwm_channels) < 4:
        raise BoardError(f"[board] pwm_channels {pwm_channels}: the four flight channels come first")
    servos = SysfsPwmServos(
        cfg.get("pwm_chip", "/sys/class/pwm/pwmchip0"),
        pwm_channels,
        [1500.0, 1500.0, 1000.0, 1500.0] + [1500.0] * (len(pwm_channels) - 4),
    )
    relays = None
    if cfg.get("relay_pins"):
        from hal.linux.relay_sysfs_gpio import GpioError, SysfsGpioRelays

        try:
            relays = SysfsGpioRelays(cfg.get("gpio_dir", "/sys/class/gpio"), cfg["relay_pins"])
        except (GpioError, OSError) as err:
            raise BoardError(f"relays ([board] relay_pins): {err}") from None
    rc = PpmSerialRc(_serial(cfg.get("ppm_port", "/dev/ttyO2"), 115200, "PPM decoder"), clock)
    drivers: list[_Polled] = [imu, gnss, baro, airspeed, rc, *((battery,) if battery else ())]

    errors: Counter[str] = Counter()

    def poll(timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while True:
            for d in drivers:
                try:
                    d.poll()
                except Exception as err:  # a device that fails is counted; its samples stop (stale)
                    errors[f"{type(d).__name__}: {type(err).__name__}"] += 1
            if time.monotonic() >= deadline:
                return True
            time.sleep(min(0.001, max(deadline - time.monotonic(), 0.0)))

    def close() -> None:
        servos.close()
        if relays is not None:
            relays.close()

    class _Ahrs:
        def read(self):
            return imu.read_ahrs()

    return Board(
        name="linux",
        clock=clock,
        imu=imu,
        gnss=gnss,
        baro=baro,
        airspeed=airspeed,
        servos=servos,
        rc=rc,
        servo_count=len(pwm_channels),
        relays=relays,
        ahrs=_Ahrs(),
        battery=battery,
        sensors_present=CORE_SENSORS | ({"battery"} if battery else set()),
        poll=poll,
        close=close,
        stats=lambda: {"device_errors": dict(errors)},
    )
