"""Commands (COMMAND_LONG and COMMAND_INT): one table, command id -> handler.

A handler gets the request (its channel, seven parameters, frame, sender) and returns an
:class:`Outcome`: the MAV_RESULT, a reason when it is not ACCEPTED (also sent as a
STATUSTEXT), and the messages the command asked for, which follow the COMMAND_ACK. A
command not in the table is answered UNSUPPORTED at once, so a ground station stops asking.
COMMAND_LONG carries no frame: a position in it is relative to home, as ArduPilot reads it,
except DO_SET_HOME's, which is AMSL (``LONG_FRAMES``). A position's frame is checked and its
altitude converted here, where it enters (``autopilot.mission.frame_problem``): a terrain
frame is refused, there is no terrain data.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.link.channel import Channel
from autopilot.link.streams import DEFAULT_RATES_HZ, STREAM_BY_NAME
from autopilot.mission import RELATIVE_FRAMES, alt_above_home, frame_problem
from autopilot.vehicle import Mode
from autopilot.vehicle.arming import FORCE_MAGIC
from autopilot.vehicle.modes import ModeReason
from autopilot.version import banner

if TYPE_CHECKING:
    from autopilot.link.context import LinkContext

__all__ = ["CommandRequest", "Outcome", "COMMANDS", "run_command", "LONG_FRAMES"]

M = mavlink
MIN_INTERVAL_US = 1_000
MAX_INTERVAL_US = 60_000_000
LONG_FRAMES = {M.MAV_CMD_DO_SET_HOME: M.MAV_FRAME_GLOBAL}  # COMMAND_LONG's frame where it is not home-relative


@dataclass(frozen=True, slots=True)
class CommandRequest:
    channel: Channel
    command: int
    p: tuple[float, float, float, float, float, float, float]
    frame: int
    now_us: int


@dataclass
class Outcome:
    result: int
    text: str = ""
    follow: list[Any] = field(default_factory=list)

    @classmethod
    def of(cls, ok: bool, text: str) -> Outcome:
        return cls(M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_DENIED, "" if ok else text)


Handler = Callable[["LinkContext", CommandRequest], Outcome]


def _int(x: float, fallback: int = -1) -> int:
    return int(x) if math.isfinite(x) else fallback


def arm_disarm(core: LinkContext, r: CommandRequest) -> Outcome:
    force = abs(r.p[1] - FORCE_MAGIC) < 0.5 or abs(r.p[1] - 2989) < 0.5
    v = core.vehicle
    return Outcome.of(*(v.arm(force) if r.p[0] > 0.5 else v.disarm(force)))


def do_set_mode(core: LinkContext, r: CommandRequest) -> Outcome:
    if not math.isfinite(r.p[1]):
        return Outcome(M.MAV_RESULT_DENIED, "mode is not a number")
    return Outcome.of(*core.vehicle.set_mode(int(r.p[1])))


def return_to_launch(core: LinkContext, r: CommandRequest) -> Outcome:
    return Outcome.of(*core.vehicle.set_mode(Mode.RTL))


def mission_start(core: LinkContext, r: CommandRequest) -> Outcome:
    return Outcome.of(*core.vehicle.start_mission(_int(r.p[0], 1)))


def do_set_home(core: LinkContext, r: CommandRequest) -> Outcome:
    """param1 = 1, or a position of 0, 0: here (as ArduPilot); else the position in its frame."""
    v = core.vehicle
    if r.p[0] == 1.0 or (r.p[4] == 0.0 and r.p[5] == 0.0):
        return Outcome.of(*v.set_home_here())
    return Outcome.of(*v.set_home(r.p[4], r.p[5], r.p[6], r.frame))


def do_reposition(core: LinkContext, r: CommandRequest) -> Outcome:
    """GLOBAL frames are AMSL, GLOBAL_RELATIVE_ALT relative to home; others refused."""
    problem = frame_problem(r.frame)
    if problem:
        return Outcome(M.MAV_RESULT_DENIED, f"reposition: {problem}")
    return Outcome.of(*core.vehicle.reposition(r.p[4], r.p[5], r.p[6], r.frame in RELATIVE_FRAMES))


def nav_takeoff(core: LinkContext, r: CommandRequest) -> Outcome:
    """TAKEOFF mode climbing to param7 (COMMAND_LONG: above home; COMMAND_INT: in its frame;
    0 or NaN: TKOFF_ALT), as QGroundControl's Takeoff action asks it."""
    v, alt = core.vehicle, r.p[6]
    if math.isnan(alt) or alt == 0.0:
        return Outcome.of(*v.takeoff(None))
    problem = frame_problem(r.frame)
    if problem:
        return Outcome(M.MAV_RESULT_DENIED, f"takeoff: {problem}")
    home = v.nav.home
    if home is None:
        return Outcome(M.MAV_RESULT_DENIED, "takeoff: no position estimate")
    return Outcome.of(*v.takeoff(alt_above_home(r.frame, alt, home.alt0_m)))


