"""The MNAV100CA codec: one table of packets, both directions, plus broken streams."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hal.codecs import mnav
from hal.codecs.simbus import Envelope, EnvelopeError, pack_envelope, unpack_envelope

SENSORS = mnav.MnavSensors((100, -200, -16384), (5, -6, 7), (4424, 328, 4915), (3000, 3000, 3001), 328, 6963)
CH8 = (32768, 32768, 16384, 32768, 8000, 32768, 32768, 32768)
GPS = mnav.MnavGps((1700, -3, 12), -991300000, 195100000, 100500, 345600000)

CASES = [
    ("S", mnav.MnavPacket(SENSORS, 1, CH8), mnav.SENSOR_LEN),
    ("N", mnav.MnavPacket(SENSORS, 1, CH8, GPS), mnav.GPS_LEN),
    ("S-unknown-byte", mnav.MnavPacket(SENSORS, 0x81, CH8, None, b"\x7f"), mnav.SENSOR_LEN),
    ("N-unknown-bytes", mnav.MnavPacket(SENSORS, 0, CH8, GPS, b"\x01\x02\x03\x04\x05\x06\x07"), mnav.GPS_LEN),
    ("SS", mnav.MnavServo((0x8000,) * 9), mnav.SERVO_LEN),
    ("SS-extremes", mnav.MnavServo((0, 65535, 1, 2, 3, 4, 5, 6, 7)), mnav.SERVO_LEN),
]


@pytest.mark.parametrize("name, packet, length", CASES, ids=[c[0] for c in CASES])
def test_encode_then_decode_is_identity_and_byte_exact(name, packet, length):
    data = mnav.encode(packet)
    assert len(data) == length and data[:2] == b"\x55\x55"
    assert mnav.checksum(data[2:-2]) == int.from_bytes(data[-2:], "big")
    assert mnav.decode(data) == packet
    assert mnav.encode(mnav.decode(data)) == data


def test_servo_worked_example_from_devices_md():
    data = mnav.encode(mnav.MnavServo((0x8000,) * 9))
    assert data == bytes.fromhex("55555353" + "8000" * 9 + "0526")


def test_layout_offsets_match_the_reference():
    data = mnav.encode(CASES[1][1])
    assert data[2:3] == b"N" and data[33:34] == b"G"
    assert int.from_bytes(data[3:5], "big", signed=True) == 100  # accel X, BE
    assert int.from_bytes(data[34:38], "little", signed=True) == 1700  # vel N, LE
    assert int.from_bytes(data[50:54], "little", signed=True) == 195100000  # latitude
    assert int.from_bytes(data[68:70], "big") == 32768  # ch1


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda b: b[:-1], "must be"),
        (lambda b: b[:-2] + bytes([b[-2] ^ 1, b[-1]]), "checksum"),
        (lambda b: b"\x55\x55X" + b[3:], "unknown packet type"),
        (lambda b: b[:33] + b"X" + b[34:], "checksum"),
    ],
)
def test_bad_packets_are_refused_with_a_reason(mutate, message):
    with pytest.raises(mnav.MnavError, match=message):
        mnav.decode(mutate(mnav.encode(CASES[1][1])))


def test_stream_parser_resynchronises_past_garbage_and_corruption():
    good = [mnav.encode(c[1]) for c in CASES[:4]]
    corrupt = bytearray(good[0])
    corrupt[10] ^= 0xFF
    stream = b"\x00\x55garbage\x55" + good[0] + bytes(corrupt) + b"\x55\x55\x55" + good[1] + good[2] + good[3]
    parser = mnav.DeviceStreamParser()
    out = []
    for i in range(0, len(stream), 7):  # arbitrary chunking
        out += parser.feed(stream[i : i + 7])
    assert out == [CASES[0][1], CASES[1][1], CASES[2][1], CASES[3][1]]
    assert parser.stats.bad_checksum >= 1 and parser.stats.bytes_discarded > 0


def test_truncated_packet_waits_for_the_rest():
    data = mnav.encode(CASES[1][1])
    parser = mnav.DeviceStreamParser()
    assert parser.feed(data[:40]) == []
    assert parser.feed(data[40:]) == [CASES[1][1]]


def test_host_parser_reads_servo_packets_only():
    parser = mnav.HostStreamParser()
    stream = mnav.encode(CASES[0][1]) + mnav.encode(CASES[4][1])
    assert parser.feed(stream) == [CASES[4][1]]


@given(st.binary(max_size=600))
def test_stream_parser_never_raises_and_stays_bounded(data):
    parser = mnav.DeviceStreamParser()
    for packet in parser.feed(data + mnav.encode(CASES[0][1])):
        assert isinstance(packet, mnav.MnavPacket)
    assert len(parser._buf) <= 4096


def test_engineering_values_quantise_within_one_count():
    s = mnav.sensors_from_engineering(
        (0.1, -0.2, -9.81), (0.01, -0.02, 0.3), (0.27, 0.02, 0.3), (25.0, 25.0, 25.0), 100.0, 17.0
    )
    eng = mnav.to_engineering(s)
    assert eng.airspeed_mps == pytest.approx(17.0, abs=80 / 32768)
    assert eng.pressure_alt_m == pytest.approx(100.0, abs=10000 / 32768)
    assert eng.accel_mps2[2] == pytest.approx(-9.81, abs=2 * 9.80665 / 32768)


def test_pulse_counts_mapping_round_trips():
    for pulse in (1000.0, 1234.5, 1500.0, 2000.0):
        assert mnav.counts_to_pulse(mnav.pulse_to_counts(pulse)) == pytest.approx(pulse, abs=0.02)


@pytest.mark.parametrize(
    "datagram, message",
    [
        (b"MNVB", "shorter"),
        (b"XXXX" + bytes(16), "magic"),
        (pack_envelope(Envelope(1, 2, b"abc"))[:-1], "length"),
    ],
)
def test_bus_envelope_refuses_bad_datagrams(datagram, message):
    with pytest.raises(EnvelopeError, match=message):
        unpack_envelope(datagram)


def test_bus_envelope_round_trips():
    env = Envelope(123456, 987654321, mnav.encode(CASES[0][1]), 3)
    assert unpack_envelope(pack_envelope(env)) == env


@pytest.mark.parametrize("accel_x_counts", [0x5300, 0x5353, 0x53FF])
def test_an_s_packet_whose_accel_x_starts_0x53_is_a_sensor_packet_not_a_servo_packet(accel_x_counts):
    """~+1.30 g along x (a launch) puts 0x53 in byte 3: the frame starts 55 55 53 53 like 'SS'."""
    sensors = SENSORS._replace(accel=(accel_x_counts, 0, -16384))
    data = mnav.encode(mnav.MnavPacket(sensors, 1, CH8))
    assert data[2:4] == b"SS"
    assert mnav.decode(data).sensors.accel[0] == accel_x_counts
    parser = mnav.DeviceStreamParser()
    packets = parser.feed(data) + parser.feed(data[:20]) + parser.feed(data[20:])
    assert [p.sensors.accel[0] for p in packets] == [accel_x_counts] * 2 and parser.stats.bad_type == 0


def test_an_n_packet_without_the_g_marker_keeps_its_imu_and_drops_its_gps():
    good = bytearray(mnav.encode(CASES[1][1]))
    good[33] = ord("X")
    body = bytes(good[2:-2])
    data = bytes(good[:-2]) + mnav.checksum(body).to_bytes(2, "big")
    packet = mnav.decode(data)
    assert packet.sensors == SENSORS and not packet.gps_valid
    assert mnav.encode(packet) == data  # still byte-exact
    from hal.clock import SteppedClock
    from hal.mnav import MnavBackend

    backend = MnavBackend(SteppedClock())
    backend.ingest(data, 10)
    assert backend.imu.read() is not None and backend.gnss.read().fix_type == 0


def test_an_all_zero_gps_block_is_no_fix():
    packet = mnav.MnavPacket(SENSORS, 1, CH8, mnav.MnavGps((0, 0, 0), 0, 0, 0, 0))
    from hal.clock import SteppedClock
    from hal.mnav import MnavBackend

    backend = MnavBackend(SteppedClock())
    backend.ingest(mnav.encode(packet), 10)
    assert not packet.gps_valid and backend.gnss.read().fix_type == 0


def test_the_sitl_board_without_its_magnetometer_reports_a_6_dof_imu():
    from hal.clock import SteppedClock
    from hal.codecs import mnav
    from hal.mnav import MnavBackend

    packet = mnav.encode(
        mnav.MnavPacket(
            mnav.sensors_from_engineering((0.0, 0.0, -9.8), (0.0, 0.0, 0.0), (0.3, 0.0, 0.4), (20.0,) * 3, 100.0, 17.0),
            0,
            (32768,) * 8,
            None,
        )
    )
    with_mag, without = MnavBackend(SteppedClock()), MnavBackend(SteppedClock(), magnetometer=False)
    for backend in (with_mag, without):
        backend.ingest(packet, 0)
    assert with_mag.imu.read().mag_gauss is not None and without.imu.read().mag_gauss is None


def test_a_second_daemon_on_the_same_simulated_bus_is_refused_and_says_why():
    # two daemons bound to one bus port (a start racing another for a free port) would each
    # receive some of the simulator's frames and answer them: the flight silently mixed
    import socket

    from hal.mnav import build_mnav_udp_board

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    first = build_mnav_udp_board(("127.0.0.1", port))
    try:
        with pytest.raises(OSError, match=f"MNAV bus 127.0.0.1:{port} cannot be bound.*one bus, one daemon"):
            build_mnav_udp_board(("127.0.0.1", port))
    finally:
        first.close()


def test_a_reply_s_relay_record_follows_the_servo_packet_which_stays_byte_exact():
    """The SITL bus carries the board's relays (the MNAV100CA has none) after the 'SS' packet:
    bit k for relay k; the MNAV bytes before it decode as they were sent."""
    from hal.codecs.simbus import FLAG_RELAYS, RELAYS, relay_mask, split_relays

    servo = mnav.encode(mnav.MnavServo((32768,) * 9))
    mask = relay_mask([True, False, True, False])
    assert mask == 0b101
    env = unpack_envelope(pack_envelope(Envelope(7, 1000, servo + RELAYS.pack(mask), FLAG_RELAYS)))
    payload, got = split_relays(env)
    assert payload == servo and got == 0b101 and mnav.decode_host(payload).channels == (32768,) * 9
    assert split_relays(Envelope(7, 1000, servo)) == (servo, None)  # a reply without the record
    with pytest.raises(EnvelopeError, match="relay record"):
        split_relays(Envelope(7, 1000, b"\x01", FLAG_RELAYS))
    with pytest.raises(EnvelopeError, match="exceed"):
        relay_mask([False] * 17)


def test_the_sitl_board_s_relays_reach_the_simulator_in_its_reply():
    """DO_SET_RELAY on the SITL board: the reply to the next frame carries it."""
    import socket

    from hal.codecs.simbus import split_relays
    from hal.mnav import build_mnav_udp_board

    sim = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sim.bind(("127.0.0.1", 0))
    sim.settimeout(2.0)
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    board = build_mnav_udp_board(("127.0.0.1", port), lockstep=True, spin_s=0.0)
    try:
        assert board.relays is not None and board.relays.count >= 1
        sim.sendto(pack_envelope(Envelope(1, 20_000, b"")), ("127.0.0.1", port))
        assert board.poll(1.0)
        board.relays.set(1, True)
        board.end_cycle()
        reply = unpack_envelope(sim.recv(2048))
        assert split_relays(reply)[1] == 0b10
    finally:
        board.close()
        sim.close()
