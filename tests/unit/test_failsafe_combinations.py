"""Two failsafes at once, in process: each row acts on the mode the rows before it left, and a
row that ends gives back its mode only while its own action still holds."""

from __future__ import annotations

import pytest

from autopilot.vehicle import Mode
from tests.fakes import Harness

DR_S, GCS_TMO_S = 2.01, 1.0  # off the 20 ms navigate grid: both limits fall inside one cycle


def flying_with_a_gcs() -> Harness:
    h = Harness({"params": {"set": {"FS_GPS_DR_S": DR_S, "FS_LONG_TMO": GCS_TMO_S}}})
    h.run(3.0)
    h.vehicle.gcs_heartbeat(h.now_us)
    assert h.vehicle.mode == Mode.AUTO
    return h


def run_with_the_gcs_until(h: Harness, done, seconds: float) -> bool:
    """Fly with the GCS heartbeating every cycle until ``done()``."""
    for _ in range(round(seconds / 0.01)):
        h.vehicle.gcs_heartbeat(h.now_us)
        h.run(0.01)
        if done():
            return True
    return False


def gps_lost_at_us(h: Harness) -> int:
    return next(t for t, _, text in h.vehicle.event_log if text == "GPS lost: dead reckoning")


def test_gcs_loss_and_the_dead_reckoning_timer_in_one_cycle_end_in_rtl_and_stay():
    h = flying_with_a_gcs()
    try:
        v = h.vehicle
        h.world.gps = False
        assert run_with_the_gcs_until(h, lambda: v.failsafes.is_active("gps"), 5.0)
        last_heartbeat_us = gps_lost_at_us(h) + round((DR_S - GCS_TMO_S) * 1e6)
        assert run_with_the_gcs_until(h, lambda: h.now_us >= last_heartbeat_us, 3.0)
        v.gcs_heartbeat(h.now_us)  # the GCS goes silent now: both limits fall in the same cycle
        assert h.run_until(lambda: v.failsafes.is_active("gcs"), 3.0)
        assert v.failsafes.is_active("gps_dead_reckoning"), "not the same cycle"
        assert v.mode == Mode.RTL
        h.world.gps = True
        h.run(2.0)
        assert "GPS failsafe cleared" in h.events
        assert v.mode == Mode.RTL, "the GPS failsafe's end undid the GCS failsafe"
    finally:
        h.close()


@pytest.mark.parametrize("gcs_first", [True, False], ids=["gcs-then-gps", "gps-then-gcs"])
def test_gcs_loss_and_the_dead_reckoning_timer_in_either_order_end_in_rtl(gcs_first):
    h = flying_with_a_gcs()
    try:
        v = h.vehicle
        if gcs_first:
            assert h.run_until(lambda: v.failsafes.is_active("gcs"), 3.0)
            h.world.gps = False
            assert h.run_until(lambda: v.failsafes.is_active("gps_dead_reckoning"), 5.0)
        else:
            h.world.gps = False
            assert run_with_the_gcs_until(h, lambda: v.failsafes.is_active("gps_dead_reckoning"), 5.0)
            assert v.mode == Mode.LOITER
            assert h.run_until(lambda: v.failsafes.is_active("gcs"), 3.0)
        assert v.mode == Mode.RTL
        h.world.gps = True
        h.run(2.0)
        assert v.mode == Mode.RTL
    finally:
        h.close()


def test_the_dead_reckoning_failsafe_gives_back_auto_only_from_its_own_loiter():
    h = flying_with_a_gcs()
    try:
        v = h.vehicle
        v.params.set("FS_GCS_ENABL", 0)
        h.world.gps = False
        assert h.run_until(lambda: v.failsafes.is_active("gps_dead_reckoning"), 5.0)
        assert v.mode == Mode.LOITER
        assert v.set_mode(Mode.LOITER)[0]  # the ground station chooses the loiter
        h.world.gps = True
        h.run(2.0)
        assert "GPS failsafe cleared" in h.events and v.mode == Mode.LOITER
    finally:
        h.close()
