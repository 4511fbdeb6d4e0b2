"""MAVLink log download in process: LOG_REQUEST_LIST / LOG_ENTRY, LOG_REQUEST_DATA / LOG_DATA,
LOG_ERASE and LOG_REQUEST_END against the daemon's log folder, on the vehicle clock."""

import os

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.daemon import BIN_LOG_FOLDER
from autopilot.link.log_protocol import DATA_LEN, PACKETS_PER_POLL
from autopilot.link.loopback import GroundStation
from tests.fakes import Harness

M = mavlink
T = (1, 1)  # target system, component


def _daemon(tmp_path, logs: dict[str, bytes], auto_arm: bool = False):
    folder = tmp_path / BIN_LOG_FOLDER  # where the daemon keeps its DataFlash logs, under [log] dir
    folder.mkdir(parents=True)
    for name, data in logs.items():
        (folder / name).write_bytes(data)
    h = Harness({"log": {"dir": str(tmp_path)}, "vehicle": {"auto_arm": auto_arm}})
    station = GroundStation.attach(h.daemon.adapter)
    h.run(0.5)
    station.pump()
    station.inbox.clear()
    return h, station, folder


def _download(h, station, log_id: int, ofs: int = 0, count: int = 0xFFFFFFFF, seconds: float = 5.0):
    station.send(M.MAVLink_log_request_data_message(*T, log_id, ofs, count))
    packets = []
    for _ in range(round(seconds / 0.01)):
        h.run(0.01)
        got = station.take("LOG_DATA")
        assert len(got) <= PACKETS_PER_POLL
        packets += got
        if packets and (packets[-1].count < DATA_LEN or sum(p.count for p in packets) >= count):
            break
    return packets


def _joined(packets) -> bytes:
    data = bytearray()
    for p in packets:
        assert p.ofs == len(data) + packets[0].ofs
        data += bytes(p.data[: p.count])
    return bytes(data)


def test_log_request_list_answers_one_entry_per_bin_file_oldest_first(tmp_path):
    first, second = os.urandom(1234), os.urandom(90 * 7)
    h, station, _ = _daemon(
        tmp_path, {"00000003.BIN": second, "00000001.BIN": first, "LASTLOG.TXT": b"3\r\n", "onboard.csv": b"x"}
    )
    station.send(M.MAVLink_log_request_list_message(*T, 0, 0xFFFF))
    h.run(0.1)
    entries = station.take("LOG_ENTRY")
    assert [(e.id, e.num_logs, e.last_log_num, e.size) for e in entries] == [(1, 2, 2, 1234), (2, 2, 2, 630)]
    assert all(e.time_utc > 1_600_000_000 for e in entries)
    h.close()


def test_log_request_list_with_no_logs_answers_num_logs_zero(tmp_path):
    h, station, _ = _daemon(tmp_path, {})
    station.send(M.MAVLink_log_request_list_message(*T, 0, 0xFFFF))
    h.run(0.1)
    assert [(e.id, e.num_logs) for e in station.take("LOG_ENTRY")] == [(0, 0)]
    h.close()


def test_a_whole_log_downloads_byte_identical_in_bounded_bursts_and_ends_short(tmp_path):
    data = os.urandom(100_003)
    h, station, _ = _daemon(tmp_path, {"00000001.BIN": b"other", "00000002.BIN": data})
    packets = _download(h, station, 2)
    assert _joined(packets) == data
    assert packets[-1].count == 100_003 % DATA_LEN and all(p.id == 2 for p in packets)
    h.close()


def test_a_log_ending_on_a_packet_boundary_ends_with_an_empty_packet(tmp_path):
    data = os.urandom(DATA_LEN * 30)
    h, station, _ = _daemon(tmp_path, {"00000001.BIN": data})
    packets = _download(h, station, 1)
    assert _joined(packets) == data and packets[-1].count == 0 and packets[-1].ofs == len(data)
    h.close()


def test_a_requested_range_is_sent_exactly_so_missing_chunks_can_be_asked_again(tmp_path):
    data = os.urandom(5000)
    h, station, _ = _daemon(tmp_path, {"00000001.BIN": data})
    packets = _download(h, station, 1, ofs=900, count=200)
    assert _joined(packets) == data[900:1100] and [p.count for p in packets] == [90, 90, 20]
    past_the_end = _download(h, station, 1, ofs=6000, count=90)
    assert [(p.ofs, p.count) for p in past_the_end] == [(6000, 0)]
    h.close()


def test_an_unknown_log_id_ends_at_once_with_an_empty_packet(tmp_path):
    h, station, _ = _daemon(tmp_path, {"00000001.BIN": b"abc"})
    assert [(p.id, p.count) for p in _download(h, station, 9)] == [(9, 0)]
    h.close()


