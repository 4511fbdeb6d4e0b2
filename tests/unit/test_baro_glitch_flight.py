"""Barometer glitches in an in-process flight on the real estimator: the altitude holds, the
loop flies on with nothing contained, and a ground station sees the rejects and the failure."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.link.loopback import GroundStation
from autopilot.vehicle import Mode
from hal.atmosphere import isa_pressure_pa
from tests.fakes import HOME, Harness

LINE = {"type": "line", "bearing_deg": 0.0, "length_m": 20000.0}
BARO_BIT = mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
ZEROS_READ_PA = 256808.0  # a BMP085 read of zeros through the datasheet's compensation


class GlitchFlight:
    def __init__(self, tmp_path) -> None:
        self.h = Harness({"path": LINE, "link": {"urls": [], "ftp_root": str(tmp_path)}}, truth=False)
        self.station = GroundStation.attach(self.h.daemon.adapter)
        self.h.run(5.0)
        self.offset_m = self.alt_error_m()  # the estimate's start-up offset from the world's
        self.worst_m = 0.0
        self.texts: list[str] = []
        self.sys_status: list = []

    def alt_error_m(self) -> float:
        v = self.h.vehicle
        true_rel_m = HOME[2] + self.h.world.alt_m - v.nav.home.alt0_m
        return v.nav.alt_rel_m - true_rel_m

    def fly(self, seconds: float, baro_pa: float | None = None) -> None:
        self.h.world.baro_glitch_pa = baro_pa
        for _ in range(round(seconds / 0.01)):
            self.h.run(0.01)
            self.worst_m = max(self.worst_m, abs(self.alt_error_m() - self.offset_m))
            self.station.pump()
        self.h.world.baro_glitch_pa = None
        self.texts += [m.text for m in self.station.take("STATUSTEXT")]
        self.sys_status += self.station.take("SYS_STATUS")

    def close(self) -> None:
        self.h.close()


def test_baro_glitches_keep_the_altitude_within_metres_and_the_loop_flying(tmp_path):
    f = GlitchFlight(tmp_path)
    v = f.h.vehicle
    refused = v.estimator.rejected_samples
    try:
        f.fly(0.01, ZEROS_READ_PA)  # one read of zeros
        f.fly(0.3)
        f.fly(0.3, 0.0)  # 0 Pa, shorter than the baro's timeout
        f.fly(0.3)
        f.fly(0.01, isa_pressure_pa(HOME[2] + f.h.world.alt_m - 60.0))  # a 60 m spike within the bounds
        f.fly(3.0)
        assert f.worst_m < 2.0  # today: -1.7 km, then a contained fault every cycle
        assert v.faults_total == 0 and v.mode == Mode.AUTO
        assert v.estimator.rejected_samples == refused + 32
        assert f.texts.count("Baro glitch: sample rejected") == 1  # one episode, announced once
        assert "Baro glitch cleared" in f.texts and "Baro failed: GPS altitude" not in f.texts
        assert all(m.onboard_control_sensors_health & BARO_BIT for m in f.sys_status)
        assert f.sys_status[-1].errors_count2 == v.estimator.rejected_samples
    finally:
        f.close()


def test_a_dead_baro_is_a_failed_sensor_flown_on_gps_altitude_and_reported(tmp_path):
    f = GlitchFlight(tmp_path)
    v = f.h.vehicle
    try:
        f.fly(6.0, 0.0)  # the baro reads 0 Pa from now on
        assert v.faults_total == 0 and v.mode == Mode.AUTO
        assert f.worst_m < 3.0
        assert "Baro failed: GPS altitude" in f.texts
        assert not f.sys_status[-1].onboard_control_sensors_health & BARO_BIT
        assert any("baro" in problem for problem in v.prearm_failures())
        f.fly(3.0)
        assert "Baro recovered" in f.texts and f.sys_status[-1].onboard_control_sensors_health & BARO_BIT
        assert f.worst_m < 3.0 and v.faults_total == 0
    finally:
        f.close()
