"""Telemetry: one table of every message the vehicle sends on its own or on request.

Each :class:`Stream` names the message, its builder, its default rate and its ArduPilot
stream group (the REQUEST_DATA_STREAM id that sets its rate; None for messages sent only
when asked, such as AUTOPILOT_VERSION). A builder returns the message, or None when the
message exists but has nothing to say yet (HOME_POSITION before the first fix, FENCE_STATUS
with the fence off): a REQUEST_MESSAGE for it is then TEMPORARILY_REJECTED, while a message
absent from this table is UNSUPPORTED. Rates are per channel; SET_MESSAGE_INTERVAL and
REQUEST_DATA_STREAM change them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.vehicle import Mode
from autopilot.version import git_commit, version_triple
from hal.atmosphere import GRAVITY_MPS2, RHO0_KGPM3

if TYPE_CHECKING:
    from autopilot.link.context import LinkContext

__all__ = ["Stream", "STREAMS", "STREAM_BY_NAME", "GROUPS", "DEFAULT_RATES_HZ", "heartbeat", "CAPABILITIES"]

M = mavlink
Builder = Callable[["LinkContext", int], Any]

# MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST, by number: pymavlink 2.4.43, the newest release
# with a wheel for the board (armv7l), does not name it.
PARAM_ENCODE_C_CAST = 0x20000
# What the vehicle can do, as AUTOPILOT_VERSION says it (each bit is true of this firmware).
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_FTP
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    | PARAM_ENCODE_C_CAST
)
UINT16_UNKNOWN = 0xFFFF
INT16_UNKNOWN = 0x7FFF
PREARM_CHECK = 0x10000000  # MAV_SYS_STATUS_PREARM_CHECK: "ready to fly" when healthy


def _i16(x: float) -> int:
    return max(-32768, min(32767, int(round(x))))


def _t_ms(now_us: int) -> int:
    return int(now_us // 1000) & 0xFFFFFFFF


def heartbeat(core: LinkContext, now_us: int) -> Any:
    v = core.vehicle
    mode = v.mode
    base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if v.armed:
        base |= M.MAV_MODE_FLAG_SAFETY_ARMED
    obj = v.modes.current
    if obj is not None and obj.stick:
        base |= M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    if mode != Mode.MANUAL:
        base |= M.MAV_MODE_FLAG_STABILIZE_ENABLED
    if obj is not None and obj.autonomous:
        base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
    if mode == Mode.AUTO:
        base |= M.MAV_MODE_FLAG_AUTO_ENABLED
    if mode == Mode.INITIALISING:
        status = M.MAV_STATE_BOOT
    elif v.in_failsafe:
        status = M.MAV_STATE_CRITICAL
    else:
        status = M.MAV_STATE_ACTIVE if v.is_flying() else M.MAV_STATE_STANDBY  # ArduPlane: flying, not armed
    return M.MAVLink_heartbeat_message(M.MAV_TYPE_FIXED_WING, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base, int(mode), status, 3)


def _sensor_bits(core: LinkContext) -> tuple[int, int, int]:
    v = core.vehicle
    nav, stale = v.nav, v.stale
    faulted = v.recent_fault_tasks(v.nav_t_us)
    bits = {
        M.MAV_SYS_STATUS_SENSOR_3D_GYRO: ("imu", "imu" not in stale),
        M.MAV_SYS_STATUS_SENSOR_3D_ACCEL: ("imu", "imu" not in stale),
        M.MAV_SYS_STATUS_SENSOR_3D_MAG: ("mag", nav.mag_gauss is not None and "imu" not in stale),
        M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE: ("baro", nav.baro_ok and "baro" not in stale),
        M.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE: ("airspeed", nav.airspeed_ok and "airspeed" not in stale),
        M.MAV_SYS_STATUS_SENSOR_GPS: ("gnss", nav.gps_ok),
        M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER: ("rc", not v.failsafes.is_active("rc_short")),
        M.MAV_SYS_STATUS_AHRS: ("imu", nav.attitude_ok and "estimate" not in faulted),
        M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL: ("imu", "control" not in faulted),
        M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION: ("imu", "control" not in faulted),
        M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL: (
            "gnss",
            not v.failsafes.is_active("gps") and "navigate" not in faulted,
        ),
        M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS: ("imu", "output" not in faulted),
        PREARM_CHECK: ("imu", not v.prearm_failures()),
    }
    present = enabled = health = 0
    board_present = set(v.board.sensors_present)
    if v.nav.mag_gauss is not None:
        board_present.add("mag")
    for bit, (needs, healthy) in bits.items():
        if needs in board_present:
            present |= bit
            enabled |= bit
            if healthy:
                health |= bit
    fence = v.fence  # as ArduPilot: present when a limit is configured, healthy unless breached
    if v.fence_configured():
        present |= M.MAV_SYS_STATUS_GEOFENCE
    if fence.enabled:
        enabled |= M.MAV_SYS_STATUS_GEOFENCE
    if not (fence.enabled and fence.breached):
        health |= M.MAV_SYS_STATUS_GEOFENCE
    if v.params["BATT_MONITOR"]:  # a configured monitor, healthy while it reports
        present |= M.MAV_SYS_STATUS_SENSOR_BATTERY
        enabled |= M.MAV_SYS_STATUS_SENSOR_BATTERY
        if v.battery.healthy(v.nav_t_us, v.params):
            health |= M.MAV_SYS_STATUS_SENSOR_BATTERY
    return present, enabled, health


def sys_status(core: LinkContext, now_us: int) -> Any:
    v = core.vehicle
    present, enabled, health = _sensor_bits(core)
    report = core.load_report()
    load = int(min(report.get("load", 0.0), 1.0) * 1000)
    drops = sum(ch.rejected for ch in core.channels) & 0xFFFF
    battery = v.battery_reading()
    # errors_comm: onboard log records dropped (a disk that did not keep up);
    # errors_count1: contained task faults; 2: refused sensor samples; 3: messages whose
    # handler failed; 4: non-finite servo commands replaced by trim
    return M.MAVLink_sys_status_message(
        present,
        enabled,
        health,
        load,
        battery.voltage_mv,
        battery.current_ca,
        battery.remaining_pct,
        drops,
        min(report.get("log_dropped", 0), 0xFFFF),
        min(v.faults_total, 0xFFFF),
        min(v.estimator.rejected_samples, 0xFFFF),
        min(core.handler_errors, 0xFFFF),
        min(v.nonfinite_servo_commands, 0xFFFF),
    )


def battery_status(core: LinkContext, now_us: int) -> Any:
    b = core.vehicle.battery_reading()
    cells = [b.voltage_mv] + [UINT16_UNKNOWN] * 9
    return M.MAVLink_battery_status_message(
        0,
        M.MAV_BATTERY_FUNCTION_ALL,
        M.MAV_BATTERY_TYPE_LIPO,
        INT16_UNKNOWN,
        cells,
        b.current_ca,
        b.consumed_mah,
        -1,
        b.remaining_pct,
        0,
        M.MAV_BATTERY_CHARGE_STATE_UNDEFINED,
        [0, 0, 0, 0],
        0,
        0,
    )


def attitude(core: LinkContext, now_us: int) -> Any:
    nav = core.vehicle.nav
    p, q, r = nav.rates_rads
    return M.MAVLink_attitude_message(_t_ms(now_us), nav.roll_rad, nav.pitch_rad, nav.yaw_rad, p, q, r)


def global_position_int(core: LinkContext, now_us: int) -> Any:
    nav = core.vehicle.nav
    vn, ve, vd = nav.vel_ned_mps
    return M.MAVLink_global_position_int_message(
        _t_ms(now_us),
        int(nav.lat_deg * 1e7),
        int(nav.lon_deg * 1e7),
        int(nav.alt_msl_m * 1000),
        int(nav.alt_rel_m * 1000),
        _i16(vn * 100),
        _i16(ve * 100),
        _i16(vd * 100),
        int(math.degrees(nav.yaw_rad) % 360 * 100),
    )


def vfr_hud(core: LinkContext, now_us: int) -> Any:
    v = core.vehicle
    nav = v.nav
    return M.MAVLink_vfr_hud_message(
        nav.airspeed_mps,
        nav.ground_speed_mps,
        int(math.degrees(nav.yaw_rad) % 360),
        int(round(v.telemetry.surfaces.throttle * 100)),
        nav.alt_msl_m,
        -nav.vel_ned_mps[2],
    )


def gps_raw_int(core: LinkContext, now_us: int) -> Any:
    nav = core.vehicle.nav
    return M.MAVLink_gps_raw_int_message(
        now_us,
        nav.gps_fix_type if nav.gps_ok else 1,
        int(nav.lat_deg * 1e7),
        int(nav.lon_deg * 1e7),
        int(nav.alt_msl_m * 1000),
        UINT16_UNKNOWN,
        UINT16_UNKNOWN,
        int(nav.ground_speed_mps * 100) & 0xFFFF,
        int(math.degrees(nav.course_rad) % 360 * 100),
        min(nav.gps_num_sats, 255),
    )


def nav_controller_output(core: LinkContext, now_us: int) -> Any:
    v = core.vehicle
    nav, g = v.nav, v.telemetry.guidance
    return M.MAVLink_nav_controller_output_message(
        math.degrees(v.demands.roll_rad),
        math.degrees(v.demands.pitch_rad),
        int(math.degrees(nav.course_rad)),
        int(math.degrees(v.telemetry.target_bearing_rad)),
        int(min(v.telemetry.wp_dist_m, 65535)),
        v.demands.alt_rel_m - nav.alt_rel_m,
        v.demands.airspeed_mps - nav.airspeed_mps,
        g.track_error_m if g else 0.0,
    )


def debug_vect(core: LinkContext, now_us: int) -> Any:
    """The paper's path errors, "PATH_ERR": x = e_s (m), y = e_d (m), z = psi~ (rad)."""
    g = core.vehicle.telemetry.guidance
    es, ed, psi = (g.along_error_m, g.track_error_m, g.course_error_rad) if g else (0.0, 0.0, 0.0)
    return M.MAVLink_debug_vect_message(b"PATH_ERR", now_us, es, ed, psi)


