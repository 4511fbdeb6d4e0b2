"""The SITL simulator process: JSBSim + sensor models + the MNAV bus over UDP.

Theory of operation
-------------------
Each bus frame (50 Hz by default, the MNAV's '<100 Hz' stream) the simulator builds the
sensor packets for the current truth ('N' when a GPS fix is due, else 'S'), wraps them in
the bus envelope and sends them to the autopilot. The autopilot answers with an 'SS' servo
packet in an envelope echoing the frame number. Modes:
  * lockstep: the simulator waits for the reply to frame k before advancing the physics
    (deterministic at any speed); a reply missing after ``reply_timeout_s`` is counted and
    the last command held, so nothing hangs;
  * real time (x speedup): frames go out on absolute deadlines; the newest reply received
    is applied; frames never answered are counted as lost.
Faults from the scenario are applied here, on the bus or in the sensor models, never in
the daemon. A ground start rests on the belly contacts until its launcher (``sitl.sim.launch``)
fires: after the arming the daemon reports on its MAVLink link to the simulator
(``sitl.sim.vehicle_watch``), or on a servo channel of the reply; the run ends early once the
daemon reports itself disarmed on the ground after flying (``[landing] after_disarm_s`` later
where the scenario says). The truth trajectory is logged per
frame for the report and its SHA-256.
"""

from __future__ import annotations

import hashlib
import json
import math
import random
import socket
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from autopilot.estimation.geodesy import LocalFrame
from autopilot.guidance.common import path_errors
from autopilot.guidance.paths import path_from_spec
from hal.atmosphere import GRAVITY_MPS2, isa_pressure_pa
from hal.codecs import mnav
from hal.codecs.simbus import (
    BATTERY,
    FLAG_BATTERY,
    FLAG_END,
    FLAG_LOCKSTEP,
    FLAG_TRUTH,
    MAX_RELAYS,
    TRUTH,
    Envelope,
    EnvelopeError,
    pack_envelope,
    relay_mask,
    split_relays,
    unpack_envelope,
)
from hal.udp import DatagramReceiver
from sitl.sim.battery_model import BatteryModel
from sitl.sim.faults import Fault, FaultKind, make_injectors
from sitl.sim.jsbsim_model import REST_AGL_M, AircraftError, JsbsimAircraft, TrimError, Truth
from sitl.sim.launch import Launcher
from sitl.sim.scenario import Scenario, load_scenario
from sitl.sim.sensors import GpsReading, ImuReading, SensorConfig, SensorSuite

__all__ = ["Simulation", "BusStats", "run_bus", "TRUTH_FIELDS", "SimulatorOptions", "run_simulator"]

TRUTH_FIELDS = (
    "t_s",
    "north_m",
    "east_m",
    "alt_m",
    "airspeed_mps",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "course_rad",
    "ground_speed_mps",
    "vel_down_mps",
    "aileron",
    "elevator",
    "throttle",
    "rudder",
    "wind_north_mps",
    "wind_east_mps",
    "wind_mean_north_mps",
    "wind_mean_east_mps",
    "lat_deg",
    "lon_deg",
    "on_ground",
)
RC_AUTO_COUNTS = 8000  # channel 5 at or below 12000 selects the autopilot (ugear)
RC_NEUTRAL = 32768
RC_THROTTLE_LOW = mnav.pulse_to_counts(1000.0)
RC_AUTOPILOT_SELECTED = (
    RC_NEUTRAL,
    RC_NEUTRAL,
    RC_THROTTLE_LOW,
    RC_NEUTRAL,
    RC_AUTO_COUNTS,
    RC_NEUTRAL,
    RC_NEUTRAL,
    RC_NEUTRAL,
)
RC_ABSENT = (RC_NEUTRAL,) * 8
RC_LOST = (0,) * 8
SERVO_AILERON, SERVO_ELEVATOR, SERVO_THROTTLE, SERVO_RUDDER = (
    mnav.SERVO_CHANNELS[k] for k in ("aileron", "elevator", "throttle", "rudder")
)