def do_go_around(core: LinkContext, r: CommandRequest) -> Outcome:
    """Abort the landing flown; param1 the altitude above home to climb to (0: the landing's)."""
    alt = r.p[0]
    return Outcome.of(*core.vehicle.go_around(alt if math.isfinite(alt) and alt > 0.0 else None))


def do_land_start(core: LinkContext, r: CommandRequest) -> Outcome:
    """Fly the mission from the nearest DO_LAND_START."""
    return Outcome.of(*core.vehicle.start_landing_sequence("landing command", ModeReason.GCS_COMMAND))


def do_change_speed(core: LinkContext, r: CommandRequest) -> Outcome:
    return Outcome.of(*core.vehicle.change_speed(r.p[1]))


def do_fence_enable(core: LinkContext, r: CommandRequest) -> Outcome:
    if r.p[0] not in (0.0, 1.0):
        return Outcome(M.MAV_RESULT_DENIED, f"fence enable {r.p[0]:g}: 0 or 1 (2, floor only, unsupported)")
    return Outcome.of(*core.vehicle.enable_fence(bool(r.p[0])))


def do_send_banner(core: LinkContext, r: CommandRequest) -> Outcome:
    core.statustext(M.MAV_SEVERITY_INFO, banner())
    core.statustext(M.MAV_SEVERITY_INFO, f"{core.vehicle.board.name} board, law {core.vehicle.law}")
    return Outcome(M.MAV_RESULT_ACCEPTED)


def preflight_calibration(core: LinkContext, r: CommandRequest) -> Outcome:
    """Gyro (param1 = 1) and board level (param5 = 2); the other calibrations are refused by name."""
    p = r.p
    if not all(math.isfinite(x) for x in p):
        return Outcome(M.MAV_RESULT_DENIED, "calibration parameters are not numbers")
    gyro, level = round(p[0]) == 1, round(p[4]) == 2
    unbuilt = [
        name
        for name, asked in (
            ("gyro temperature", round(p[0]) not in (0, 1)),
            ("compass", round(p[1]) != 0),
            ("pressure", round(p[2]) != 0),
            ("radio", round(p[3]) != 0),
            ("accel", round(p[4]) not in (0, 2)),
            ("param6", round(p[5]) != 0),
            ("ESC/baro temperature", round(p[6]) != 0),
        )
        if asked
    ]
    if unbuilt:
        return Outcome(M.MAV_RESULT_UNSUPPORTED, f"Calibration of {', '.join(unbuilt)} not built (gyro, level are)")
    if not (gyro or level):
        return Outcome(M.MAV_RESULT_DENIED, "Calibration: none asked")
    ok, text = core.vehicle.calibrate_imu(gyro, level)
    if core.vehicle.armed:  # the vehicle refused before measuring anything
        return Outcome(M.MAV_RESULT_DENIED, text)
    core.params_changed()  # what took is stored as a PARAM_SET would be
    return Outcome(M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_FAILED, text)