def position_target_global_int(core: LinkContext, now_us: int) -> Any:
    """The virtual particle (the law's reference point) as the position target."""
    v = core.vehicle
    where = v.particle_lla()
    lat, lon = where if where is not None else (v.nav.lat_deg, v.nav.lon_deg)
    ignore_all_but_position = 0b0000_1101_1111_1000  # vx..yaw_rate ignored
    return M.MAVLink_position_target_global_int_message(
        _t_ms(now_us),
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        ignore_all_but_position,
        int(lat * 1e7),
        int(lon * 1e7),
        v.demands.alt_rel_m,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    )


def mission_current_seq(core: LinkContext) -> int:
    """The current item, never past the last one (a completed mission names its last item)."""
    v = core.vehicle
    return min(v.mission_current, max(len(v.missions) - 1, 0))


def mission_current(core: LinkContext, now_us: int) -> Any:
    """The current item, the number of items after home (UINT16_MAX without a mission), the
    mission's state and whether the mode flies it (1) or it is suspended (2), as ArduPilot."""
    v = core.vehicle
    runner, auto = v.missions, v.mode == Mode.AUTO
    if not runner.active:
        state = M.MISSION_STATE_NO_MISSION
    elif runner.complete:
        state = M.MISSION_STATE_COMPLETE
    elif not runner.started:
        state = M.MISSION_STATE_NOT_STARTED
    else:
        state = M.MISSION_STATE_ACTIVE if auto else M.MISSION_STATE_PAUSED
    total = len(runner) - 1 if runner.active else UINT16_UNKNOWN
    return M.MAVLink_mission_current_message(mission_current_seq(core), total, state, 1 if auto else 2)