COMMAND_PER_COUNT = 1.0 / (500.0 * mnav.SERVO_COUNTS_PER_US)  # +-500 us about 1500 us is +-1
OUTPUT_CHANGE_US = 50.0  # an output of its own changed (not counts' rounding)


@dataclass
class BusStats:
    frames_sent: int = 0
    replies: int = 0
    lost_frames: int = 0
    late_replies: int = 0
    timeouts: int = 0
    bad_datagrams: int = 0
    wall_time_s: float = 0.0
    sim_time_s: float = 0.0


class Simulation:
    """JSBSim aircraft + sensors + faults, stepped frame by frame; no sockets."""

    def __init__(
        self,
        scenario: Scenario,
        seed: int | None = None,
        noise: bool | None = None,
        frame_hz: float = 50.0,
        physics_hz: float = 100.0,
        stand: bool = False,
    ) -> None:
        """``stand``: the aircraft is held level and still at its start point, heading as the
        scenario says, and JSBSim is not stepped: the sensors read gravity, the Earth's field
        and the GPS position with their own biases and noise (the same seed, so the same
        biases as this scenario's flight), which is what a ground calibration measures."""
        self.scenario = scenario
        self.seed = scenario.seed if seed is None else seed
        self.frame_hz = frame_hz
        self.substeps = max(1, int(round(physics_hz / frame_hz)))
        self.aircraft = JsbsimAircraft(1.0 / (frame_hz * self.substeps), seed=self.seed, spec=scenario.aircraft_spec())
        self.home = LocalFrame(scenario.lat_deg, scenario.lon_deg, scenario.terrain_m)
        lat, lon, _ = self.home.to_lla(scenario.north_m, scenario.east_m, 0.0)
        # the wind first: the initial airspeed and the trim are then relative to the air mass,
        # as they are for an aircraft already flying in that wind (set after, it is a gust
        # of the whole wind speed at t = 0)
        self.wind_ned = scenario.wind_ned_mps
        self.aircraft.set_wind(*self.wind_ned)
        self.trim = self.aircraft.reset(
            lat,
            lon,
            scenario.alt_m,
            scenario.heading_deg,
            scenario.airspeed_mps,
            on_ground=scenario.on_ground,
            terrain_m=scenario.terrain_m,
        )
        self.launcher = (
            Launcher(scenario.launch, self.aircraft.mass_kg, self.aircraft.inertia_kgm2) if scenario.launch else None
        )
        self.armed_s: float | None = None  # when the daemon said it was armed (sitl.sim.vehicle_watch)
        self.servo_pulses_us: tuple[float, ...] = ()  # the last servo frame, every channel
        self.aircraft.set_turbulence(scenario.turbulence)
        self.mean_wind_ne = self.wind_ned  # steady wind and gusts: the air mass without turbulence
        use_noise = scenario.noise if noise is None else noise
        self.sensors = SensorSuite(SensorConfig(noise=use_noise), seed=self.seed)
        self.rng = random.Random(self.seed * 7919 + 1)
        # aileron, elevator, rudder, throttle: normalised commands, as the servo packet last set them
        self.controls: tuple[float, float, float, float] = (
            self.trim["aileron"],
            self.trim["elevator"],
            self.trim["rudder"],
            self.trim["throttle"],
        )
        self.frame = 0
        # the servo outputs past the four flight channels: each change, with the true position
        # (t_s, output 5..9, pulse_us, north_m, east_m), e.g. a camera's shutter
        self.aux_pulses_us: list[float] = []
        self.output_events: list[tuple[float, int, float, float, float]] = []
        # the board's relays (the reply's relay record): each change, (t_s, relay, on, north_m, east_m)
        self.relay_mask = 0
        self.relay_events: list[tuple[float, int, bool, float, float]] = []
        self._rows: list[tuple[Truth, tuple[float, float, float, float], tuple[float, float]]] = []
        self._log: dict[str, list[float]] = {}
        self._log_rows = -1
        self.battery = BatteryModel(
            scenario.battery_capacity_mah,
            scenario.battery_cells,
            scenario.battery_resistance_ohm,
            scenario.battery_avionics_a,
        )
        self.injectors = make_injectors(scenario.faults, self.rng)
        self.next_gust_s = scenario.gust_every_s
        self.gust: tuple[float, float, float, float] | None = None  # start, length, dn, de
        self.truth: Truth = self.aircraft.truth()
        self.stand = self._on_stand(self.truth) if stand else None
        if self.stand is not None:
            self.truth = self.stand

    # --- faults ------------------------------------------------------------------------
    def active(self, kind: FaultKind) -> Fault | None:
        """The fault of ``kind`` whose window holds now, if any."""
        t = self.truth.t_s
        return next((i.fault for i in self.injectors if i.fault.kind == kind and i.fault.active(t)), None)

    def rc_lost(self) -> bool:
        t = self.truth.t_s
        return any(i.rc_lost(i.fault.active(t)) for i in self.injectors)

    def _update_wind(self) -> None:
        """1-cos gusts on top of the steady wind (scenarios with ``gust_mps`` > 0)."""
        sc, t = self.scenario, self.truth.t_s
        if self.gust is None and t >= self.next_gust_s:
            angle = self.rng.uniform(0, math.tau)
            self.gust = (t, self.rng.uniform(2.0, 6.0), sc.gust_mps * math.cos(angle), sc.gust_mps * math.sin(angle))
            self.next_gust_s = t + sc.gust_every_s * self.rng.uniform(0.5, 1.5)
        dn = de = 0.0
        if self.gust is not None:
            start, length, gn, ge = self.gust
            phase = (t - start) / length
            if phase >= 1.0:
                self.gust = None
            else:
                shape = 0.5 * (1.0 - math.cos(math.tau * phase))
                dn, de = gn * shape, ge * shape
        self.mean_wind_ne = (self.wind_ned[0] + dn, self.wind_ned[1] + de)
        self.aircraft.set_wind(*self.mean_wind_ne)

    # --- one frame -----------------------------------------------------------------------
    def sensor_readings(self) -> tuple[ImuReading, GpsReading | None]:
        """This frame's sensor readings with the sensor faults applied (the bus's come after)."""
        truth = self.truth
        imu = self.sensors.imu(truth)
        gps = self.sensors.gps(truth)
        for injector in self.injectors:
            imu, gps = injector.sensors(imu, gps, truth.t_s, injector.fault.active(truth.t_s))
        return imu, gps

    def sensor_payload(self) -> bytes:
        """The MNAV packet bytes for this frame, with sensor and bus faults applied."""
        imu, gps = self.sensor_readings()
        packet = self._encode(imu, gps)
        t = self.truth.t_s
        for injector in self.injectors:
            packet = injector.packet(packet, injector.fault.active(t))
        return packet

    def _encode(self, imu: ImuReading, gps: GpsReading | None) -> bytes:
        sensors = mnav.sensors_from_engineering(
            imu.accel_mps2, imu.gyro_rads, imu.mag_gauss, imu.temp_c, imu.pressure_alt_m, imu.airspeed_mps
        )
        if self.rc_lost():
            status, channels = 0, RC_LOST
        elif not self.scenario.rc_receiver:
            status, channels = 0, RC_ABSENT
        else:
            status, channels = mnav.PPM_STATUS_SIGNAL_BIT, RC_AUTOPILOT_SELECTED
        gps_block = None
        if gps is not None:
            vn, ve, vd = gps.vel_ned_mps
            gps_block = mnav.MnavGps(
                (round(vn * 100), round(ve * 100), round(vd * 100)),
                round(gps.lon_deg * 1e7),
                round(gps.lat_deg * 1e7),
                round(gps.alt_m * 1000),
                gps.tow_ms,
            )
        return mnav.encode(mnav.MnavPacket(sensors, status, channels, gps_block))

    def rc_pulses(self) -> tuple[tuple[int, ...], bool]:
        """The receiver's channels (us) and signal as the scenario has them (no receiver: empty)."""
        if not self.scenario.rc_receiver:
            return (), False
        lost = self.rc_lost()
        counts = RC_LOST if lost else RC_AUTOPILOT_SELECTED
        return tuple(round(mnav.counts_to_pulse(c)) for c in counts), not lost

    def apply_pulses(self, pulses_us: tuple[float, ...]) -> None:
        """Servo pulses (aileron, elevator, throttle, rudder; NaN: not yet driven) as commands."""
        if any(math.isnan(p) for p in pulses_us):
            return
        counts = [RC_NEUTRAL] * 9
        flight = (SERVO_AILERON, SERVO_ELEVATOR, SERVO_THROTTLE, SERVO_RUDDER)
        for index, pulse in zip(flight, pulses_us[:4], strict=True):
            counts[index] = mnav.pulse_to_counts(pulse)
        for index, pulse in enumerate(pulses_us[4:9], start=4):  # the outputs of their own
            counts[index] = mnav.pulse_to_counts(pulse)
        self.apply_servo(mnav.MnavServo(tuple(counts)))

    def apply_servo(self, servo: mnav.MnavServo) -> None:
        """Servo counts to normalised commands: surfaces -1..1 and throttle 0..1 over 1000..2000 us."""
        ch, k = servo.channels, COMMAND_PER_COUNT
        self._watch_outputs(ch)
        self.servo_pulses_us = tuple(mnav.counts_to_pulse(c) for c in ch)
        a, e = (ch[SERVO_AILERON] - RC_NEUTRAL) * k, (ch[SERVO_ELEVATOR] - RC_NEUTRAL) * k
        r, t = (ch[SERVO_RUDDER] - RC_NEUTRAL) * k, (ch[SERVO_THROTTLE] - RC_NEUTRAL) * k
        self.controls = (
            min(1.0, max(-1.0, a)),
            min(1.0, max(-1.0, e)),
            min(1.0, max(-1.0, r)),
            min(1.0, max(0.0, 0.5 * (t + 1.0))),
        )

    def _watch_outputs(self, counts: tuple[int, ...]) -> None:
        pulses = [mnav.counts_to_pulse(c) for c in counts[4:]]
        if not self.aux_pulses_us:
            self.aux_pulses_us = pulses
            return
        for k, (old, new) in enumerate(zip(self.aux_pulses_us, pulses, strict=False)):
            if abs(new - old) > OUTPUT_CHANGE_US:
                t = self.truth
                n, e, _ = self.home.to_ned_height(t.lat_deg, t.lon_deg, t.alt_msl_m)
                self.output_events.append((round(t.t_s, 4), k + 5, round(new, 1), round(n, 3), round(e, 3)))
        self.aux_pulses_us = pulses

    def apply_relays(self, mask: int) -> None:
        """The relays the daemon drives: each that changed logged with the true position."""
        changed, self.relay_mask = mask ^ self.relay_mask, mask
        if changed:
            t = self.truth
            n, e, _ = self.home.to_ned_height(t.lat_deg, t.lon_deg, t.alt_msl_m)
            for k in range(MAX_RELAYS):
                if changed >> k & 1:
                    self.relay_events.append((round(t.t_s, 4), k, bool(mask >> k & 1), round(n, 3), round(e, 3)))

    def advance(self) -> None:
        self.frame += 1
        if self.stand is not None:
            self.truth = self.stand._replace(t_s=self.stand.t_s + self.frame / self.frame_hz)
            self._record()
            return
        aileron, elevator, rudder, throttle = self.controls
        t = self.truth.t_s
        for injector in self.injectors:
            throttle = injector.throttle(throttle, injector.fault.active(t))
        self.aircraft.set_controls(aileron, elevator, rudder, throttle)
        if self.scenario.gust_mps > 0:
            self._update_wind()
        if self.launcher is not None:
            truth = self.truth
            attitude = (truth.roll_rad, truth.pitch_rad, truth.yaw_rad)
            self.aircraft.set_launch(
                *self.launcher.update(
                    t,
                    attitude,
                    truth.rates_rads,
                    truth.vel_ned_mps,
                    truth.alt_agl_m - REST_AGL_M,
                    self.armed_s,
                    self.servo_pulses_us,
                )
            )
        self.aircraft.step(self.substeps)
        self.truth = self.aircraft.truth()
        self.battery.step(1.0 / self.frame_hz, self.truth.motor_current_a)
        self._record()

    @staticmethod
    def _on_stand(t: Truth) -> Truth:
        """``t`` held level and still: no motion, no air flowing past, the motor stopped."""
        return t._replace(
            vel_ned_mps=(0.0, 0.0, 0.0),
            roll_rad=0.0,
            pitch_rad=0.0,
            rates_rads=(0.0, 0.0, 0.0),
            specific_force_mps2=(0.0, 0.0, -GRAVITY_MPS2),
            airspeed_mps=0.0,
            eas_mps=0.0,
            alpha_rad=0.0,
            beta_rad=0.0,
            wind_ned_mps=(0.0, 0.0, 0.0),
            throttle=0.0,
            motor_rpm=0.0,
            motor_current_a=0.0,
        )

    def _record(self) -> None:
        self._rows.append((self.truth, self.controls, self.mean_wind_ne))

    @property
    def log(self) -> dict[str, list[float]]:
        """The truth trajectory by column (path-frame NED), built from the recorded frames on
        demand so the per-frame cost is one append."""
        if self._log_rows != len(self._rows):
            columns: dict[str, list[float]] = {k: [] for k in TRUTH_FIELDS}
            for t, (aileron, elevator, rudder, throttle), (mean_wn, mean_we) in self._rows:
                n, e, d = self.home.to_ned_height(t.lat_deg, t.lon_deg, t.alt_msl_m)
                vn, ve, vd = t.vel_ned_mps
                row = (
                    t.t_s,
                    n,
                    e,
                    -d,
                    t.airspeed_mps,
                    t.roll_rad,
                    t.pitch_rad,
                    t.yaw_rad,
                    math.atan2(ve, vn),
                    math.hypot(vn, ve),
                    vd,
                    aileron,
                    elevator,
                    throttle,
                    rudder,
                    t.wind_ned_mps[0],
                    t.wind_ned_mps[1],
                    mean_wn,
                    mean_we,
                    t.lat_deg,
                    t.lon_deg,
                    float(t.on_ground),
                )
                for key, value in zip(TRUTH_FIELDS, row, strict=True):
                    columns[key].append(value)
            self._log, self._log_rows = columns, len(self._rows)
        return self._log

    def truth_record(self) -> bytes:
        t = self.truth
        wn, we, _ = t.wind_ned_mps
        return TRUTH.pack(
            t.lat_deg,
            t.lon_deg,
            t.alt_msl_m,
            *t.vel_ned_mps,
            t.roll_rad,
            t.pitch_rad,
            t.yaw_rad,
            t.airspeed_mps,
            wn,
            we,
        )

    @property
    def sim_time_us(self) -> int:
        return round(self.frame * 1e6 / self.frame_hz)

    def trajectory_sha256(self) -> str:
        h = hashlib.sha256()
        for key in TRUTH_FIELDS:
            h.update(json.dumps([round(v, 9) for v in self.log[key]]).encode())
        return h.hexdigest()