def _stream(msg_id: int) -> tuple[str | None, str]:
    cls = mavlink.mavlink_map.get(msg_id)
    if cls is None:
        return None, f"message {msg_id} does not exist"
    if cls.msgname not in STREAM_BY_NAME:
        return None, f"message {cls.msgname} unsupported"
    return cls.msgname, ""


def request_message(core: LinkContext, r: CommandRequest) -> Outcome:
    name, why = _stream(_int(r.p[0]))
    if name is None:
        return Outcome(M.MAV_RESULT_UNSUPPORTED, why)
    msg = STREAM_BY_NAME[name].build(core, r.now_us)
    if msg is None:
        return Outcome(M.MAV_RESULT_TEMPORARILY_REJECTED, f"{name} not available yet")
    return Outcome(M.MAV_RESULT_ACCEPTED, follow=[msg])


def set_message_interval(core: LinkContext, r: CommandRequest) -> Outcome:
    name, why = _stream(_int(r.p[0]))
    if name is None:
        return Outcome(M.MAV_RESULT_UNSUPPORTED, why)
    interval = r.p[1]
    rates = r.channel.rates_hz
    if interval == -1:
        rates[name] = 0.0
    elif interval == 0:
        rates[name] = DEFAULT_RATES_HZ.get(name, 0.0)
    elif not (math.isfinite(interval) and MIN_INTERVAL_US <= interval <= MAX_INTERVAL_US):
        return Outcome(M.MAV_RESULT_DENIED, f"interval {interval:g} us outside 1e3..6e7")
    else:
        rates[name] = 1e6 / interval
    return Outcome(M.MAV_RESULT_ACCEPTED)


def autopilot_capabilities(core: LinkContext, r: CommandRequest) -> Outcome:
    return Outcome(M.MAV_RESULT_ACCEPTED, follow=[STREAM_BY_NAME["AUTOPILOT_VERSION"].build(core, r.now_us)])


def get_home_position(core: LinkContext, r: CommandRequest) -> Outcome:
    msg = STREAM_BY_NAME["HOME_POSITION"].build(core, r.now_us)
    if msg is None:
        return Outcome(M.MAV_RESULT_TEMPORARILY_REJECTED, "no home yet")
    return Outcome(M.MAV_RESULT_ACCEPTED, follow=[msg])


COMMANDS: dict[int, Handler] = {
    M.MAV_CMD_COMPONENT_ARM_DISARM: arm_disarm,
    M.MAV_CMD_DO_SET_MODE: do_set_mode,
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: return_to_launch,
    M.MAV_CMD_MISSION_START: mission_start,
    M.MAV_CMD_DO_SET_HOME: do_set_home,
    M.MAV_CMD_DO_REPOSITION: do_reposition,
    M.MAV_CMD_NAV_TAKEOFF: nav_takeoff,
    M.MAV_CMD_DO_GO_AROUND: do_go_around,
    M.MAV_CMD_DO_LAND_START: do_land_start,
    M.MAV_CMD_DO_CHANGE_SPEED: do_change_speed,
    M.MAV_CMD_DO_FENCE_ENABLE: do_fence_enable,
    M.MAV_CMD_DO_SEND_BANNER: do_send_banner,
    M.MAV_CMD_REQUEST_MESSAGE: request_message,
    M.MAV_CMD_SET_MESSAGE_INTERVAL: set_message_interval,
    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: autopilot_capabilities,
    M.MAV_CMD_GET_HOME_POSITION: get_home_position,
    M.MAV_CMD_PREFLIGHT_CALIBRATION: preflight_calibration,
}


def run_command(core: LinkContext, r: CommandRequest) -> Outcome:
    handler = COMMANDS.get(r.command)
    if handler is None:
        return Outcome(M.MAV_RESULT_UNSUPPORTED, f"command {r.command} unsupported")
    return handler(core, r)
