"""Hypothesis drives random, interleaved ground-station traffic through the link core in
process: fence, rally and mission uploads of every type at once (abandoned, duplicated,
out of order, hostile), FTP sessions and bursts, parameter sets, requests and commands.

Invariants after every step: no handler failed (hostile input is refused where it enters),
no task fault, the stores change only when an upload is ACCEPTED, FTP sessions stay within
their bound, transfers per channel stay one per type, and the outbox stays bounded."""

from __future__ import annotations

import struct

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.link.channel import OUTBOX_DEPTH
from autopilot.link.ftp import MAX_SESSIONS
from autopilot.link.loopback import GroundStation
from tests.fakes import Harness

M = mavlink
T = (1, 1)
values = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32), st.integers(-(2**24), 2**24).map(float))
commands = st.sampled_from([5000, 5001, 5002, 5003, 5004, 5100, 16, 17, 20, 177, 178, 999])
names = st.sampled_from([b"@PARAM/param.pck", b"/", b"../x", b"flight.tlog", b"new.bin", b"log", b"\xff\xfe", b""])


class LinkTraffic(RuleBasedStateMachine):
    @initialize()
    def start(self) -> None:
        self.h = Harness({"path": {"type": "line", "bearing_deg": 0.0, "length_m": 20000.0}})
        self.h.run(2.0)
        self.gcs = GroundStation.attach(self.h.daemon.adapter)
        self.core = self.h.daemon.adapter.core
        self.accepted = {0: 0, 1: 0, 2: 0}
        self.stores = self._stores()

    def _stores(self) -> tuple:
        v = self.h.vehicle
        return (v.mission.items, v.fence_items(), v.rally_items())

    def teardown(self) -> None:
        if hasattr(self, "h"):
            self.h.close()

    def _step(self, seconds: float = 0.02) -> None:
        self.h.run(seconds)
        for msg in self.gcs.pump():
            if msg.get_type() == "MISSION_ACK" and msg.type == M.MAV_MISSION_ACCEPTED:
                self.accepted[msg.mission_type] += 1
        self.gcs.inbox.clear()

    @rule(kind=st.sampled_from([0, 1, 2, 3]), count=st.integers(0, 8))
    def count(self, kind: int, count: int) -> None:
        self.gcs.send(M.MAVLink_mission_count_message(*T, count, kind))
        self._step()

    @rule(
        kind=st.sampled_from([0, 1, 2]),
        seq=st.integers(-1, 9),
        command=commands,
        frame=st.sampled_from([0, 3, 5, 6, 2, 11]),
        p1=values,
        lat=st.one_of(st.integers(-(2**31), 2**31 - 1), st.just(195000000)),
        lon=st.one_of(st.integers(-(2**31), 2**31 - 1), st.just(-991000000)),
        alt=values,
        current=st.sampled_from([0, 1, 2, 3]),
    )
    def item(self, kind, seq, command, frame, p1, lat, lon, alt, current) -> None:
        self.gcs.send(
            M.MAVLink_mission_item_int_message(
                *T, max(seq, 0), frame, command, current, 1, p1, 0, 0, 0, lat, lon, alt, kind
            )
        )
        self._step()

    @rule(opcode=st.integers(0, 20), session=st.integers(0, 8), offset=st.integers(0, 2**20), name=names)
    def ftp(self, opcode, session, offset, name) -> None:
        payload = struct.pack("<HBBBBBBI", 1, session, opcode, len(name), 0, 0, 0, offset) + name
        self.gcs.send(M.MAVLink_file_transfer_protocol_message(0, *T, payload.ljust(251, b"\0")))
        self._step()

    @rule(
        name=st.sampled_from([b"FENCE_ENABLE", b"FENCE_ACTION", b"FENCE_TYPE", b"RCMAP_ROLL", b"NAV_LAW"]), value=values
    )
    def param_set(self, name, value) -> None:
        self.gcs.send(M.MAVLink_param_set_message(*T, name, value, M.MAV_PARAM_TYPE_REAL32))
        self._step()

    @rule(
        command=st.sampled_from([176, 20, 300, 512, 511, 207, 192, 31999, 400, 179]),
        p1=values,
        p2=values,
    )
    def command(self, command, p1, p2) -> None:
        self.gcs.send(M.MAVLink_command_long_message(*T, command, 0, p1, p2, 0, 0, p1, p2, 0))
        self._step()

    @rule(seconds=st.sampled_from([0.1, 1.6]))
    def wait(self, seconds) -> None:
        self._step(seconds)

    @invariant()
    def contained(self) -> None:
        if not hasattr(self, "h"):
            return
        assert self.core.handler_errors == 0
        assert not self.h.vehicle.fault_counts, self.h.vehicle.fault_counts
        assert len(self.core.ftp.sessions) <= MAX_SESSIONS
        for ch in self.core.channels:
            assert set(ch.transfers) <= {0, 1, 2} and len(ch.outbox) <= OUTBOX_DEPTH
        now = self._stores()
        for kind in (0, 1, 2):
            if now[kind] != self.stores[kind]:
                assert self.accepted[kind] > 0, f"store {kind} changed without an ACCEPTED upload"
        self.stores = now
        self.accepted = {0: 0, 1: 0, 2: 0}


LinkTraffic.TestCase.settings = settings(
    max_examples=25, stateful_step_count=20, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
test_link_traffic = LinkTraffic.TestCase