def run_bus(
    sim: Simulation,
    sock: socket.socket,
    peer: tuple[str, int],
    duration_s: float,
    lockstep: bool = True,
    speedup: float = 1.0,
    reply_timeout_s: float = 2.0,
    progress=None,
    stop_when=None,
    send_truth: bool = False,
    paced: bool = False,
    spin_s: float = 0.0,
    watch=None,
) -> BusStats:
    """Fly ``duration_s`` of sim time over the UDP bus; returns the bus counters. ``paced``
    (lockstep only) also holds each frame to real time x ``speedup``: the daemon keeps the
    simulator's clock, so a faster-than-real-time run stays consistent. ``stop_when`` is asked
    ten times a sim second whether to end the run early. In lockstep the reply wait spins for up
    to ``spin_s`` before it blocks (``hal.udp``). ``watch`` (a ``sitl.sim.vehicle_watch.VehicleWatch``)
    hears the daemon's state each frame and tells the launcher when it armed."""
    stats = BusStats()
    parser = mnav.HostStreamParser()
    frames = int(round(duration_s * sim.frame_hz))
    period = 1.0 / (sim.frame_hz * speedup)
    stop_every = max(1, int(sim.frame_hz / 10))
    progress_every = max(1, int(sim.frame_hz))
    answered: set[int] = set()
    answered_before = 0
    clock = time.perf_counter
    wall0 = clock()
    deadline = wall0
    flags = (FLAG_LOCKSTEP if lockstep else 0) | (FLAG_TRUTH if send_truth else 0) | FLAG_BATTERY
    receiver = DatagramReceiver(sock, spin_s if lockstep else 0.0, 2048)
    for k in range(frames + 1):
        last = k == frames or (stop_when is not None and k % stop_every == 0 and stop_when())
        payload = sim.sensor_payload() + BATTERY.pack(*sim.battery.pins())
        if send_truth:
            payload += sim.truth_record()
        sock.sendto(
            pack_envelope(Envelope(sim.frame, sim.sim_time_us, payload, flags | (FLAG_END if last else 0))), peer
        )
        stats.frames_sent += 1
        if last:
            break
        if lockstep:
            while True:
                got = receiver.receive(reply_timeout_s)
                if got is None:
                    stats.timeouts += 1
                    break
                reply = _apply_reply(sim, got[0], parser, stats)
                if reply is None:
                    continue
                if reply == sim.frame:
                    answered.add(reply)
                    break
                stats.late_replies += 1
            if paced:
                deadline += period
                pause = deadline - clock()
                if pause > 0:
                    time.sleep(pause)
        else:
            deadline += period
            while True:
                got = receiver.receive(deadline - clock())
                if got is None:
                    break
                reply = _apply_reply(sim, got[0], parser, stats)
                if reply is not None:
                    if reply in answered or reply > sim.frame:
                        stats.late_replies += 1
                    answered.add(reply)
        _watch(sim, watch)
        sim.advance()
        if progress is not None and k % progress_every == 0:
            progress(sim, len(answered) > answered_before)  # the bus is up: the daemon answered this second
            answered_before = len(answered)
    stats.lost_frames = stats.frames_sent - 1 - len(answered)
    stats.wall_time_s = clock() - wall0
    stats.sim_time_s = sim.truth.t_s
    return stats


