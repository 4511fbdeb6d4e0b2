"""The client side of the MAVLink mission protocol: how a ground station reads a vehicle's
mission, fence or rally list (MISSION_REQUEST_LIST -> MISSION_COUNT, then MISSION_REQUEST_INT
-> MISSION_ITEM_INT for each item, then MISSION_ACK).

Sans-IO apart from a peer that can send a message and wait for one (``ftp_client.FtpPeer``'s
shape): the QGroundControl replay (``sitl/runners/gcs_replay.py``: the contract, with QGC's
retries) and the browser view (one try each poll) both download through ``mission_download``.
The list request is sent up to 1 + ``retries`` times, each waiting ``MISSION_ACK_TIMEOUT_S``;
an item request is re-sent after ``MISSION_ITEM_RETRY_S`` (the last try waits the full
timeout). Anything but the asked item in reply — a MISSION_ACK refusing, a legacy MISSION_ITEM,
another seq — ends the download with ``MissionDownloadError`` naming what came.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.link.ftp_client import FtpPeer

__all__ = [
    "MISSION_ACK_TIMEOUT_S",
    "MISSION_ITEM_RETRY_S",
    "MISSION_RETRIES",
    "MissionDownload",
    "MissionDownloadError",
    "mission_download",
]

M = mavlink
MISSION_ACK_TIMEOUT_S = 1.5  # QGroundControl's _ackTimeoutMilliseconds
MISSION_ITEM_RETRY_S = 0.25  # an unanswered item request is sent again after this
MISSION_RETRIES = 5  # QGroundControl's _maxRetryCount


class MissionDownloadError(Exception):
    """The vehicle did not give the list: no count, or not the item asked for."""


class MissionDownload(NamedTuple):
    items: list[Any]  # the MISSION_ITEM_INT messages, in seq order
    tries: int  # requests sent for the count, plus item requests sent again


def mission_download(
    peer: FtpPeer, mission_type: int, target: tuple[int, int] = (1, 1), retries: int = MISSION_RETRIES
) -> MissionDownload:
    """Read one list (``mission_type``: MAV_MISSION_TYPE_MISSION, _FENCE or _RALLY) and ack it."""
    sysid, compid = target
    tries, count = 0, None
    while count is None and tries <= retries:
        tries += 1
        peer.send(M.MAVLink_mission_request_list_message(sysid, compid, mission_type))
        count = peer.recv(
            lambda m: m.get_type() == "MISSION_COUNT" and m.mission_type == mission_type, MISSION_ACK_TIMEOUT_S
        )
    if count is None:
        raise MissionDownloadError(f"no MISSION_COUNT after {tries} requests")
    items = []
    for seq in range(count.count):
        reply = None
        for attempt in range(retries + 1):
            peer.send(M.MAVLink_mission_request_int_message(sysid, compid, seq, mission_type))
            reply = peer.recv(
                lambda m: (
                    m.get_type() in ("MISSION_ITEM_INT", "MISSION_ACK", "MISSION_ITEM")
                    and getattr(m, "mission_type", 0) == mission_type
                ),
                MISSION_ITEM_RETRY_S if attempt < retries else MISSION_ACK_TIMEOUT_S,
            )
            if reply is not None:
                break
            tries += 1
        if reply is None or reply.get_type() != "MISSION_ITEM_INT" or reply.seq != seq:
            raise MissionDownloadError(f"item {seq}: got {reply}")
        items.append(reply)
    peer.send(M.MAVLink_mission_ack_message(sysid, compid, M.MAV_MISSION_ACCEPTED, mission_type))
    return MissionDownload(items, tries)
