"""Each emulated device against its own driver from hal/linux, unmodified: the driver's
start-up sequence, the data it publishes, a corrupted byte, a device that stops answering."""

from __future__ import annotations

import math
import os
import threading
import time

import pytest

from hal.boards import build_board
from hal.clock import MonotonicClock, SteppedClock
from hal.linux.airspeed_mpxv7002 import Mpxv7002Airspeed
from hal.linux.baro_bmp085 import Bmp085Baro
from hal.linux.battery_adc import AdcBattery
from hal.linux.board import BoardError
from hal.linux.gnss_ublox import UbloxGnss, config_steps
from hal.linux.i2c_socket import SocketSMBus
from hal.linux.imu_chr6d import Chr6dImu
from hal.linux.rcin_ppm_serial import PpmSerialRc
from hal.linux.servo_sysfs_pwm import SysfsPwmServos
from sitl.sim.devices.bmp085 import Bmp085Registers
from sitl.sim.devices.chr6d import Chr6dEmulator
from sitl.sim.devices.rig import BATTERY_CHANNELS, PITOT_CHANNEL, PITOT_DIVIDER, VS_CHANNEL, DeviceRig
from sitl.sim.devices.ublox import UbloxEmulator


class Wire:
    """A serial port double joined to an emulator: what the driver writes is fed at once."""

    def __init__(self, emulator) -> None:
        self.emulator, self.incoming, self.baudrate = emulator, bytearray(), 9600

    def write(self, data: bytes) -> None:
        self.incoming += self.emulator.feed(bytes(data))

    def read(self, n: int) -> bytes:
        out = bytes(self.incoming[:n])
        del self.incoming[:n]
        return out


def linux_board_on(rig: DeviceRig):
    """build_board("linux") against the rig, pumped from a thread while the drivers configure
    (the u-blox driver waits for its ACKs inside the board's construction)."""
    stop = threading.Event()

    def serve():
        while not stop.is_set():
            rig.pump(time.perf_counter())
            time.sleep(0.002)

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    try:
        return build_board("linux", rig.config())
    finally:
        stop.set()
        th.join()


def test_the_chr6d_answers_the_drivers_start_up_and_its_samples_read_back():
    dev = Chr6dEmulator()
    wire = Wire(dev)
    imu = Chr6dImu(wire, SteppedClock())
    assert dev.broadcasting and len(dev.channels) == 8 and dev.commands == 2
    wire.read(4096)  # the two COMMAND_COMPLETE replies
    wire.incoming += dev.emit((0.5, -0.2, -9.7), (0.1, -0.05, 0.2), math.radians(10.0), math.radians(-3.0))
    imu.poll()
    s, a = imu.read(), imu.read_ahrs()
    assert s.accel_mps2 == pytest.approx((0.5, -0.2, -9.7), abs=2e-3)
    assert s.gyro_rads == pytest.approx((0.1, -0.05, 0.2), abs=4e-4)
    assert math.degrees(a.roll_rad) == pytest.approx(10.0, abs=0.02) and imu.failures == []


def test_a_corrupted_chr6d_byte_loses_that_packet_only():
    dev = Chr6dEmulator()
    wire = Wire(dev)
    imu = Chr6dImu(wire, SteppedClock())
    wire.read(4096)
    good = dev.emit((0.0, 0.0, -9.8), (0.0, 0.0, 0.0), 0.0, 0.0)
    bad = bytearray(good)
    bad[8] ^= 0x40
    wire.incoming += bytes(bad) + good
    imu.poll()
    assert imu.read() is not None and imu.parser.stats.bad_checksum == 1


def test_the_ublox_acknowledges_every_configuration_step_and_its_epochs_assemble():
    dev = UbloxEmulator()
    gnss = UbloxGnss(Wire(dev), SteppedClock(), ack_timeout_s=0.2)
    assert dev.configured == [m.identity for _, m in config_steps()]
    port = gnss.port
    port.incoming += dev.emit(250, 19.51, -99.13, 2340.5, (16.0, 2.0, -0.5), True)
    gnss.poll()
    fix = gnss.read()
    assert fix.fix_type == 3 and fix.lat_deg == pytest.approx(19.51) and fix.alt_msl_m == pytest.approx(2340.5)
    assert fix.vel_ned_mps == pytest.approx((16.0, 2.0, -0.5))
    port.incoming += dev.emit(500, 19.51, -99.13, 2340.5, (16.0, 2.0, -0.5), False)
    gnss.poll()
    assert gnss.read().fix_type == 0  # tracking nothing: epochs go on with no fix


def test_a_silent_ublox_is_an_error_that_names_the_step():
    from hal.linux.gnss_ublox import GnssConfigError

    class Silent:
        def feed(self, data: bytes) -> bytes:
            return b""

    with pytest.raises(GnssConfigError, match="CFG-PRT"):
        UbloxGnss(Wire(Silent()), SteppedClock(), ack_timeout_s=0.05)


