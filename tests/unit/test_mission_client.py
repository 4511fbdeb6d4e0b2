"""The ground station's mission download (autopilot/link/mission_client.py) against a
scripted vehicle: the list read back in order, retries counted, refusals named. The QGC
replay (tests/sitl/test_gcs_contract.py) and the view tests run it against the real daemon."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.link.mission_client import MissionDownloadError, mission_download

M = mavlink


class ScriptedVehicle:
    """Answers each request from a table; ``drop`` requests (by type) go unanswered once."""

    def __init__(self, items, drop=(), refuse_item=None):
        self.items, self.drop, self.refuse_item = items, list(drop), refuse_item
        self.pending, self.sent = [], []

    def send(self, msg):
        self.sent.append(msg.get_type())
        kind = msg.get_type()
        if kind in self.drop:
            self.drop.remove(kind)
            return
        if kind == "MISSION_REQUEST_LIST":
            self.pending.append(M.MAVLink_mission_count_message(255, 190, len(self.items), msg.mission_type))
        elif kind == "MISSION_REQUEST_INT":
            if msg.seq == self.refuse_item:
                self.pending.append(
                    M.MAVLink_mission_ack_message(255, 190, M.MAV_MISSION_INVALID_SEQUENCE, msg.mission_type)
                )
            else:
                x, y = self.items[msg.seq]
                self.pending.append(
                    M.MAVLink_mission_item_int_message(
                        255, 190, msg.seq, 0, 16, 0, 1, 0, 0, 0, 0, x, y, 100.0, msg.mission_type
                    )
                )

    def recv(self, accept, timeout_s):
        while self.pending:
            msg = self.pending.pop(0)
            if accept(msg):
                return msg
        return None


ITEMS = [(195100000, -991300000), (195110000, -991300000), (195110000, -991290000)]


@pytest.mark.parametrize(
    "mission_type", [M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY]
)
def test_reads_every_item_in_order_and_acks_the_list(mission_type):
    vehicle = ScriptedVehicle(ITEMS)
    got = mission_download(vehicle, mission_type)
    assert [(i.x, i.y) for i in got.items] == ITEMS and got.tries == 1
    assert vehicle.sent == ["MISSION_REQUEST_LIST"] + ["MISSION_REQUEST_INT"] * 3 + ["MISSION_ACK"]


def test_unanswered_requests_are_sent_again_and_counted():
    vehicle = ScriptedVehicle(ITEMS, drop=["MISSION_REQUEST_LIST", "MISSION_REQUEST_INT"])
    got = mission_download(vehicle, M.MAV_MISSION_TYPE_MISSION)
    assert len(got.items) == 3 and got.tries == 3  # the list twice, one item again


def test_a_refused_item_ends_the_download_naming_it():
    with pytest.raises(MissionDownloadError, match="item 1: got MISSION_ACK"):
        mission_download(ScriptedVehicle(ITEMS, refuse_item=1), M.MAV_MISSION_TYPE_MISSION)


def test_a_vehicle_that_never_counts_is_an_error_after_the_retries():
    vehicle = ScriptedVehicle(ITEMS, drop=["MISSION_REQUEST_LIST"] * 3)
    with pytest.raises(MissionDownloadError, match="after 3 requests"):
        mission_download(vehicle, M.MAV_MISSION_TYPE_MISSION, retries=2)
