"""The mnav backend: a Board fed by the MNAV100CA packet stream.

Theory of operation
-------------------
Two transports share one sans-IO parser (``hal.codecs.mnav``):
  * UDP (the SITL bus): each datagram is a bus envelope around MNAV packets. In lockstep
    the envelope's sim time *is* the board clock, and ``end_cycle`` answers the frame with
    one 'SS' servo packet echoing its frame number, so the simulator can advance; the
    board's relays (``BusRelays``, which the MNAV100CA lacks) ride after it in the reply's
    relay record.
    Otherwise the clock is the host's monotonic clock and the newest frame is answered.
  * serial (a real MNAV100CA on RS-232, pyserial): packets arrive as a byte stream; servo
    packets go back at the control rate.
Samples are timestamped with the clock at arrival of their frame. The MNAV reports
pressure altitude, not pressure: pressure is recovered with the inverse ISA formula.
"""

from __future__ import annotations

import socket
import time
from dataclasses import dataclass

from hal.atmosphere import isa_pressure_pa
from hal.clock import MonotonicClock, SteppedClock
from hal.codecs import mnav
from hal.codecs.simbus import (
    FLAG_END,
    FLAG_RELAYS,
    RELAYS,
    Envelope,
    EnvelopeError,
    pack_envelope,
    relay_mask,
    split_records,
    unpack_envelope,
)
from hal.contracts import (
    CORE_SENSORS,
    AirspeedSample,
    BaroSample,
    BatterySample,
    Board,
    Clock,
    GnssSample,
    ImuSample,
    RcSample,
    TruthSample,
)
from hal.mailbox import SensorMailboxes
from hal.udp import LOCKSTEP_SPIN_S, DatagramReceiver

__all__ = ["MnavBackend", "BusRelays", "build_mnav_udp_board", "build_mnav_serial_board"]


_NEUTRAL_COUNTS = (32768,) * 9
BUS_RELAYS = 4  # relays the SITL bus carries (its record holds up to 16), as many as the null board's


@dataclass
class _BusState:
    """The lockstep bus: who sent the last frame, which it was, which we answered."""

    peer: tuple[str, int] | None = None
    frame: int | None = None
    answered: int | None = None
    end: bool = False
    sim_us: int = 0


@dataclass
class BackendStats:
    datagrams: int = 0
    bad_datagrams: int = 0
    frames_answered: int = 0
    frame_gaps: int = 0


class BusRelays:
    """The SITL bus's relays (``RelayOutput``): their states go to the simulator in each
    reply's relay record (``hal.codecs.simbus``), the MNAV100CA having none of its own."""

    def __init__(self, count: int = BUS_RELAYS) -> None:
        self.count = count
        self.states = [False] * count

    def set(self, relay: int, on: bool) -> None:
        self.states[relay] = on


class MnavBackend(SensorMailboxes):
    """Turns MNAV packets into samples; holds the latest servo command."""

    def __init__(self, clock, magnetometer: bool = True) -> None:
        super().__init__()
        self.clock = clock
        self.magnetometer = magnetometer  # False: drop it, flying the CHR-6d's 6-DOF sensor set
        self.parser = mnav.DeviceStreamParser()
        self.pulses_us: tuple[float, ...] = (1500.0, 1500.0, 1000.0, 1500.0)
        self.stats = BackendStats()
        self._rc_counts: tuple[int, ...] = ()
        self._rc_pulses_us: tuple[int, ...] = ()

    def write(self, pulses_us: tuple[float, ...]) -> None:
        self.pulses_us = tuple(pulses_us)

    def servo_packet(self) -> bytes:
        counts = [mnav.pulse_to_counts(p) for p in self.pulses_us[:9]]
        return mnav.encode(mnav.MnavServo((*counts, *_NEUTRAL_COUNTS[len(counts) :])))

    def ingest(self, data: bytes, t_us: int) -> None:
        for packet in self.parser.feed(data):
            self._dispatch(packet, t_us)

    def _dispatch(self, p: mnav.MnavPacket, t_us: int) -> None:
        eng = mnav.to_engineering(p.sensors)
        temp = eng.temp_c[0]
        mag = eng.mag_gauss if self.magnetometer else None
        self.imu.put(ImuSample(t_us, eng.accel_mps2, eng.gyro_rads, mag, temp))
        alt = eng.pressure_alt_m
        self.baro.put(BaroSample(t_us, isa_pressure_pa(alt), temp, alt))
        self.airspeed.put(AirspeedSample(t_us, eng.airspeed_mps))
        signal = bool(p.status & mnav.PPM_STATUS_SIGNAL_BIT)
        if p.channels != self._rc_counts:  # sticks usually hold still between frames
            self._rc_counts = p.channels
            self._rc_pulses_us = tuple(round(mnav.counts_to_pulse(c)) for c in p.channels)
        self.rc.put(RcSample(t_us, self._rc_pulses_us, signal))
        if p.gps is not None:
            # the MNAV reports no fix type: a marked, non-zero block is a 3-D fix, else no fix
            g = p.gps
            vn, ve, vd = g.vel_ned_cmps
            self.gnss.put(
                GnssSample(
                    t_us,
                    g.lat_e7 * 1e-7,
                    g.lon_e7 * 1e-7,
                    g.alt_mm * 1e-3,
                    (vn * 0.01, ve * 0.01, vd * 0.01),
                    3 if p.gps_valid else 0,
                    255,
                    g.tow_ms,
                )
            )

    def ingest_truth(self, record: tuple[float, ...], t_us: int) -> None:
        lat, lon, alt, vn, ve, vd, roll, pitch, yaw, airspeed, wn, we = record
        self.truth.put(TruthSample(t_us, lat, lon, alt, (vn, ve, vd), roll, pitch, yaw, airspeed, (wn, we)))


