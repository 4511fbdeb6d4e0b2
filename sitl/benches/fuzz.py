"""``minave fuzz``: long random-input runs over every parser (the suite runs short ones).

Each target takes bytes and must either return or raise its own documented error type;
anything else escaping is a crash. Inputs mix pure noise with mutated valid frames
(bit flips, truncation, splices), which reach deeper than noise alone. Each case has a
time limit (a hang) and the run tracks peak memory (a leak shows as growth).
"""

from __future__ import annotations

import random
import sys
import time
import tracemalloc
from collections.abc import Callable

__all__ = ["TARGETS", "run_fuzz", "mutate"]


def _mnav_target() -> tuple[Callable[[bytes], None], list[bytes]]:
    from hal.codecs import mnav

    parser = mnav.DeviceStreamParser()
    host = mnav.HostStreamParser()
    s = mnav.MnavSensors((1, 2, 3), (4, 5, 6), (7, 8, 9), (10, 11, 12), 13, 14)
    seeds = [
        mnav.encode(mnav.MnavPacket(s, 1, (32768,) * 8)),
        mnav.encode(mnav.MnavPacket(s, 1, (32768,) * 8, mnav.MnavGps((1, 2, 3), 4, 5, 6, 7))),
    ]
    seeds.append(mnav.encode(mnav.MnavServo((32768,) * 9)))

    def run(data: bytes) -> None:
        parser.feed(data)
        host.feed(data)
        try:
            mnav.decode(data)
        except mnav.MnavError:
            pass

    return run, seeds


def _chr6d_target():
    from hal.codecs import chr6d

    parser = chr6d.Chr6dStreamParser()
    seeds = [
        chr6d.encode_packet(
            chr6d.Chr6dPacket(0xB7, chr6d.encode_sensor_data({n: i for i, n in enumerate(chr6d.CHANNEL_ORDER)}))
        )
    ]

    def run(data: bytes) -> None:
        for p in parser.feed(data):
            try:
                chr6d.decode_sensor_data(p.data)
            except chr6d.Chr6dError:
                pass

    return run, seeds


def _ubx_target():
    from pyubx2 import GET, UBXMessage

    from hal.linux.gnss_ublox import UbloxGnss

    class Port:
        data = b""

        def read(self, n):
            d, self.data = self.data, b""
            return d

    class Clock:
        def now_us(self):
            return 0

    port = Port()
    gnss = UbloxGnss(port, Clock(), configure=False)
    seeds = [
        UBXMessage("NAV", "NAV-POSLLH", GET, iTOW=1, lon=1.0, lat=2.0, height=3, hMSL=4, hAcc=5, vAcc=6).serialize(),
        UBXMessage("NAV", "NAV-SOL", GET, iTOW=1, gpsFix=3, numSV=7).serialize(),
    ]

    def run(data: bytes) -> None:
        port.data = data
        gnss.poll()
        gnss.read()

    return run, seeds


def _ppm_target():
    from hal.codecs import ppm

    parser = ppm.PpmStreamParser()
    seeds = [ppm.encode(ppm.PpmFrame(1, (1500,) * 8))]
    return parser.feed, seeds


def _scenario_target():
    import tomllib

    from sitl.sim.scenario import ScenarioError, load_scenario, parse_scenario

    seeds = [open(load_scenario("paper_sinusoid").source, "rb").read()]

    def run(data: bytes) -> None:
        try:
            parse_scenario(tomllib.loads(data.decode("utf-8", "replace")), "<fuzz>")
        except (ScenarioError, tomllib.TOMLDecodeError):
            pass

    return run, seeds


def _expression_target():
    from autopilot.guidance.expr import ExpressionError, compile_expression

    seeds = [b"300*sin(t/200)+t**2-atan2(t,3)", b"sqrt(abs(t))*cos(pi*t)"]

    def run(data: bytes) -> None:
        try:
            f = compile_expression(data.decode("utf-8", "replace"))
            f(1.5)
        except ExpressionError:
            pass

    return run, seeds