def servo_output_raw(core: LinkContext, now_us: int) -> Any:
    pulses = [int(round(x)) for x in core.vehicle.telemetry.pulses_us] + [0] * 8
    return M.MAVLink_servo_output_raw_message(now_us & 0xFFFFFFFF, 0, *pulses[:8])


def rc_channels(core: LinkContext, now_us: int) -> Any:
    rc = core.vehicle.rc
    received = list(rc.receiver[0]) if rc.receiver else []
    ch = (received + [UINT16_UNKNOWN] * 18)[:18]
    return M.MAVLink_rc_channels_message(_t_ms(now_us), len(received), *ch, 255)


def scaled_pressure(core: LinkContext, now_us: int) -> Any:
    nav = core.vehicle.nav
    q_hpa = 0.5 * RHO0_KGPM3 * nav.airspeed_mps**2 / 100.0
    return M.MAVLink_scaled_pressure_message(_t_ms(now_us), nav.pressure_pa / 100.0, q_hpa, int(nav.temp_c * 100))


def _imu_fields(core: LinkContext) -> tuple[int, ...]:
    nav = core.vehicle.nav
    ax, ay, az = (_i16(a / GRAVITY_MPS2 * 1000) for a in nav.accel_mps2)
    gx, gy, gz = (_i16(w * 1000) for w in nav.rates_rads)
    mx, my, mz = (_i16(m * 1000) for m in (nav.mag_gauss or (0.0, 0.0, 0.0)))
    return ax, ay, az, gx, gy, gz, mx, my, mz