def _board(name: str, backend: MnavBackend, **kwargs) -> Board:
    return Board(
        name=name,
        clock=backend.clock,
        imu=backend.imu,
        gnss=backend.gnss,
        baro=backend.baro,
        airspeed=backend.airspeed,
        servos=backend,
        rc=backend.rc,
        truth=backend.truth,
        servo_count=len(_NEUTRAL_COUNTS),  # the 'SS' frame's channels
        **kwargs,
    )


def build_mnav_udp_board(
    listen: tuple[str, int], lockstep: bool = True, spin_s: float | None = None, magnetometer: bool = True
) -> Board:
    """The SITL board: the simulator sends frames to ``listen``; we answer the sender. In
    lockstep the wait for the next frame spins for up to ``spin_s`` (default
    ``hal.udp.LOCKSTEP_SPIN_S``) before it blocks; in real time it never spins. Without
    ``magnetometer`` the MNAV's magnetometer is dropped (the MINAVE I's CHR-6d has none)."""
    sim_clock = SteppedClock()
    clock: Clock = sim_clock if lockstep else MonotonicClock()
    backend = MnavBackend(clock, magnetometer)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:  # exclusively (no SO_REUSEADDR): two daemons sharing a bus would each fly half its frames
        sock.bind(listen)
    except OSError as err:
        sock.close()
        raise OSError(
            f"the MNAV bus {listen[0]}:{listen[1]} cannot be bound: {err.strerror or err} (one bus, one daemon)"
        ) from None
    receiver = DatagramReceiver(sock, (LOCKSTEP_SPIN_S if spin_s is None else spin_s) if lockstep else 0.0)
    state = _BusState()
    relays = BusRelays()

    def poll(timeout_s: float) -> bool:
        advanced = False
        while True:
            got = receiver.receive(timeout_s)
            if got is None:
                return advanced
            data, peer = got
            backend.stats.datagrams += 1
            try:
                env = unpack_envelope(data)
                payload, battery, truth = split_records(env)
            except EnvelopeError:
                backend.stats.bad_datagrams += 1
                timeout_s = 0.0
                continue
            if state.frame is not None and env.frame != state.frame + 1:
                backend.stats.frame_gaps += 1
            state.peer, state.frame, state.sim_us = peer, env.frame, env.sim_time_us
            if env.flags & FLAG_END:
                state.end = True
            if lockstep:
                sim_clock.t_us = env.sim_time_us
            t_us = clock.now_us()
            backend.ingest(payload, t_us)
            if truth is not None:
                backend.ingest_truth(truth, t_us)
            if battery is not None:
                backend.battery.put(BatterySample(t_us, *battery))
            advanced = True
            if lockstep:
                return True
            timeout_s = 0.0

    def end_cycle() -> None:
        if state.peer is None or state.frame is None or state.answered == state.frame:
            return
        record = RELAYS.pack(relay_mask(relays.states))
        reply = Envelope(state.frame, state.sim_us, backend.servo_packet() + record, FLAG_RELAYS)
        try:
            sock.sendto(pack_envelope(reply), state.peer)
        except OSError:
            return
        state.answered = state.frame
        backend.stats.frames_answered += 1

    def stats() -> dict:
        s = backend.stats
        p = backend.parser.stats
        return {
            "bus_datagrams": s.datagrams,
            "bus_bad_datagrams": s.bad_datagrams,
            "bus_frame_gaps": s.frame_gaps,
            "mnav_packets": p.packets,
            "mnav_bad_checksum": p.bad_checksum,
            "mnav_bytes_discarded": p.bytes_discarded,
        }

    return _board(
        "sitl-udp",
        backend,
        relays=relays,  # carried in the reply's relay record (a real MNAV100CA has no relays)
        battery=backend.battery,  # SITL's battery record (a real MNAV100CA has no battery sense)
        sensors_present=CORE_SENSORS | {"battery"},
        poll=poll,
        end_cycle=end_cycle,
        lockstep=lockstep,
        finished=lambda: state.end,
        close=sock.close,
        stats=stats,
    )


def build_mnav_serial_board(port: str, baud: int = 57600) -> Board:
    """A real MNAV100CA on a serial port (pyserial)."""
    import serial  # pyserial; imported here so the UDP bench does not need a serial stack

    clock = MonotonicClock()
    backend = MnavBackend(clock)
    link = serial.Serial(port, baudrate=baud, timeout=0)

    def poll(timeout_s: float) -> bool:
        deadline = time.monotonic() + max(timeout_s, 0.0)
        got = False
        while True:
            data = link.read(4096)
            if data:
                backend.ingest(data, clock.now_us())
                got = True
            if got or time.monotonic() >= deadline:
                return got
            time.sleep(0.0005)

    def end_cycle() -> None:
        link.write(backend.servo_packet())

    return _board(
        "mnav-serial",
        backend,
        poll=poll,
        end_cycle=end_cycle,
        close=link.close,
        stats=lambda: {
            "mnav_packets": backend.parser.stats.packets,
            "mnav_bad_checksum": backend.parser.stats.bad_checksum,
        },
    )