def _mavlink_target():
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from autopilot.link.adapter import MavlinkAdapter
    from autopilot.link.transports import SinkTransport
    from autopilot.vehicle import Vehicle, all_params
    from hal.null import NullBoard

    vehicle = Vehicle(NullBoard("fuzz").board, all_params())
    adapter = MavlinkAdapter(vehicle, [])
    channel = adapter.attach(SinkTransport())
    core = adapter.core
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    ftp_open = bytes([1, 0, 0, 4, 18, 0, 0, 0, 0, 0, 0, 0]) + b"@PARAM/param.pck"
    seeds = [
        m.pack(mav)
        for m in (
            mavlink.MAVLink_param_set_message(1, 1, b"LYA_K_S", 2.0, 9),
            mavlink.MAVLink_mission_count_message(1, 1, 3, 0),
            mavlink.MAVLink_mission_count_message(1, 1, 4, 1),
            mavlink.MAVLink_mission_item_int_message(1, 1, 0, 6, 16, 0, 1, 0, 0, 0, 0, 1, 1, 100, 0),
            mavlink.MAVLink_mission_item_int_message(1, 1, 0, 5, 5001, 0, 1, 4, 0, 0, 0, 1, 1, 0, 1),
            mavlink.MAVLink_mission_item_int_message(1, 1, 0, 6, 5100, 0, 1, 0, 0, 0, 0, 1, 1, 80, 2),
            mavlink.MAVLink_command_long_message(1, 1, 176, 0, 1, 12, 0, 0, 0, 0, 0),
            mavlink.MAVLink_command_long_message(1, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0),
            mavlink.MAVLink_command_int_message(1, 1, 6, 192, 0, 0, 0, 0, 0, 0, 1, 1, 100),
            mavlink.MAVLink_rc_channels_override_message(1, 1, 1500, 1500, 1500, 1500, 0, 0, 0, 0),
            mavlink.MAVLink_manual_control_message(1, 0, 0, 500, 0, 0),
            mavlink.MAVLink_request_data_stream_message(1, 1, 0, 10, 1),
            mavlink.MAVLink_param_request_read_message(1, 1, b"NOPE", -1),
            mavlink.MAVLink_setup_signing_message(1, 1, bytes(32), 0),
            mavlink.MAVLink_file_transfer_protocol_message(0, 1, 1, ftp_open.ljust(251, b"\0")),
            mavlink.MAVLink_file_transfer_protocol_message(0, 1, 1, bytes([2, 0, 0, 15, 239]).ljust(251, b"\0")),
        )
    ]

    def run(data: bytes) -> None:
        core.receive_bytes(channel, data, 0)
        core.poll(0)
        channel.transfers.clear()
        channel.param_queue.clear()
        channel.outbox.clear()

    return run, seeds


TARGETS: dict[str, Callable] = {
    "mnav": _mnav_target,
    "chr6d": _chr6d_target,
    "ubx": _ubx_target,
    "ppm": _ppm_target,
    "scenario": _scenario_target,
    "expression": _expression_target,
    "mavlink": _mavlink_target,
}


def mutate(rng: random.Random, seeds: list[bytes]) -> bytes:
    choice = rng.random()
    if choice < 0.2:
        return rng.randbytes(rng.randrange(0, 300))
    data = bytearray(rng.choice(seeds))
    for _ in range(rng.randrange(1, 6)):
        op = rng.random()
        if op < 0.4 and data:
            i = rng.randrange(len(data))
            data[i] ^= 1 << rng.randrange(8)
        elif op < 0.6 and data:
            data = data[: rng.randrange(len(data) + 1)]
        elif op < 0.8:
            other = rng.choice(seeds)
            data = data[: rng.randrange(len(data) + 1)] + other[rng.randrange(len(other) + 1) :]
        else:
            data[rng.randrange(len(data) + 1) : rng.randrange(len(data) + 1)] = rng.randbytes(rng.randrange(1, 8))
    return bytes(data)


def run_fuzz(cases: int, seed: int = 0, only: list[str] | None = None, case_limit_s: float = 1.0) -> int:
    names = only or list(TARGETS)
    unknown = [n for n in names if n not in TARGETS]
    if unknown:
        print(f"minave fuzz: unknown parser(s) {', '.join(unknown)}; expected {', '.join(TARGETS)}", file=sys.stderr)
        return 2
    failures = 0
    print(f"{'parser':12} {'cases':>8} {'crashes':>8} {'hangs':>6} {'slowest ms':>11} {'peak MiB':>9} {'s':>7}")
    for name in names:
        run, seeds = TARGETS[name]()
        rng = random.Random(seed)
        crashes = hangs = 0
        slowest = 0.0
        first_crash = None
        tracemalloc.start()
        t_start = time.perf_counter()
        for _ in range(cases):
            data = mutate(rng, seeds)
            t0 = time.perf_counter()
            try:
                run(data)
            except Exception as err:  # a crash is anything a parser does not document
                crashes += 1
                first_crash = first_crash or (data, repr(err))
            spent = time.perf_counter() - t0
            slowest = max(slowest, spent)
            if spent > case_limit_s:
                hangs += 1
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        elapsed = time.perf_counter() - t_start
        print(
            f"{name:12} {cases:8d} {crashes:8d} {hangs:6d} {slowest * 1e3:11.2f} {peak / 2**20:9.2f} {elapsed:7.1f}",
            flush=True,
        )
        if first_crash:
            print(f"  first crash: {first_crash[1]} on {first_crash[0][:80].hex()}")
        failures += crashes + hangs
    return 1 if failures else 0