def raw_imu(core: LinkContext, now_us: int) -> Any:
    return M.MAVLink_raw_imu_message(now_us, *_imu_fields(core))


def scaled_imu(core: LinkContext, now_us: int) -> Any:
    return M.MAVLink_scaled_imu_message(_t_ms(now_us), *_imu_fields(core))


def home_position(core: LinkContext, now_us: int) -> Any:
    home = core.vehicle.nav.home
    if home is None:
        return None
    return M.MAVLink_home_position_message(
        int(home.lat0_deg * 1e7),
        int(home.lon0_deg * 1e7),
        int(home.alt0_m * 1000),
        0,
        0,
        0,
        [1, 0, 0, 0],
        0,
        0,
        0,
        now_us,
    )


def extended_sys_state(core: LinkContext, now_us: int) -> Any:
    v = core.vehicle
    obj = v.modes.current
    if not v.is_flying():
        landed = M.MAV_LANDED_STATE_ON_GROUND
    elif obj is not None and obj.taking_off:
        landed = M.MAV_LANDED_STATE_TAKEOFF
    elif obj is not None and obj.current_landing() is not None:
        landed = M.MAV_LANDED_STATE_LANDING
    else:
        landed = M.MAV_LANDED_STATE_IN_AIR
    return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, landed)


def wind(core: LinkContext, now_us: int) -> Any:
    nav = core.vehicle.nav
    wn, we = nav.wind_ne_mps
    from_deg = math.degrees(math.atan2(-we, -wn)) % 360 if wn or we else 0.0
    return M.MAVLink_wind_message(from_deg, math.hypot(wn, we), 0.0)


def fence_status(core: LinkContext, now_us: int) -> Any:
    fence = core.vehicle.fence
    if not fence.enabled:
        return None
    return M.MAVLink_fence_status_message(
        int(fence.breached), min(fence.breach_count, 0xFFFF), fence.breach_type, fence.breach_time_ms, 0
    )


