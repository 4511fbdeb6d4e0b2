"""The onboard DataFlash log: numbered ``.bin`` files, kept as ArduPilot keeps them.

Theory of operation
-------------------
``BinLog.write`` runs every loop cycle and ``write_slow`` at SLOW_HZ. They sample the vehicle
into records (``dataflash``) at ArduPlane's default rates: the fast attitude and IMU every
cycle (the loop's rate), the tuning and navigation records at SLOW_HZ, GPS at each new fix, PM at PM_HZ; MSG (every
STATUSTEXT), MODE, EV, ERR and PARM when they happen, CAM for each photo the camera took. Records go to an
:class:`~autopilot.io_worker.Appender`, which the IO worker writes: the loop only packs bytes.
A buffer holding BUFFER_BYTES not yet written drops the newest records and counts them
(``records_dropped``, in PM's LogDrop and in SYS_STATUS's drop count); a failed write (a full
disk) stops the log, says so in a STATUSTEXT, and the loop goes on. The buffer is handed
over every FLUSH_US by the 10 Hz task (in the cycle the onboard CSV's 10 Hz task hands its
own over: one wake of the worker a second, not two), so a kill loses at most that much and
the file ends at a record boundary or inside one record, which readers skip.

Files: the log folder holds ``00000001.BIN`` ... and ``LASTLOG.TXT`` (the newest number). A
log starts when logging becomes active: at arming, or at start with LOG_DISARMED. Each
starts with the FMT/UNIT/MULT/FMTU preamble, the firmware MSG ("ArduPlane", so readers pick
plane mode names), every parameter, the origin, the mission (CMD), fence and rally points
and the mode. With LOG_FILE_DSRMROT a disarm closes the log (the next arming starts a new
one). The worker numbers a new log and removes the oldest ones beyond LOG_MAX_FILES or while
less than LOG_FILE_MB_FREE is free.

GPS records carry GPS week and milliseconds: the board's GPS time where it gives one is not
in the estimator's state, so the week and milliseconds are the host's clock at the log's
start plus the board clock since (in lockstep, simulated time).
"""

from __future__ import annotations

import math
import shutil
import time
from pathlib import Path
from typing import TYPE_CHECKING

from autopilot.io_worker import Appender, IoWorker
from autopilot.logger import dataflash as df
from autopilot.vehicle.modes import Severity

if TYPE_CHECKING:
    from autopilot.vehicle import Vehicle

__all__ = ["BinLog", "LASTLOG", "log_name", "SLOW_HZ", "BUFFER_BYTES"]


LASTLOG = "LASTLOG.TXT"
SLOW_HZ = 10.0  # CTUN, NTUN, TECS, RCIN, RCOU, AETR, BARO, ARSP, POS, BAT, LYAP (ArduPlane's 10 Hz group)
PM_HZ = 1.0
FLUSH_US = 1_000_000  # a kill loses at most this much of the log
BUFFER_BYTES = 1024 * 1024  # records waiting for the disk; newer ones are dropped beyond
GPS_EPOCH_UNIX_S = 315_964_800  # 1980-01-06
GPS_LEAP_S = 18
WEEK_S = 604_800
EV_ARMED, EV_DISARMED = 10, 11  # ArduPilot's LogEvent
# failsafe -> ArduPilot's LogErrorSubsystem (and the code on entry; 0 = resolved on exit)
ERR_SUBSYS = {
    "rc_short": (5, 1), "rc_long": (5, 1), "gcs": (8, 1), "gps": (7, 1), "gps_glitch": (11, 2),
    "gps_dead_reckoning": (31, 1), "baro": (18, 4), "baro_glitch": (18, 4), "stale_baro": (18, 4),
    "airspeed": (26, 1), "stale_airspeed": (26, 1), "imu": (26, 1), "stale_imu": (26, 1),
    "internal_fault": (30, 1),
}  # fmt: skip
_B = df.BY_NAME


