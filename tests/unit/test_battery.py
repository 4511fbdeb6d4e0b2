"""The battery: monitor and failsafes in process, the SITL battery model and bus record, the
Linux ADC driver, and BATTERY_STATUS / SYS_STATUS through the link."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.link.loopback import GroundStation
from autopilot.params import ParamError
from autopilot.vehicle import Mode, all_params
from autopilot.vehicle.battery import BatteryMonitor, Level
from hal.clock import SteppedClock
from hal.codecs.simbus import BATTERY, FLAG_BATTERY, FLAG_TRUTH, TRUTH, Envelope, split_records
from hal.contracts import BatterySample
from hal.linux.battery_adc import AdcBattery
from hal.linux.iio import AdcError
from sitl.sim.battery_model import POWER_MODULE_AMP_PERVLT, POWER_MODULE_VOLT_MULT, BatteryModel, cell_ocv
from tests.fakes import Harness

S = 1_000_000


def feed(m: BatteryMonitor, p, volts: float, amps: float, t_s: float) -> None:
    m.on_sample(BatterySample(int(t_s * S), volts / p["BATT_VOLT_MULT"], amps / p["BATT_AMP_PERVLT"]), p)


def params(**values):
    p = all_params()
    p.update({"BATT_MONITOR": 4, "BATT_CAPACITY": 1000} | values)
    return p


def test_consumed_mah_integrates_the_current_and_remaining_follows_capacity():
    p, m = params(), BatteryMonitor()
    for k in range(361):  # 36 s at 10 A = 100 mAh
        feed(m, p, 12.0, 10.0, k * 0.1)
    r = m.reading(int(36 * S), p)
    assert r.consumed_mah == 100 and r.remaining_pct == 90 and r.voltage_mv == 12000 and r.current_ca == 1000


def test_a_low_voltage_must_last_batt_low_timer_but_capacity_triggers_at_once():
    p, m = params(BATT_LOW_VOLT=10.5, BATT_LOW_TIMER=5.0), BatteryMonitor()
    events = []
    for k in range(80):
        feed(m, p, 10.4, 1.0, k * 0.1)
        events.append(m.check(int(k * 0.1 * S), True, p))
    fired = [i for i, e in enumerate(events) if e is not None]
    assert fired == [50] and events[50].level == Level.LOW  # 5 s after the first low sample
    p2, m2 = params(BATT_LOW_MAH=900), BatteryMonitor()
    feed(m2, p2, 12.0, 0.0, 0.0)
    feed(m2, p2, 12.0, 360.0, 1.0)  # 100 mAh in one second
    assert m2.check(S, True, p2).level == Level.LOW


def test_critical_is_checked_first_the_level_only_rises_and_never_fires_twice():
    p, m = params(BATT_LOW_MAH=500, BATT_CRT_MAH=200, BATT_FS_CRT_ACT=1), BatteryMonitor()
    feed(m, p, 12.0, 0.0, 0.0)
    feed(m, p, 12.0, 3600.0, 0.9)  # 900 mAh at once: past both levels
    e = m.check(S, True, p)
    assert e.level == Level.CRITICAL and e.action == 1
    assert m.check(S + 1, True, p) is None  # neither again, nor the lower one


def test_the_failsafe_is_only_armed_and_disarming_resets_it():
    p, m = params(BATT_LOW_VOLT=11.0, BATT_LOW_TIMER=0.0), BatteryMonitor()
    feed(m, p, 10.0, 1.0, 0.0)
    assert m.check(0, False, p) is None
    assert m.check(1, True, p).level == Level.LOW
    m.check(2, False, p)
    assert m.level == Level.NONE


def test_a_voltage_only_monitor_has_no_remaining_and_a_nonfinite_sample_is_refused():
    p, m = params(BATT_MONITOR=3), BatteryMonitor()
    feed(m, p, 11.5, 5.0, 0.0)
    m.on_sample(BatterySample(S // 2, math.nan), p)
    r = m.reading(S, p)
    assert r.voltage_mv == 11500 and r.current_ca == -1 and r.remaining_pct == -1
    assert m.reading(5 * S, p).voltage_mv == 0xFFFF  # no sample for 5 s: unknown again


def test_the_sitl_pack_sags_with_load_and_its_pins_read_back_through_the_default_calibration():
    pack = BatteryModel(capacity_mah=2200, cells=3, resistance_ohm=0.05, avionics_a=0.4)
    pack.step(0.0, 0.0)
    full = pack.voltage_v
    pack.step(1.0, 20.0)
    assert full == pytest.approx(3 * 4.2 - 0.4 * 0.05) and pack.voltage_v < full - 1.0
    pin_v, pin_a = pack.pins()
    assert pin_v * POWER_MODULE_VOLT_MULT == pytest.approx(pack.voltage_v)
    assert pin_a * POWER_MODULE_AMP_PERVLT == pytest.approx(20.4)
    assert cell_ocv(0.5) == pytest.approx(3.82) and cell_ocv(-1) == 3.27


def test_the_bus_carries_a_battery_record_between_the_mnav_bytes_and_the_truth():
    truth = tuple(float(i) for i in range(12))
    env = Envelope(1, 0, b"MNAV" + BATTERY.pack(1.1, 0.5) + TRUTH.pack(*truth), FLAG_BATTERY | FLAG_TRUTH)
    mnav, battery, back = split_records(env)
    assert (mnav, battery, back) == (b"MNAV", (1.1, 0.5), truth)


def test_the_linux_adc_battery_reads_both_channels_at_10_hz(tmp_path):
    for ch, raw in ((4, 600), (5, 200)):
        (tmp_path / f"in_voltage{ch}_raw").write_text(str(raw))
        (tmp_path / f"in_voltage{ch}_scale").write_text("2.0")
    clock = SteppedClock()
    adc = AdcBattery(str(tmp_path), 4, 5, clock)
    adc.poll()
    assert adc.read() == BatterySample(0, 1.2, 0.4)
    clock.advance(0.05)
    adc.poll()
    assert adc.read() is None  # not yet 100 ms
    with pytest.raises(AdcError, match="in_voltage9_scale not found"):
        AdcBattery(str(tmp_path), 9, None, clock)


def test_battery_status_and_sys_status_carry_the_reading(tmp_path):
    h = Harness({"params": {"set": {"BATT_MONITOR": 4, "BATT_CAPACITY": 2200}}}, battery=True)
    gcs = GroundStation.attach(h.daemon.adapter)
    try:
        h.world.battery = (11.7, 6.0)
        h.run(3.0)
        status = [m for m in gcs.pump() if m.get_type() == "BATTERY_STATUS"][-1]
        assert status.voltages[0] == pytest.approx(11700, abs=2) and status.current_battery == pytest.approx(600, abs=1)
        assert 0 < status.current_consumed <= 6 and status.battery_remaining == 99
        sys_status = gcs.take("SYS_STATUS")[-1]
        assert sys_status.voltage_battery == status.voltages[0]
    finally:
        h.close()


def test_a_low_battery_in_flight_turns_for_home(tmp_path):
    h = Harness(
        {"params": {"set": {"BATT_MONITOR": 4, "BATT_LOW_VOLT": 10.5, "BATT_LOW_TIMER": 2.0, "BATT_FS_LOW_ACT": 1}}},
        battery=True,
    )
    try:
        h.world.battery = (11.5, 6.0)
        h.run(3.0)
        assert h.vehicle.mode == Mode.AUTO
        h.world.battery = (10.3, 6.0)
        h.run(1.5)
        assert h.vehicle.mode == Mode.AUTO  # not yet BATT_LOW_TIMER
        h.run(1.0)
        assert h.vehicle.mode == Mode.RTL
        assert any("Battery low: 10.30 V" in e for e in h.events)
    finally:
        h.close()


def test_a_monitor_without_data_fails_the_prearm_checks():
    h = Harness({"vehicle": {"auto_arm": False}, "params": {"set": {"BATT_MONITOR": 4}}}, battery=True)
    try:
        h.run(3.0)
        ok, text = h.vehicle.arm()
        assert not ok and "battery monitor has no data" in text
    finally:
        h.close()


# --- arming checks, threshold pairs and a silent monitor -----------------------------------------
def test_a_flat_battery_refuses_to_arm_and_names_the_voltage():
    h = Harness(
        {"vehicle": {"auto_arm": False}, "params": {"set": {"BATT_MONITOR": 4, "BATT_CRT_VOLT": 10.0}}}, battery=True
    )
    try:
        h.world.battery = (9.6, 1.0)
        h.run(3.0)
        ok, text = h.vehicle.arm()
        assert not ok and "battery 9.60 V below critical voltage 10.00 V (BATT_CRT_VOLT)" in text
        h.world.battery = (12.4, 1.0)
        h.run(0.5)
        assert h.vehicle.arm() == (True, "armed")
    finally:
        h.close()


@pytest.mark.parametrize(
    ("values", "volts", "used_mah", "problem"),
    [
        ({"BATT_ARM_VOLT": 11.1}, 11.0, 0, "below arming voltage 11.10 V (BATT_ARM_VOLT)"),
        ({"BATT_LOW_VOLT": 11.5}, 11.0, 0, "below low voltage 11.50 V (BATT_LOW_VOLT)"),
        ({"BATT_ARM_MAH": 600}, 12.0, 500, "500 mAh left, below arming capacity 600"),
        ({"BATT_LOW_MAH": 500}, 12.0, 500, "500 mAh left, at low capacity 500 (BATT_LOW_MAH)"),
        ({"BATT_CRT_MAH": 300, "BATT_LOW_MAH": 400}, 12.0, 750, "at critical capacity 300 (BATT_CRT_MAH)"),
    ],
    ids=["arm-volt", "low-volt", "arm-mah", "low-mah", "critical-mah"],
)
def test_the_battery_arming_checks_are_ardupilots(values, volts, used_mah, problem):
    p, m = params(**values), BatteryMonitor()
    feed(m, p, volts, 0.0, 0.0)
    feed(m, p, volts, used_mah * 3.6, 1.0)  # used_mah in one second
    assert any(problem in text for text in m.arming_failures(S, p)), m.arming_failures(S, p)
    assert m.arming_failures(5 * S, p) == ["battery monitor has no data"]
    assert BatteryMonitor().arming_failures(S, params(BATT_MONITOR=0)) == []


@pytest.mark.parametrize(
    ("low", "critical"), [("BATT_LOW_VOLT", "BATT_CRT_VOLT"), ("BATT_LOW_MAH", "BATT_CRT_MAH")], ids=["volt", "mah"]
)
def test_a_critical_threshold_above_its_low_one_is_refused(low, critical):
    p = all_params()
    p.set(critical, 10.0)  # the low threshold off: critical alone is allowed
    p.set(low, 10.0)
    with pytest.raises(ParamError, match=f"{critical} 10 must stay below {low} 9"):
        p.set(low, 9.0)
    with pytest.raises(ParamError, match=f"{critical} 11 must stay below {low} 10"):
        p.set(critical, 11.0)
    assert (p[low], p[critical]) == (10.0, 10.0)
    p.set(low, 0.0)  # switched off again
    p.set(critical, 11.0)


def test_a_monitor_that_falls_silent_in_flight_is_reported_and_unhealthy():
    h = Harness({"params": {"set": {"BATT_MONITOR": 4}}}, battery=True)
    gcs = GroundStation.attach(h.daemon.adapter)
    try:
        h.world.battery = (11.7, 6.0)
        h.run(3.0)
        bit = mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
        status = gcs.take("SYS_STATUS")[-1]
        assert status.onboard_control_sensors_present & bit and status.onboard_control_sensors_health & bit
        h.world.battery = None
        h.run(4.0)
        assert "Battery monitor failed: no data for 3 s" in h.events
        assert any("Battery monitor failed" in m.text for m in gcs.take("STATUSTEXT"))
        status = gcs.take("SYS_STATUS")[-1]
        assert status.onboard_control_sensors_present & bit and not status.onboard_control_sensors_health & bit
        h.world.battery = (11.7, 6.0)
        h.run(1.0)
        assert "Battery monitor: data again" in h.events
        assert h.events.count("Battery monitor failed: no data for 3 s") == 1
    finally:
        h.close()