def system_time(core: LinkContext, now_us: int) -> Any:
    return M.MAVLink_system_time_message(int(time.time() * 1e6), _t_ms(now_us))


def autopilot_version(core: LinkContext, now_us: int) -> Any:
    major, minor, patch = version_triple()
    sw_version = major << 24 | minor << 16 | patch << 8 | M.FIRMWARE_VERSION_TYPE_DEV
    commit = git_commit()[:8].encode().ljust(8, b"0")
    uid = core.system_id
    return M.MAVLink_autopilot_version_message(
        CAPABILITIES, sw_version, 0, 0, 0, commit, b"\0" * 8, b"\0" * 8, 0, 0, uid, b"\0" * 18
    )


@dataclass(frozen=True, slots=True)
class Stream:
    name: str
    build: Builder
    default_hz: float
    group: int | None


STREAMS = (
    Stream("RAW_IMU", raw_imu, 1, M.MAV_DATA_STREAM_RAW_SENSORS),
    Stream("SCALED_IMU", scaled_imu, 0, M.MAV_DATA_STREAM_RAW_SENSORS),
    Stream("SCALED_PRESSURE", scaled_pressure, 1, M.MAV_DATA_STREAM_RAW_SENSORS),
    Stream("SYS_STATUS", sys_status, 1, M.MAV_DATA_STREAM_EXTENDED_STATUS),
    Stream("GPS_RAW_INT", gps_raw_int, 2, M.MAV_DATA_STREAM_EXTENDED_STATUS),
    Stream("NAV_CONTROLLER_OUTPUT", nav_controller_output, 2, M.MAV_DATA_STREAM_EXTENDED_STATUS),
    Stream("POSITION_TARGET_GLOBAL_INT", position_target_global_int, 2, M.MAV_DATA_STREAM_EXTENDED_STATUS),
    Stream("DEBUG_VECT", debug_vect, 0, M.MAV_DATA_STREAM_EXTRA1),
    Stream("MISSION_CURRENT", mission_current, 1, M.MAV_DATA_STREAM_EXTENDED_STATUS),
    Stream("FENCE_STATUS", fence_status, 1, M.MAV_DATA_STREAM_EXTENDED_STATUS),
    Stream("SERVO_OUTPUT_RAW", servo_output_raw, 2, M.MAV_DATA_STREAM_RC_CHANNELS),
    Stream("RC_CHANNELS", rc_channels, 2, M.MAV_DATA_STREAM_RC_CHANNELS),
    Stream("GLOBAL_POSITION_INT", global_position_int, 4, M.MAV_DATA_STREAM_POSITION),
    Stream("ATTITUDE", attitude, 10, M.MAV_DATA_STREAM_EXTRA1),
    Stream("VFR_HUD", vfr_hud, 4, M.MAV_DATA_STREAM_EXTRA2),
    Stream("SYSTEM_TIME", system_time, 0, M.MAV_DATA_STREAM_EXTRA3),
    Stream("WIND", wind, 1, M.MAV_DATA_STREAM_EXTRA3),
    Stream("BATTERY_STATUS", battery_status, 1, M.MAV_DATA_STREAM_EXTRA3),
    Stream("EXTENDED_SYS_STATE", extended_sys_state, 1, M.MAV_DATA_STREAM_EXTRA3),
    Stream("HOME_POSITION", home_position, 1, None),
    Stream("AUTOPILOT_VERSION", autopilot_version, 0, None),
    Stream("HEARTBEAT", heartbeat, 0, None),
)
STREAM_BY_NAME = {s.name: s for s in STREAMS}
GROUPS: dict[int, tuple[str, ...]] = {
    group: tuple(s.name for s in STREAMS if s.group == group)
    for group in {s.group for s in STREAMS}
    if group is not None
}
DEFAULT_RATES_HZ = {s.name: float(s.default_hz) for s in STREAMS if s.default_hz > 0}
