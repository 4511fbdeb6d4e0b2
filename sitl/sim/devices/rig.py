"""The device rig: the MINAVE I's devices as the daemon's drivers meet them, on this machine.

Theory of operation
-------------------
``DeviceRig(folder)`` makes, under ``folder``: pseudo-terminals for the CHR-6d, the u-blox
and the PPM decoder (raw mode; the slave ends are the "serial ports" the daemon opens), an
IIO ADC tree (``iio:device0/in_voltageN_raw`` with its scale; the pitot and the battery's
power module), a sysfs PWM chip with four channels exported (the daemon writes their
``duty_cycle``; the rig reads them back as servo commands), a sysfs GPIO tree with the relay
pins exported (their ``value``, read back by ``relay_states``) and the BMP085 behind a Unix
datagram socket (``hal.linux.i2c_socket``). ``config()`` is the daemon's [board] table for
all of it. ``pump(now_s)`` moves the bytes once: what each driver wrote goes to its emulator
and the replies back; I2C requests are answered at once, from a thread, by the BMP085's
registers. ``publish`` puts
one frame's sensor readings into the devices; ``servo_pulses`` reads the PWM duty cycles.
Everything is real time: the devices cannot be held in lockstep with the simulator, so the
simulator paces frames on the wall clock while the rig serves the daemon.
"""

from __future__ import annotations

import json
import math
import os
import socket
import threading
import time
import tty
from collections.abc import Iterable
from pathlib import Path

from hal.atmosphere import RHO0_KGPM3
from hal.codecs import ppm
from sitl.sim.devices.bmp085 import Bmp085Registers
from sitl.sim.devices.chr6d import Chr6dEmulator
from sitl.sim.devices.ublox import UbloxEmulator

__all__ = [
    "DeviceRig",
    "RELAY_PINS",
    "ADC_SCALE_MV",
    "PITOT_CHANNEL",
    "VS_CHANNEL",
    "BATTERY_CHANNELS",
    "PITOT_DIVIDER",
]

ADC_SCALE_MV = 1.0  # mV per LSB of the emulated ADC
PITOT_CHANNEL, VS_CHANNEL = 2, 6
BATTERY_CHANNELS = (3, 4)  # voltage, current
PITOT_DIVIDER = 1.5
SUPPLY_V = 5.0
PWM_CHANNELS = (0, 1, 2, 3)  # aileron, elevator, ESC, rudder
RELAY_PINS = (17, 27, 22, 23)  # sysfs GPIO numbers of relays 0..3 (a Raspberry Pi's free header pins)


class _Pty:
    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)

    def read(self) -> bytes:
        try:
            return os.read(self.master, 65536)
        except (BlockingIOError, OSError):
            return b""

    def write(self, data: bytes) -> None:
        if data:
            try:
                os.write(self.master, data)
            except (BlockingIOError, OSError):
                pass  # nobody reading: a full buffer drops bytes, as a UART would

    def close(self) -> None:
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