@pytest.mark.parametrize(("pressure_pa", "temp_c"), [(101325.0, 15.0), (77200.0, 22.4), (69964.0, 15.0)])
def test_the_bmp085_registers_give_back_the_air_through_the_drivers_compensation(pressure_pa, temp_c):
    regs = Bmp085Registers()
    regs.set_air(pressure_pa, temp_c)
    t = [0.0]

    class Bus:
        def read_byte_data(self, a, reg):
            return regs.read(reg, 1, t[0])[0]

        def read_i2c_block_data(self, a, reg, n):
            return list(regs.read(reg, n, t[0]))

        def write_byte_data(self, a, reg, v):
            regs.write(reg, v, t[0])

    baro = Bmp085Baro(Bus(), SteppedClock(), now_s=lambda: t[0])
    for _ in range(10):
        t[0] += 0.005
        baro.poll()
    s = baro.read()
    assert s.pressure_pa == pytest.approx(pressure_pa, abs=1.0) and s.temp_c == pytest.approx(temp_c, abs=0.1)


def test_a_bmp085_read_before_its_conversion_ends_holds_the_previous_result():
    regs = Bmp085Registers()
    regs.write(0xF4, 0x2E, 0.0)
    assert regs.read(0xF6, 2, 0.001) == bytes(2)  # not yet
    assert regs.read(0xF6, 2, 0.004) != bytes(2)


def test_the_rig_serves_every_driver_of_the_linux_board(tmp_path):
    rig = DeviceRig(tmp_path / "devices")
    try:
        rig.publish_air(90000.0, 20.0, 0.0)
        rig.publish_battery((11.5 / 10.1, 6.0 / 17.0))
        board = linux_board_on(rig)
        assert rig.configured
        board.servos.write((1100.0, 1900.0, 1000.0, 1500.0))
        assert rig.servo_pulses() == (1100.0, 1900.0, 1000.0, 1500.0)
        battery = AdcBattery(str(rig.iio), *BATTERY_CHANNELS, MonotonicClock())
        battery.poll()
        b = battery.read()
        assert b.voltage_pin_v * 10.1 == pytest.approx(11.5, abs=0.02) and b.current_pin_v * 17.0 == pytest.approx(
            6.0, abs=0.02
        )
        board.close()
    finally:
        rig.close()


def test_the_pitot_through_the_emulated_adc_reads_the_airspeed(tmp_path):
    rig = DeviceRig(tmp_path / "devices")
    try:
        rig.publish_air(90000.0, 20.0, 0.0)
        pitot = Mpxv7002Airspeed(rig.iio, PITOT_CHANNEL, SteppedClock(), PITOT_DIVIDER, VS_CHANNEL, zero_samples=5)
        for _ in range(5):
            pitot.poll()
        rig.publish_air(90000.0, 20.0, 17.0)
        pitot.poll()
        assert pitot.read().airspeed_mps == pytest.approx(17.0, abs=0.8)  # 1 mV steps of the ADC
    finally:
        rig.close()


def test_ppm_frames_on_the_pseudo_terminal_reach_the_rc_driver(tmp_path):
    import serial

    rig = DeviceRig(tmp_path / "devices")
    try:
        port = serial.Serial(rig.rc.path, 115200, timeout=0)
        rc = PpmSerialRc(port, MonotonicClock())
        rig.publish_rc((1500, 1500, 1000, 1500, 1800, 1500, 1500, 1500), True)
        time.sleep(0.05)
        rc.poll()
        s = rc.read()
        assert s.channels_us[4] == 1800 and s.signal
        port.close()
    finally:
        rig.close()


def test_an_emulated_i2c_device_that_stops_answering_is_a_clear_board_error(tmp_path):
    rig = DeviceRig(tmp_path / "devices")
    rig.close()  # nobody behind the socket any more
    os.makedirs(tmp_path / "devices", exist_ok=True)
    with pytest.raises(OSError, match="does not answer"):
        SocketSMBus(str(tmp_path / "devices" / "bmp085.sock")).read_byte_data(0x77, 0xD0)
    cfg = {"type": "linux", "chr6d_port": "/dev/null-none", "i2c_bus": "unix:/nonexistent"}
    with pytest.raises(BoardError, match="CHR-6d serial port /dev/null-none"):
        build_board("linux", cfg)


def test_pwm_duty_cycles_read_back_as_pulses(tmp_path):
    rig = DeviceRig(tmp_path / "devices")
    try:
        servos = SysfsPwmServos(rig.pwm, [0, 1, 2, 3], [1500.0, 1500.0, 1000.0, 1500.0])
        servos.write((1234.0, 1766.0, 1400.0, 1500.0))
        assert rig.servo_pulses() == (1234.0, 1766.0, 1400.0, 1500.0)
        servos.close()
    finally:
        rig.close()


def test_a_device_that_fails_in_flight_is_counted_never_raised(tmp_path):
    rig = DeviceRig(tmp_path / "devices")
    board = linux_board_on(rig)
    rig.close()  # every device goes quiet; the BMP085 stops answering
    for _ in range(3):
        assert board.poll(0.02) is True
    assert any(k.startswith("Bmp085Baro: OSError") for k in board.stats()["device_errors"])
    board.close()


def test_the_linux_board_s_sysfs_relays_read_back_in_the_rig(tmp_path):
    """DO_SET_RELAY on the MINAVE I's own board: its GPIO relay pins, as the emulated sysfs
    tree holds them, reach the simulator (``relay_states``)."""
    from hal.linux.relay_sysfs_gpio import SysfsGpioRelays

    rig = DeviceRig(tmp_path / "devices")
    try:
        cfg = rig.config()
        relays = SysfsGpioRelays(cfg["gpio_dir"], cfg["relay_pins"])
        assert relays.count == 4 and rig.relay_states() == (False,) * 4
        relays.set(1, True)
        assert rig.relay_states() == (False, True, False, False)
        relays.close()
    finally:
        rig.close()