BOOT_HOLD_S = 1.5  # after the devices are configured: the daemon zeroes its pitot, initialises


class DevicesNotConfigured(RuntimeError):
    """The daemon never set its devices up; the message says which were waiting."""


def _watch(sim: Simulation, watch) -> None:
    if watch is not None:
        t = sim.truth
        watch.observe(t.t_s, t.alt_agl_m, t.on_ground)
        sim.armed_s = watch.armed_s


def run_devices(
    sim: Simulation,
    rig,
    duration_s: float,
    progress=None,
    stop_when=None,
    configure_timeout_s: float = 60.0,
    watch=None,
) -> BusStats:
    """Fly ``duration_s`` in real time with the MINAVE I's devices emulated (``sitl.sim.devices``).
    The aircraft holds its trim until the daemon has configured every device and then for
    BOOT_HOLD_S more with the pitot reading zero, as on the ground at boot (the driver zeroes
    the pitot on its first samples); then each 50 Hz frame is two 100 Hz device ticks (a
    CHR-6d packet each) and one physics frame."""
    stats = BusStats()
    tick = 0.5 / sim.frame_hz
    clock = time.perf_counter
    deadline = clock() + configure_timeout_s
    hold_until = None
    while hold_until is None or clock() < hold_until:
        if hold_until is None and rig.configured:
            hold_until = clock() + BOOT_HOLD_S
        rig.pump(clock())
        imu, _ = sim.sensor_readings()
        rig.publish_imu(imu.accel_mps2, imu.gyro_rads, imu.ahrs_roll_rad, imu.ahrs_pitch_rad)
        rig.publish_air(isa_pressure_pa(imu.pressure_alt_m), imu.temp_c[0], 0.0)
        rig.publish_battery(sim.battery.pins())
        if hold_until is None and clock() > deadline:
            raise DevicesNotConfigured(
                f"after {configure_timeout_s:g} s: CHR-6d broadcasting {rig.imu_dev.broadcasting}, "
                f"u-blox steps {rig.gps_dev.configured}, "
                f"servos {rig.servo_pulses()}"
            )
        time.sleep(tick)
    frames = int(round(duration_s * sim.frame_hz))
    wall0 = next_tick = clock()
    gps_fix = None
    for k in range(frames + 1):
        if stop_when is not None and k % 5 == 0 and stop_when():
            break
        imu, gps = sim.sensor_readings()
        for half in range(2):
            rig.pump(clock())
            rig.publish_imu(imu.accel_mps2, imu.gyro_rads, imu.ahrs_roll_rad, imu.ahrs_pitch_rad)
            if half == 0:
                rig.publish_air(isa_pressure_pa(imu.pressure_alt_m), imu.temp_c[0], imu.airspeed_mps)
                rig.publish_battery(sim.battery.pins())
                channels, signal = sim.rc_pulses()
                if channels:
                    rig.publish_rc(channels, signal)
                if gps is not None:
                    gps_fix = gps
                    rig.publish_gps(gps.tow_ms, gps.lat_deg, gps.lon_deg, gps.alt_m, gps.vel_ned_mps, True)
                elif gps_fix is not None and sim.active(FaultKind.GPS_LOSS) and k % int(sim.frame_hz / 4) == 0:
                    t = gps_fix  # tracking nothing: epochs go on, with no fix
                    rig.publish_gps(t.tow_ms, t.lat_deg, t.lon_deg, t.alt_m, t.vel_ned_mps, False)
            next_tick += tick
            pause = next_tick - clock()
            if pause > 0:
                time.sleep(pause)
        sim.apply_pulses(rig.servo_pulses())
        sim.apply_relays(relay_mask(rig.relay_states()))
        stats.frames_sent += 1
        stats.replies += 1
        _watch(sim, watch)
        sim.advance()
        if progress is not None and k % int(sim.frame_hz) == 0:
            progress(sim)
    stats.wall_time_s = clock() - wall0
    stats.sim_time_s = sim.truth.t_s
    return stats


