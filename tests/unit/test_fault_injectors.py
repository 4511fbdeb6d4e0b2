"""Each fault kind's injector: inside its window it changes what the aircraft's avionics get,
outside it passes everything through, and a scenario names only kinds that exist."""

import random

import pytest

from sitl.sim.faults import INJECTORS, Fault, FaultKind, make_injectors
from sitl.sim.scenario import ScenarioError, parse_scenario
from sitl.sim.sensors import GpsReading, ImuReading

IMU = ImuReading(10.0, (0.0, 0.0, -9.81), (0.01, 0.0, 0.0), (0.2, 0.0, 0.4), (25.0, 25.0, 25.0), 100.0, 17.0, 0.0, 0.0)
GPS = GpsReading(10.0, 19.51, -99.13, 100.0, (17.0, 0.0, 0.0), 1000)
PACKET = bytes(range(40)) * 3


def _frame(injector, t_s: float, active: bool, imu=IMU):
    """One frame through every hook: what the avionics and the motor get."""
    imu_out, gps_out = injector.sensors(imu, GPS, t_s, active)
    return (imu_out, gps_out, injector.packet(PACKET, active), injector.rc_lost(active), injector.throttle(0.6, active))


@pytest.mark.parametrize("kind", list(FaultKind))
def test_every_kind_has_an_injector_with_checked_options(kind):
    options = INJECTORS[kind].OPTIONS
    assert all(o.lo <= o.default <= o.hi for o in options.values())


@pytest.mark.parametrize("kind", [k for k in FaultKind if not INJECTORS[k].SILENCES_GCS])
def test_a_fault_changes_the_frame_only_inside_its_window(kind):
    fault = Fault(kind, 5.0, 10.0, {k: o.default for k, o in INJECTORS[kind].OPTIONS.items()})
    if kind is FaultKind.IMU_LOSS:
        fault = Fault(kind, 5.0, 10.0, {"percent": 100.0})
    if kind is FaultKind.BUS_CORRUPTION:
        fault = Fault(kind, 5.0, 10.0, {"rate": 0.5})
    injector = make_injectors([fault], random.Random(1))[0]
    clean = (IMU, GPS, PACKET, False, 0.6)
    assert _frame(injector, 1.0, False) == clean
    # later samples inside the window (a blocked pitot leaks from the window's start on; a
    # frozen IMU repeats the sample from before it)
    later = IMU._replace(t_s=10.5, airspeed_mps=16.0)
    _frame(injector, 6.0, True, imu=later)
    assert _frame(injector, 10.5, True, imu=later) != (later, GPS, PACKET, False, 0.6)


def test_gcs_link_loss_is_the_runners_ground_station_not_the_simulators():
    injector = make_injectors([Fault(FaultKind.GCS_LINK_LOSS, 0.0, 5.0)], random.Random(1))[0]
    assert injector.SILENCES_GCS
    assert _frame(injector, 1.0, True) == (IMU, GPS, PACKET, False, 0.6)


def test_a_delayed_bus_delivers_its_backlog_when_the_window_ends():
    injector = make_injectors(
        [Fault(FaultKind.BUS_DELAY, 0.0, 1.0, {"frames": 2, "reorder": False})], random.Random(1)
    )[0]
    assert [injector.packet(bytes([i]), True) for i in range(4)] == [b"", b"", b"\x00", b"\x01"]
    assert injector.packet(b"\x09", False) == b"\x02\x03\x09"


def test_injectors_run_in_the_kinds_order_whatever_the_files_order():
    faults = [Fault(FaultKind.BUS_DELAY, 0.0, 1.0, {"frames": 1, "reorder": False}), Fault(FaultKind.GPS_LOSS, 0, 1)]
    assert [i.fault.kind for i in make_injectors(faults, random.Random(1))] == [FaultKind.GPS_LOSS, FaultKind.BUS_DELAY]


@pytest.mark.parametrize("kind", ["gps_los", "GPS_LOSS", 3, None])
def test_an_unknown_kind_is_a_scenario_error_naming_the_kinds(kind):
    data = {
        "start": {"lat_deg": 19.5, "lon_deg": -99.1},
        "path": {"type": "line", "bearing_deg": 0.0, "length_m": 1000.0},
        "faults": [{"kind": kind, "start_s": 1.0, "duration_s": 1.0}],
    }
    with pytest.raises(ScenarioError, match="unknown; expected one of gps_loss|sensor_freeze"):
        parse_scenario(data, "t.toml", "t")
