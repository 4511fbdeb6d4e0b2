"""What a fence breach does over time, in process: the action is taken again while the breach
lasts, the pilot may take over until the backup fence, and disabling the fence gives back only
a mode the fence chose (whatever a battery failsafe or a re-upload did meanwhile)."""

from __future__ import annotations

import pytest

from autopilot.estimation.geodesy import LocalFrame
from autopilot.mission import Cmd, Frame, Mission, MissionItem
from autopilot.vehicle import Mode
from autopilot.vehicle.fence import FenceCmd
from autopilot.vehicle.modes import ModeReason
from tests.fakes import HOME, Harness

FRAME = LocalFrame(*HOME)
BOX_HALF_M = 150.0  # a 300 m box around home


def box(half_m: float = BOX_HALF_M) -> list[MissionItem]:
    corners = [(half_m, -half_m), (half_m, half_m), (-half_m, half_m), (-half_m, -half_m)]
    items = []
    for seq, (n, e) in enumerate(corners):
        lat, lon, _ = FRAME.to_lla(n, e, 0.0)
        items.append(
            MissionItem(
                seq, FenceCmd.POLYGON_INCLUSION, Frame.GLOBAL_INT, 4.0, lat_e7=round(lat * 1e7), lon_e7=round(lon * 1e7)
            )
        )
    return items


def fenced(params: dict | None = None, battery: bool = False) -> Harness:
    h = Harness({"params": {"set": params or {}}}, battery=battery)
    h.run(2.0)
    h.vehicle.load_fence(box())
    assert h.vehicle.enable_fence(True)[0]
    h.run(0.5)
    assert not h.vehicle.fence.breached and h.vehicle.mode == Mode.AUTO
    return h


def breach(h: Harness, north_m: float = BOX_HALF_M + 50.0) -> None:
    h.world.north_m = north_m
    h.run(0.5)
    assert h.vehicle.fence.breached


@pytest.mark.parametrize("action", [1, 6], ids=["rtl", "guided"])
def test_a_mode_change_during_a_breach_is_undone_at_the_next_check(action):
    h = fenced({"FENCE_ACTION": action})
    try:
        v = h.vehicle
        breach(h)
        taken = Mode.RTL if action == 1 else Mode.GUIDED
        assert v.mode == taken and v.modes.reason == ModeReason.FENCE_BREACHED
        for mode in (Mode.AUTO, Mode.LOITER):
            assert v.set_mode(mode)[0]
            h.run(0.4)  # one check at 3 Hz
            assert v.mode == taken, f"still {v.mode.name} outside the fence after switching to {mode.name}"
        assert v.fence.breach_count == 1  # the same breach, acted on again
    finally:
        h.close()


def test_a_switch_to_auto_after_the_fence_rtl_does_not_fly_the_mission_out_of_the_fence():
    h = fenced()
    try:
        v = h.vehicle
        far_lat, far_lon, _ = FRAME.to_lla(3000.0, 0.0, 0.0)
        home = MissionItem(
            0, Cmd.NAV_WAYPOINT, Frame.GLOBAL_INT, lat_e7=round(HOME[0] * 1e7), lon_e7=round(HOME[1] * 1e7)
        )
        out = MissionItem(
            1,
            Cmd.NAV_WAYPOINT,
            Frame.GLOBAL_RELATIVE_ALT_INT,
            lat_e7=round(far_lat * 1e7),
            lon_e7=round(far_lon * 1e7),
            alt_m=100.0,
        )
        v.load_mission(Mission.from_items([home, out]))
        assert h.run_until(lambda: v.fence.breached, 60.0)  # AUTO towards the waypoint 3 km north
        h.run(0.5)
        assert v.mode == Mode.RTL
        assert v.set_mode(Mode.AUTO)[0]  # still outside, the mission leg leading away
        farthest = 0.0
        for _ in range(120):
            h.run(0.5)
            farthest = max(farthest, h.world.north_m)
        assert farthest < BOX_HALF_M + 200.0, f"flew {farthest - BOX_HALF_M:.0f} m outside the fence"
        assert v.mode == Mode.RTL
    finally:
        h.close()


def test_the_pilot_may_fly_a_breach_back_by_hand_until_the_backup_fence():
    h = fenced()
    try:
        v = h.vehicle
        breach(h)  # 50 m out: the backup lies 100 m further
        assert v.mode == Mode.RTL
        assert v.set_mode(Mode.FBWA)[0]  # the pilot takes over
        h.run(1.0)
        assert v.mode == Mode.FBWA
        h.world.north_m = BOX_HALF_M + 170.0  # beyond the polygon's backup fence
        h.run(0.4)
        assert v.mode == Mode.RTL and v.fence.breach_count == 2
        assert any("Fence backup breach: boundary" in e for e in h.events)
        assert v.set_mode(Mode.FBWA)[0]
        h.world.north_m = BOX_HALF_M + 200.0  # not yet 100 m past where the backup fired
        h.run(0.4)
        assert v.mode == Mode.FBWA
        h.world.north_m = BOX_HALF_M + 290.0  # the backup moved out and fires again
        h.run(0.4)
        assert v.mode == Mode.RTL and v.fence.breach_count == 3
    finally:
        h.close()


def test_a_failsafe_mode_during_a_breach_is_replaced_by_the_fence_action():
    h = fenced()
    try:
        v = h.vehicle
        breach(h)
        v.set_mode(Mode.LOITER, "gps dead reckoning failsafe", ModeReason.DEADRECKON_FAILSAFE)
        h.run(0.4)
        assert v.mode == Mode.RTL
    finally:
        h.close()


def test_disabling_the_fence_keeps_a_battery_rtl_that_took_over_the_fence_rtl():
    h = fenced(
        {"BATT_MONITOR": 4, "BATT_CRT_VOLT": 10.0, "BATT_FS_CRT_ACT": 1, "BATT_LOW_TIMER": 1.0},
        battery=True,
    )
    try:
        v = h.vehicle
        h.world.battery = (11.5, 5.0)
        h.run(0.5)
        breach(h)
        assert v.mode == Mode.RTL
        h.world.battery = (9.8, 5.0)
        h.run(1.5)
        assert any("Battery critical" in e for e in h.events)
        assert v.modes.reason == ModeReason.BATTERY_FAILSAFE
        assert v.enable_fence(False)[0]  # DO_FENCE_ENABLE 0
        h.run(0.5)
        assert v.mode == Mode.RTL, "disabling the fence cancelled the battery failsafe"
    finally:
        h.close()


def test_disabling_the_fence_after_a_reupload_during_the_breach_returns_to_the_interrupted_mode():
    h = fenced()
    try:
        v = h.vehicle
        breach(h)
        assert v.mode == Mode.RTL
        v.load_fence(box(BOX_HALF_M + 10.0))  # a slightly larger fence, still breached
        h.run(1.0)
        assert v.fence.breached and v.mode == Mode.RTL and v.fence.breach_count == 1
        assert v.enable_fence(False)[0]
        h.run(0.1)
        assert v.mode == Mode.AUTO
    finally:
        h.close()


def test_disabling_the_fence_keeps_a_mode_the_pilot_chose_after_the_breach():
    h = fenced()
    try:
        v = h.vehicle
        breach(h)
        assert v.set_mode(Mode.FBWA)[0]
        assert v.enable_fence(False)[0]
        h.run(0.1)
        assert v.mode == Mode.FBWA
    finally:
        h.close()