def _apply_reply(sim: Simulation, data: bytes, parser: mnav.HostStreamParser, stats: BusStats) -> int | None:
    try:
        env = unpack_envelope(data)
    except EnvelopeError:
        stats.bad_datagrams += 1
        return None
    try:
        payload, relays = split_relays(env)
    except EnvelopeError:
        stats.bad_datagrams += 1
        return None
    stats.replies += 1
    for packet in parser.feed(payload):
        if isinstance(packet, mnav.MnavServo):
            sim.apply_servo(packet)
    if relays is not None:
        sim.apply_relays(relays)
    return env.frame


@dataclass(frozen=True)
class SimulatorOptions:
    """One simulator process's run (``minave simulator``, which ``sitl.runners.launch`` starts)."""

    scenario: str  # a name in config/scenarios or a file
    out: Path  # folder for truth.json and bus.json; a file "stop" there ends the run
    autopilot: tuple[str, int] = ("127.0.0.1", 5770)  # where the daemon listens
    bind: tuple[str, int] = ("127.0.0.1", 0)
    seed: int | None = None
    duration_s: float | None = None  # None: the scenario's
    lockstep: bool = False
    speedup: float = 1.0
    paced: bool = False  # with lockstep: hold frames to real time x speedup
    spin_us: float = 0.0  # lockstep: poll this long for the reply before blocking (hal.udp)
    noise: bool | None = None  # None: the scenario's
    truth: bool = False  # append the truth record for the daemon's truth switch
    devices: Path | None = None  # emulate the MINAVE I's devices in this folder instead of the bus
    stand: bool = False  # the aircraft held level and still at its start (ground calibration)
    start_on_stdin: bool = False  # loaded and trimmed, wait for a line on stdin before the first frame
    watch_port: int | None = None  # hear the daemon's MAVLink here: its arming, its landing (the run ends there)


