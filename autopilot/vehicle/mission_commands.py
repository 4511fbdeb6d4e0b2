"""The mission's DO items, as ArduPlane's ``start_command`` runs them.

``run_do`` runs one DO item (the runner calls it when the item's turn comes: right after the
NAV item before it starts, past any CONDITION that holds it) and returns None, or why the
vehicle cannot run it; the caller then says "Skipping invalid cmd #N", as ArduPlane does,
and the mission goes on. Markers (DO_LAND_START, DO_GO_AROUND, JUMP_TAG) do nothing when
reached: the landing, the go-around and DO_JUMP_TAG look for them.

DO_CHANGE_SPEED reads its three parameters as ArduPlane: p1 the speed type (0 airspeed, 1
ground speed), p2 the speed (m/s; -2 back to the default: TRIM_ARSPD, or no minimum ground
speed; -1 or 0 no change), p3 the throttle in percent (> 0: the cruise throttle TRIM_THR;
-1 or 0 no change). An airspeed outside ARSPD_MIN..ARSPD_MAX is not run (ArduPlane refuses
it too). The servo and relay items act on the board's outputs (``outputs.AuxOutputs``),
the camera items on the camera (``camera.Camera``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from autopilot.mission import Cmd, MissionItem
from autopilot.params import ParamError

if TYPE_CHECKING:
    from autopilot.vehicle.core import Vehicle

__all__ = ["run_do", "MARKERS"]

MARKERS = {Cmd.DO_LAND_START, Cmd.DO_GO_AROUND, Cmd.JUMP_TAG}
SPEED_DEFAULT = -2.0


def run_do(v: Vehicle, item: MissionItem) -> str | None:
    c = item.command
    if c in MARKERS:
        return None
    if c == Cmd.DO_CHANGE_SPEED:
        return _change_speed(v, item)
    if c == Cmd.DO_FENCE_ENABLE:
        if item.param1 == 2.0:
            return "no fence floor of its own to disable"
        ok, text = v.enable_fence(item.param1 == 1.0)
        return None if ok else text
    if c == Cmd.DO_SET_HOME:
        ok, text = (
            v.set_home_here() if item.param1 == 1.0 else v.set_home(item.lat_deg, item.lon_deg, item.alt_m, item.frame)
        )
        return None if ok else text
    if c == Cmd.DO_SET_RESUME_REPEAT_DIST:
        v.missions.repeat_dist_m = item.param1  # rewound on resuming (``MissionRunner.rewind``)
        return None
    out, now_us = v.outputs, v.nav_t_us
    if c == Cmd.DO_SET_SERVO:
        return out.set_servo(int(item.param1), item.param2)
    if c == Cmd.DO_REPEAT_SERVO:
        return out.repeat_servo(int(item.param1), item.param2, int(item.param3), item.param4, now_us)
    if c == Cmd.DO_SET_RELAY:
        return out.set_relay(int(item.param1), int(item.param2))
    if c == Cmd.DO_REPEAT_RELAY:
        return out.repeat_relay(int(item.param1), int(item.param2), item.param3, now_us)
    cam, nav = v.camera, v.nav
    if c == Cmd.DO_SET_CAM_TRIGG_DIST:
        return cam.set_trigger_distance(item.param1, item.param3 == 1.0, nav, now_us)
    if c == Cmd.DO_DIGICAM_CONTROL:
        if item.lat_e7 == 0:  # p5, the shoot command: nothing asked
            return None
        why = cam.problem()
        if why is None:
            cam.shoot(nav, now_us)
        return why
    if c == Cmd.IMAGE_START_CAPTURE:
        return cam.start_capture(item.param2, int(item.param3), nav, now_us)
    if c == Cmd.IMAGE_STOP_CAPTURE:
        cam.stop_capture()
        return None
    return f"{c} cannot run here"


def _change_speed(v: Vehicle, item: MissionItem) -> str | None:
    p = v.params
    kind, speed, throttle = item.param1, item.param2, item.param3
    if speed > 0:
        if kind == 0.0:
            if not p["ARSPD_MIN"] <= speed <= p["ARSPD_MAX"]:
                return f"airspeed {speed:g} m/s outside ARSPD_MIN..ARSPD_MAX"
            v.airspeed_target = speed
        else:
            v.min_groundspeed_mps = speed
    elif speed == SPEED_DEFAULT:
        if kind == 0.0:
            v.airspeed_target = p["TRIM_ARSPD"]
        else:
            v.min_groundspeed_mps = 0.0
    if throttle > 0:
        try:
            p.set("TRIM_THR", throttle / 100.0)
        except ParamError as err:
            return str(err)
    return None