class DeviceRig:
    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.chr6d, self.gps, self.rc = _Pty(), _Pty(), _Pty()
        self.imu_dev, self.gps_dev, self.baro_dev = Chr6dEmulator(), UbloxEmulator(), Bmp085Registers()
        self.iio = self.folder / "iio:device0"
        self.iio.mkdir(exist_ok=True)
        for ch in (PITOT_CHANNEL, VS_CHANNEL, *BATTERY_CHANNELS):
            (self.iio / f"in_voltage{ch}_scale").write_text(f"{ADC_SCALE_MV}\n")
            self._adc(ch, 0.0)
        self.pwm = _sysfs_exports(
            self.folder / "pwmchip0", "pwm", PWM_CHANNELS, (("period", "0"), ("duty_cycle", "0"), ("enable", "0"))
        )
        self.gpio = _sysfs_exports(self.folder / "gpio", "gpio", RELAY_PINS, (("direction", "in"), ("value", "0")))
        self.i2c_path = str(self.folder / "bmp085.sock")
        if os.path.exists(self.i2c_path):
            os.unlink(self.i2c_path)
        self.i2c = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.i2c.bind(self.i2c_path)
        self.i2c.settimeout(0.2)
        self.rc_seq = 0
        self.i2c_requests = 0
        self._baro_lock = threading.Lock()
        self._running = True
        # an I2C transfer takes well under a millisecond on the board: answer from a thread
        self._i2c_thread = threading.Thread(target=self._serve_i2c, daemon=True)
        self._i2c_thread.start()

    def config(self) -> dict:
        """The daemon's [board] table for these devices."""
        return {
            "type": "linux",
            "chr6d_port": self.chr6d.path,
            "gps_port": self.gps.path,
            "ppm_port": self.rc.path,
            "i2c_bus": f"unix:{self.i2c_path}",
            "adc_device": str(self.iio),
            "adc_channel": PITOT_CHANNEL,
            "adc_vs_channel": VS_CHANNEL,
            "pitot_divider": PITOT_DIVIDER,
            "battery_voltage_channel": BATTERY_CHANNELS[0],
            "battery_current_channel": BATTERY_CHANNELS[1],
            "pwm_chip": str(self.pwm),
            "pwm_channels": list(PWM_CHANNELS),
            "gpio_dir": str(self.gpio),
            "relay_pins": list(RELAY_PINS),
        }

    def write_manifest(self) -> None:
        (self.folder / "devices.json").write_text(json.dumps(self.config(), indent=1))

    @property
    def configured(self) -> bool:
        """The daemon has set its devices up: IMU broadcasting, GPS configured, servos on."""
        enabled = all((self.pwm / f"pwm{ch}" / "enable").read_text().strip() == "1" for ch in PWM_CHANNELS)
        return self.imu_dev.broadcasting and "CFG-NAV5" in self.gps_dev.configured and enabled

    # --- the bytes ----------------------------------------------------------------------------
    def pump(self, now_s: float) -> None:
        self.chr6d.write(self.imu_dev.feed(self.chr6d.read()))
        self.gps.write(self.gps_dev.feed(self.gps.read()))
        self.rc.read()  # the PPM decoder takes no commands

    def _serve_i2c(self) -> None:
        while self._running:
            try:
                request, peer = self.i2c.recvfrom(16)
            except TimeoutError:
                continue
            except OSError:
                return
            self.i2c_requests += 1
            now_s = time.monotonic()
            with self._baro_lock:
                if len(request) == 4 and request[0] == ord("R"):
                    reply = self.baro_dev.read(request[2], request[3], now_s)
                elif len(request) == 4 and request[0] == ord("W"):
                    self.baro_dev.write(request[2], request[3], now_s)
                    reply = b"\x00"
                else:
                    continue
            try:
                self.i2c.sendto(reply, peer)
            except OSError:
                pass

    def _adc(self, channel: int, volts: float) -> None:
        raw = max(0, min(4095, round(volts * 1000.0 / ADC_SCALE_MV)))
        path = self.iio / f"in_voltage{channel}_raw"
        tmp = path.with_suffix(".tmp")
        tmp.write_text(f"{raw}\n")
        tmp.replace(path)  # the driver never reads half a number

    # --- one frame of sensor readings ---------------------------------------------------------
    def publish_imu(self, accel, gyro, roll: float, pitch: float) -> None:
        self.chr6d.write(self.imu_dev.emit(accel, gyro, roll, pitch))

    def publish_gps(self, itow_ms: int, lat: float, lon: float, alt: float, vel, fix: bool) -> None:
        self.gps.write(self.gps_dev.emit(itow_ms, lat, lon, alt, vel, fix))

    def publish_air(self, pressure_pa: float, temp_c: float, eas_mps: float) -> None:
        with self._baro_lock:
            self.baro_dev.set_air(pressure_pa, temp_c)
        dp_kpa = 0.5 * RHO0_KGPM3 * eas_mps * eas_mps / 1000.0
        out_v = (dp_kpa + 2.5) / 5.0 * SUPPLY_V  # MPXV7002: 2.5 V at zero, 1 V/kPa at 5 V supply
        self._adc(PITOT_CHANNEL, out_v / PITOT_DIVIDER)
        self._adc(VS_CHANNEL, SUPPLY_V / PITOT_DIVIDER)

    def publish_battery(self, pins: tuple[float, float]) -> None:
        self._adc(BATTERY_CHANNELS[0], pins[0])
        self._adc(BATTERY_CHANNELS[1], pins[1])

    def publish_rc(self, channels_us: tuple[int, ...], signal: bool) -> None:
        self.rc_seq = (self.rc_seq + 1) & 0xFF
        flags = 0 if signal else ppm.FLAG_FAILSAFE
        self.rc.write(ppm.encode(ppm.PpmFrame(self.rc_seq, tuple(channels_us), flags)))

    def servo_pulses(self) -> tuple[float, ...]:
        pulses = []
        for ch in PWM_CHANNELS:
            try:
                ns = int((self.pwm / f"pwm{ch}" / "duty_cycle").read_text().strip() or 0)
            except (OSError, ValueError):
                ns = 0
            pulses.append(ns / 1000.0 if ns else math.nan)
        return tuple(pulses)

    def relay_states(self) -> tuple[bool, ...]:
        """Each relay pin's value as the daemon wrote it (an unreadable one: off)."""
        states = []
        for pin in RELAY_PINS:
            try:
                states.append((self.gpio / f"gpio{pin}" / "value").read_text().strip() == "1")
            except OSError:
                states.append(False)
        return tuple(states)

    def close(self) -> None:
        self._running = False
        self._i2c_thread.join(timeout=1.0)
        for p in (self.chr6d, self.gps, self.rc):
            p.close()
        self.i2c.close()
        if os.path.exists(self.i2c_path):
            os.unlink(self.i2c_path)


def _sysfs_exports(root: Path, prefix: str, numbers: Iterable[int], files: tuple[tuple[str, str], ...]) -> Path:
    """A sysfs class folder as the kernel shows it once each of ``numbers`` is exported: its
    ``export`` file and a ``<prefix><n>`` folder holding ``files`` at their reset values."""
    root.mkdir(exist_ok=True)
    (root / "export").write_text("")
    for n in numbers:
        d = root / f"{prefix}{n}"
        d.mkdir(exist_ok=True)
        for name, value in files:
            (d / name).write_text(value)
    return root