def run_simulator(opts: SimulatorOptions) -> int:
    """Fly ``opts.scenario`` against the daemon; 2 when the aircraft cannot load or trim."""
    scenario = load_scenario(opts.scenario)
    try:
        sim = Simulation(scenario, seed=opts.seed, noise=opts.noise, stand=opts.stand)
    except (AircraftError, TrimError) as err:
        print(f"minave simulator: {scenario.name}: {err}", file=sys.stderr)
        return 2
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(opts.bind)
    out = Path(opts.out)
    out.mkdir(parents=True, exist_ok=True)
    stop_file = out / "stop"
    watch = None
    if opts.watch_port is not None:
        from sitl.sim.vehicle_watch import VehicleWatch

        watch_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        watch_sock.bind(("127.0.0.1", opts.watch_port))
        watch = VehicleWatch(watch_sock, go_around_below_m=scenario.go_around_below_m)

    def stop_when() -> bool:
        """The stop file, or the disarm on the ground ``[landing] after_disarm_s`` ago."""
        if stop_file.exists():
            return True
        done_s = watch.finished_s if watch is not None else None
        return done_s is not None and sim.truth.t_s - done_s >= scenario.after_disarm_s

    path = path_from_spec(scenario.path)
    hint = [None]

    def progress(s: Simulation, bus_up: bool | None = None) -> None:
        t = s.truth
        n, e, _ = s.home.to_ned(t.lat_deg, t.lon_deg, t.alt_msl_m)
        hint[0] = path.nearest(n, e, hint[0])
        p = path.at(hint[0])
        xtrack = path_errors(n, e, p.north_m, p.east_m, p.tangent_rad)[1]
        print(
            json.dumps(
                {
                    "t": round(t.t_s, 2),
                    "alt": round(t.alt_agl_m, 1),
                    "v": round(t.airspeed_mps, 2),
                    "xtrack": round(xtrack, 2),
                    "bus": None if bus_up is None else ("up" if bus_up else "lost"),
                }
            ),
            flush=True,
        )

    duration_s = opts.duration_s or scenario.duration_s
    if opts.start_on_stdin and not sys.stdin.readline():
        print("minave simulator: standard input closed before the start line", file=sys.stderr)
        sock.close()
        return 2
    if opts.devices is not None:
        from sitl.sim.devices.rig import DeviceRig

        rig = DeviceRig(Path(opts.devices))
        rig.write_manifest()
        try:
            stats = run_devices(sim, rig, duration_s, progress, stop_when, watch=watch)
        finally:
            rig.close()
    else:
        stats = run_bus(
            sim,
            sock,
            opts.autopilot,
            duration_s,
            lockstep=opts.lockstep,
            speedup=opts.speedup,
            progress=progress,
            stop_when=stop_when,
            send_truth=opts.truth,
            paced=opts.lockstep and opts.speedup != 1.0 and opts.paced,
            spin_s=max(opts.spin_us, 0.0) * 1e-6,
            watch=watch,
        )
    sock.close()
    if watch is not None:
        watch.sock.close()
    (out / "truth.json").write_text(json.dumps(sim.log))
    result = asdict(stats) | {
        "battery_used_mah": round(sim.battery.used_mah, 1),
        "aircraft": sim.aircraft.spec.describe(),
        "trajectory_sha256": sim.trajectory_sha256(),
        "seed": sim.seed,
        "frame_hz": sim.frame_hz,
        "trim": sim.trim,
        "output_events": sim.output_events,
        "relay_events": sim.relay_events,
        "vehicle": watch.report() if watch is not None else None,
        "launch": (
            {"start_s": sim.launcher.start_s, "push_s": sim.launcher.push_s, "release_s": sim.launcher.release_s}
            if sim.launcher
            else None
        ),
    }
    (out / "bus.json").write_text(json.dumps(result, indent=1))
    return 0