def log_name(number: int) -> str:
    return f"{number:08d}.BIN"


def _numbers(folder: Path) -> list[int]:
    return sorted(int(p.stem) for p in folder.glob("*.BIN") if p.stem.isdigit())


def _cd(rad: float) -> int:
    return df.scaled("c", math.degrees(rad))


def _cd_heading(rad: float) -> int:
    return df.scaled("C", math.degrees(rad) % 360.0)


def _centi(value: float) -> int:
    """An int16 in hundredths (AETR's -4500..4500 for a surface at full throw)."""
    return df.scaled("c", value)


def _e7(deg: float) -> int:
    return df.scaled("L", deg)


def _pwm(values) -> tuple[int, ...]:
    out = [min(max(int(v), 0), 65535) if v == v else 0 for v in tuple(values)[:14]]
    return tuple(out + [0] * (14 - len(out)))


class BinLog:
    """The vehicle's DataFlash log in ``folder`` (see the module's docstring)."""

    def __init__(self, folder: Path, vehicle: Vehicle, io: IoWorker, loop_hz: float) -> None:
        folder.mkdir(parents=True, exist_ok=True)  # at start, before the loop runs
        self.folder = folder
        self.vehicle = vehicle
        self.io = io
        self.file: Appender | None = None
        self.number = _next_number(folder) - 1  # read at start: the loop never touches the disk
        self.records_dropped = 0
        self.bytes_logged = 0
        self.stopped = ""  # why logging stopped (a failed write); "" while it may log
        self.period_us = int(1e6 / loop_hz)
        self._flushed_us = 0
        self._pm_us = 0
        self._pm = [0, 0, 0, 0]  # cycles, long cycles, longest gap (us), records dropped at the last PM
        self._last_us: int | None = None
        self._last_gps_us = -1
        self._mode = -1
        self._photos_logged = 0  # the image index of the last CAM record
        self._armed = vehicle.armed
        self._failsafes: frozenset[str] = frozenset()
        self._logged_items: tuple = ()
        self._last_event: tuple | None = vehicle.event_log[-1] if vehicle.event_log else None
        self._wall0_s = time.time()  # the GPS week and milliseconds' anchor (the module's docstring)
        self._t0_us: int | None = None
        vehicle.params.subscribe(self._on_param)

    # --- the loop's side ------------------------------------------------------------------
    @property
    def logging(self) -> bool:
        return self.file is not None and not self.stopped

    def _messages(self) -> None:
        """MSG for every STATUSTEXT said since the last cycle (the newest of the vehicle's
        event log is remembered by identity: O(1) in a cycle that said nothing)."""
        events = self.vehicle.event_log
        if not events or events[-1] is self._last_event:
            return
        new = []
        for event in reversed(events):
            if event is self._last_event:
                break
            new.append(event)
        self._last_event = events[-1]
        if self.logging:
            for t_us, _severity, text in reversed(new):
                self._put(_B["MSG"].pack(t_us, df.text(text)))

    def write(self, now_us: int) -> None:
        v = self.vehicle
        if self._t0_us is None:
            self._t0_us = now_us
        self._timing(now_us)
        if v.armed != self._armed:
            self._armed = v.armed
            if self.logging:
                self._put(_B["EV"].pack(now_us, EV_ARMED if v.armed else EV_DISARMED))
            if not v.armed and v.params["LOG_FILE_DSRMROT"] and self.file is not None:
                self.file.close()
                self.file = None
        if self.stopped or not (v.armed or v.params["LOG_DISARMED"]):
            return
        if self.file is None:
            self._start(now_us)
        file = self.file
        assert file is not None
        if file.error is not None:
            self._stop(f"Logging stopped: {file.error.strerror or file.error}")
            return
        self._messages()
        self._fast(now_us)
        if v.nav.last_gps_us != self._last_gps_us:
            self._last_gps_us = v.nav.last_gps_us
            self._gps(now_us)
        if now_us - self._pm_us >= 1e6 / PM_HZ:
            self._pm_us = now_us
            self._perf(now_us)

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
            self.file = None

    def _put(self, record: bytes) -> None:
        file = self.file
        if file is None:
            return
        if file.pending_bytes + len(record) > BUFFER_BYTES:
            self.records_dropped += 1
            return
        file.write(record)
        self.bytes_logged += len(record)

    def _stop(self, why: str) -> None:
        self.stopped = why
        if self.file is not None:
            self.file.close()
            self.file = None
        self.vehicle.say(Severity.CRITICAL, why)

    def _timing(self, now_us: int) -> None:
        pm = self._pm
        if self._last_us is not None:
            gap = now_us - self._last_us
            pm[0] += 1
            pm[1] += gap > self.period_us * 1.2
            pm[2] = max(pm[2], gap)
        self._last_us = now_us

    def _on_param(self, name: str, value: float) -> None:
        if self.logging:
            spec = self.vehicle.params.spec(name)
            self._put(_B["PARM"].pack(self.vehicle.nav_t_us, df.text(name, 16), value, spec.default))

    # --- a new log ----------------------------------------------------------------------------
    def _start(self, now_us: int) -> None:
        folder, params = self.folder, self.vehicle.params
        max_files, mb_free = int(params["LOG_MAX_FILES"]), params["LOG_FILE_MB_FREE"]
        self.number += 1
        path = folder / log_name(self.number)
        number = self.number

        def prepare() -> None:  # the worker's: numbering and room for the new log
            (folder / LASTLOG).write_text(f"{number}\r\n")
            _make_room(folder, number, max_files, mb_free)

        self.file = Appender(self.io, path, prepare=prepare)
        self._put(df.preamble(now_us))
        self._put(_B["MSG"].pack(now_us, df.text(df.FIRMWARE_TEXT)))
        for name, value in params.values().items():
            self._put(_B["PARM"].pack(now_us, df.text(name, 16), value, params.spec(name).default))
        self._origin(now_us)
        self._items(now_us)
        self._mode = -1
        photos = self.vehicle.camera.events
        self._photos_logged = photos[-1].image_index if photos else 0  # a new log holds the photos from now
        self._flushed_us = now_us
        self.file.flush()  # the worker makes the file at once

    def _origin(self, now_us: int) -> None:
        home = self.vehicle.nav.home
        if home is not None:
            for kind in (0, 1):  # the EKF origin and home are one point here
                self._put(_B["ORGN"].pack(now_us, kind, _e7(home.lat0_deg), _e7(home.lon0_deg),
                                          df.scaled("e", home.alt0_m)))  # fmt: skip

    def _items(self, now_us: int) -> None:
        """CMD, FNCE and RALY: the mission, fence and rally points (at the log's start and
        whenever a new set is accepted: each set is a new tuple)."""
        v = self.vehicle
        self._logged_items = (v.mission.items, v.fence.fence.items, v.rally.items)
        items = v.mission.items
        for it in items:
            self._put(_B["CMD"].pack(now_us, len(items), it.seq, it.command, it.param1, it.param2, it.param3,
                                     it.param4, it.lat_e7, it.lon_e7, it.alt_m, it.frame))  # fmt: skip
        fence = v.fence.fence.items
        for i, it in enumerate(fence):
            self._put(_B["FNCE"].pack(now_us, len(fence), i, it.lat_e7, it.lon_e7, it.param1))
        rally = v.rally.items
        for i, it in enumerate(rally):
            self._put(_B["RALY"].pack(now_us, len(rally), i, it.lat_e7, it.lon_e7, it.alt_m))

    # --- the records --------------------------------------------------------------------------
    def _fast(self, now_us: int) -> None:
        v = self.vehicle
        nav, dem = v.nav, v.demands
        if int(v.mode) != self._mode:
            self._mode = int(v.mode)
            self._put(_B["MODE"].pack(now_us, self._mode, self._mode, int(v.modes.reason)))
        self._put(_B["ATT"].pack(now_us, _cd(dem.roll_rad), _cd(nav.roll_rad), _cd(dem.pitch_rad), _cd(nav.pitch_rad),
                                 _cd_heading(nav.course_rad), _cd_heading(nav.yaw_rad), 0.0, 0.0, 0))  # fmt: skip
        gx, gy, gz = nav.rates_rads
        ax, ay, az = nav.accel_mps2
        self._put(_B["IMU"].pack(now_us, 0, gx, gy, gz, ax, ay, az, 0, 0, nav.temp_c, 1, 1, 0, 0))

    def write_slow(self, now_us: int) -> None:
        """The SLOW_HZ group (a task of its own, after ``write`` in the same cycle)."""
        if self.logging:
            self._slow(now_us)
            if now_us - self._flushed_us >= FLUSH_US and self.file is not None:
                self._flushed_us = now_us
                self.file.flush()

    def _slow(self, now_us: int) -> None:
        v = self.vehicle
        nav, dem, tel = v.nav, v.demands, v.telemetry
        g, s = tel.guidance, tel.surfaces
        put, nan = self._put, math.nan
        alt = nav.alt_rel_m
        put(_B["CTUN"].pack(now_us, _cd(dem.roll_rad), _cd(nav.roll_rad), _cd(dem.pitch_rad), _cd(nav.pitch_rad),
                            s.throttle * 100.0, s.rudder * 100.0, s.throttle * 100.0, nav.airspeed_mps,
                            dem.airspeed_mps, 0, 1.0, 0))  # fmt: skip
        lat, lon = (v.particle_lla() or (nav.lat_deg, nav.lon_deg)) if g else (nav.lat_deg, nav.lon_deg)
        put(_B["NTUN"].pack(now_us, tel.wp_dist_m, _cd_heading(tel.target_bearing_rad), _cd_heading(nav.course_rad),
                            df.scaled("c", dem.alt_rel_m - alt), g.track_error_m if g else nan,
                            g.along_error_m if g else nan, dem.airspeed_mps - nav.airspeed_mps, _e7(lat), _e7(lon),
                            dem.alt_rel_m, alt, dem.airspeed_mps))  # fmt: skip
        put(_B["TECS"].pack(now_us, alt, -nav.vel_ned_mps[2], dem.alt_rel_m, 0.0, dem.airspeed_mps,
                            nav.airspeed_mps, 0.0, s.throttle, dem.pitch_rad, nan, nan, 0.0, 0, 0))  # fmt: skip
        rcin = v.rc.receiver or v.rc.override
        if rcin is not None:
            put(_B["RCIN"].pack(now_us, *_pwm(rcin[0])))
        put(_B["RCOU"].pack(now_us, *_pwm(tel.pulses_us)))
        put(_B["AETR"].pack(now_us, _centi(s.aileron * 45.0), _centi(s.elevator * 45.0), _centi(s.throttle),
                            _centi(s.rudder * 45.0), 0, 0, 1.0))  # fmt: skip
        put(_B["BARO"].pack(now_us, 0, alt, nav.pressure_pa, df.scaled("c", nav.temp_c), -nav.vel_ned_mps[2],
                            nav.last_baro_us // 1000 & 0xFFFFFFFF, 0.0, nav.temp_c, int(nav.baro_ok)))  # fmt: skip
        put(_B["ARSP"].pack(now_us, 0, nav.airspeed_mps, nan, df.scaled("c", nav.temp_c), nan, 0.0, 1,
                            int(nav.airspeed_ok), 1.0, 0))  # fmt: skip
        home_alt = nav.home.alt0_m if nav.home else 0.0
        put(_B["POS"].pack(now_us, _e7(nav.lat_deg), _e7(nav.lon_deg), nav.alt_msl_m, nav.alt_msl_m - home_alt, alt))
        b = v.battery
        put(_B["BAT"].pack(now_us, 0, b.voltage_v, b.voltage_v, b.current_a, b.consumed_mah * 1e-3, nan, 0, nan, 0))
        if g is not None:
            on, oe = v.path_offset_ne
            pn, pe = nan, nan
            if v.follower is not None:
                p = v.follower.path.at(g.reference_t)
                pn, pe = p.north_m, p.east_m
            pr = v.params
            put(_B["LYAP"].pack(now_us, g.along_error_m, g.track_error_m, g.course_error_rad, g.reference_t,
                                g.reference_rate, pn, pe, nav.north_m - on, nav.east_m - oe, g.course_rate_rps,
                                g.curvature_1pm, v.memory.roll_u, pr["LYA_K_OMEGA"], pr["LYA_K_S"],
                                pr["LYA_K_DELTA"]))  # fmt: skip
        new_photos = []
        for photo in reversed(v.camera.events):  # the newest first: stop at the last one logged
            if photo.image_index <= self._photos_logged:
                break
            new_photos.append(photo)
        for photo in reversed(new_photos):
            self._photos_logged = photo.image_index
            put(_B["CAM"].pack(photo.t_us, 0, photo.image_index & 0xFFFF, _e7(photo.lat_deg), _e7(photo.lon_deg),
                               photo.alt_msl_m, photo.alt_rel_m, photo.alt_msl_m, _cd(photo.roll_rad),
                               _cd(photo.pitch_rad), _cd_heading(photo.yaw_rad)))  # fmt: skip
        if (v.mission.items, v.fence.fence.items, v.rally.items) != self._logged_items:
            self._items(now_us)
        active = frozenset(v.failsafes.active)
        if active != self._failsafes:
            for name in sorted(active ^ self._failsafes):
                subsys, code = ERR_SUBSYS.get(name, (30, 1))
                put(_B["ERR"].pack(now_us, subsys, code if name in active else 0))
            self._failsafes = active

    def _gps(self, now_us: int) -> None:
        nav = self.vehicle.nav
        gps_s = self._wall0_s + (now_us - (self._t0_us or 0)) * 1e-6 - GPS_EPOCH_UNIX_S + GPS_LEAP_S
        week, tow_s = divmod(gps_s, WEEK_S)
        vn, ve, vd = nav.vel_ned_mps
        course = math.degrees(math.atan2(ve, vn)) % 360.0
        self._put(_B["GPS"].pack(now_us, 0, nav.gps_fix_type, int(tow_s * 1000), int(week), nav.gps_num_sats,
                                 df.scaled("c", 1.0), _e7(nav.lat_deg), _e7(nav.lon_deg),
                                 df.scaled("e", nav.alt_msl_m), math.hypot(vn, ve), course, vd, 0.0, 1))  # fmt: skip

    def _perf(self, now_us: int) -> None:
        cycles, long_cycles, longest, dropped_before = self._pm
        self._put(_B["PM"].pack(now_us, min(long_cycles, 65535), min(cycles, 65535), min(longest, 2**32 - 1), 0, 0,
                                0, self.records_dropped - dropped_before & 0xFFFFFFFF))  # fmt: skip
        self._pm = [0, 0, 0, self.records_dropped]


def _next_number(folder: Path) -> int:
    """The number after LASTLOG.TXT's (or after the highest log there); read at start."""
    try:
        return int((folder / LASTLOG).read_text().strip()) + 1
    except (OSError, ValueError):
        numbers = _numbers(folder)
        return numbers[-1] + 1 if numbers else 1


def _make_room(folder: Path, keep: int, max_files: int, mb_free: float) -> None:
    """Remove the oldest logs (never ``keep``) beyond ``max_files`` or while less than
    ``mb_free`` MB is free."""
    numbers = [n for n in _numbers(folder) if n != keep]
    while numbers and (len(numbers) + 1 > max_files or shutil.disk_usage(folder).free < mb_free * 1e6):
        (folder / log_name(numbers.pop(0))).unlink(missing_ok=True)