def test_log_request_end_stops_a_download(tmp_path):
    h, station, _ = _daemon(tmp_path, {"00000001.BIN": os.urandom(200_000)})
    station.send(M.MAVLink_log_request_data_message(*T, 1, 0, 0xFFFFFFFF))
    h.run(0.05)
    station.send(M.MAVLink_log_request_end_message(*T))
    h.run(0.05)
    station.take("LOG_DATA")
    h.run(0.2)
    assert station.take("LOG_DATA") == []
    h.close()


def test_log_erase_is_refused_while_armed_and_removes_every_log_when_disarmed(tmp_path):
    h, station, folder = _daemon(tmp_path, {"00000001.BIN": b"a", "00000002.BIN": b"b", "LASTLOG.TXT": b"2"}, True)
    assert h.vehicle.armed
    station.send(M.MAVLink_log_erase_message(*T))
    h.run(0.1)
    assert "Log erase refused: armed" in [m.text for m in station.take("STATUSTEXT")]
    assert {"00000001.BIN", "00000002.BIN"} <= {p.name for p in folder.glob("*.BIN")}  # kept (beside the armed log)
    h.close()
    h, station, folder = _daemon(tmp_path / "disarmed", {"00000001.BIN": b"a", "LASTLOG.TXT": b"1"})
    station.send(M.MAVLink_log_erase_message(*T))
    h.run(0.1)
    assert "Logs erased: 1" in [m.text for m in station.take("STATUSTEXT")]
    assert not list(folder.glob("*.BIN")) and not (folder / "LASTLOG.TXT").exists()
    h.close()


class LossyPeer:
    """A stepped peer that loses every ``nth`` LOG_DATA, as a radio link would."""

    def __init__(self, peer, nth: int) -> None:
        self.peer, self.nth, self.seen = peer, nth, 0

    def send(self, msg) -> None:
        self.peer.send(msg)

    def recv(self, accept, timeout_s):
        def keep(m):
            if m.get_type() == "LOG_DATA":
                self.seen += 1
                if self.seen % self.nth == 0:
                    return False
            return accept(m)

        return self.peer.recv(keep, timeout_s)


def test_the_client_lists_and_downloads_a_log_asking_again_for_the_chunks_lost(tmp_path):
    from autopilot.link.log_client import log_download, log_list
    from sitl.runners.gcs_replay import SteppedPeer

    data = os.urandom(50_000)
    h, station, _ = _daemon(tmp_path, {"00000001.BIN": b"first", "00000002.BIN": data})
    peer = LossyPeer(SteppedPeer(station, h.run, lambda: h.now_us / 1e6), nth=7)
    entries = log_list(peer)
    assert [(e.id, e.size) for e in entries] == [(1, 5), (2, 50_000)]
    got, retries = log_download(peer, entries[-1])
    assert got == data and retries > 0
    h.close()


def test_ranges_asked_at_once_for_the_log_being_sent_are_each_sent_in_turn(tmp_path):
    data = os.urandom(5000)
    h, station, _ = _daemon(tmp_path, {"00000001.BIN": data})
    for ofs, count in ((0, 180), (900, 90), (4950, 0xFFFFFFFF)):  # MAVProxy asks for its missing ranges so
        station.send(M.MAVLink_log_request_data_message(*T, 1, ofs, count))
    h.run(0.2)
    packets = station.take("LOG_DATA")
    assert [(p.ofs, p.count) for p in packets] == [(0, 90), (90, 90), (900, 90), (4950, 50)]
    assert all(bytes(p.data[: p.count]) == data[p.ofs : p.ofs + p.count] for p in packets)
    h.close()


def test_the_logs_the_daemon_writes_are_the_logs_it_lists_and_sends(tmp_path):
    """The DataFlash writer and the log protocol agree on the folder: a flight's own .BIN is listed
    and downloads byte for byte (not a folder the writer never fills)."""
    h = Harness({"log": {"dir": str(tmp_path)}, "vehicle": {"auto_arm": True}})
    station = GroundStation.attach(h.daemon.adapter)
    h.run(3.0)  # armed at once: a log opened at arming, handed to the disk each second
    station.pump()
    station.inbox.clear()
    station.send(M.MAVLink_log_request_list_message(*T, 0, 0xFFFF))
    h.run(0.1)
    entries = station.take("LOG_ENTRY")
    assert len(entries) == 1 and entries[0].size > 0, entries
    on_disk = sorted(tmp_path.rglob("*.BIN"))
    assert len(on_disk) == 1 and on_disk[0].stat().st_size >= entries[0].size
    sent = _joined(_download(h, station, entries[0].id, 0, entries[0].size))
    assert sent == on_disk[0].read_bytes()[: entries[0].size]
    h.close()
