"""The mission protocol for the three stores it carries: mission (type 0), fence (1), rally (2).

Theory of operation
-------------------
Upload: MISSION_COUNT opens a transfer of its type on its channel (a new COUNT of that type
from the same ground station restarts it; the three types transfer independently, as
ArduPilot's do). One ground station uploads a type at a time, as in ArduPilot's
MissionItemProtocol: while one sysid/compid uploads, another's MISSION_COUNT and items of
that type are DENIED (whatever channel they come on), so two uploads never mix; a stalled
upload frees the type when it is cancelled. The vehicle asks for each item with
MISSION_REQUEST_INT, in order, keeping up to REQUEST_WINDOW requests ahead of the items it
has (the link is serviced once a loop, 100 Hz: one request at a time would cap an upload at
100 items/s, a 1000-item mission at 10 s; a ground station answers each request with its
item, as QGroundControl, MAVProxy and MAVSDK do). An item ahead of the one expected (one
before it was lost) is dropped; with no progress for MISSION_TIMEOUT_S on the vehicle clock
the window is asked again from the first missing item, and after MISSION_RETRIES the vehicle
gives up (OPERATION_CANCELLED, the old store kept). A COUNT
beyond the store's capacity is NO_SPACE, with the limit in the STATUSTEXT. Each item is
checked as it arrives, and the transfer goes on past a refused one, so that at its end one
STATUSTEXT names every refused item ("Mission refused: #3 cmd 84 (VTOL_TAKEOFF), #7 ...",
in MAVLink 2 chunks when long) and the ACK carries the first one's MAV_MISSION_RESULT; a
clean set is checked whole before it is installed. A refused upload leaves the store
unchanged.
Download is stateless: MISSION_REQUEST_LIST answers a COUNT, each request its item (always
MISSION_ITEM_INT, which QGroundControl requires). ArduPilot style: the mission's seq 0 is
home; fence and rally start at 0 with their first item. Outside a transfer a mission item
with current = 2 is a "fly here" (GUIDED), and seq 0 sets home, as ArduPilot does.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.link.channel import Channel
from autopilot.link.statustext import MAX_BYTES
from autopilot.link.streams import STREAM_BY_NAME
from autopilot.mission import (
    RELATIVE_FRAMES,
    Frame,
    MissionError,
    MissionItem,
    Result,
    command_name,
    frame_problem,
    no_space_text,
)

if TYPE_CHECKING:
    from autopilot.link.context import LinkContext

__all__ = [
    "MissionProtocol",
    "MissionStore",
    "Upload",
    "item_from_message",
    "MISSION_TIMEOUT_S",
    "MISSION_RETRIES",
    "REQUEST_WINDOW",
    "refusal_text",
]

M = mavlink
MISSION_TIMEOUT_S = 1.5
MISSION_RETRIES = 5
REQUEST_WINDOW = 8  # item requests outstanding during an upload
GUIDED_ITEM = 2  # MISSION_ITEM.current: fly to this point now
_INT_FRAME = {
    Frame.GLOBAL: Frame.GLOBAL_INT,
    Frame.GLOBAL_RELATIVE_ALT: Frame.GLOBAL_RELATIVE_ALT_INT,
    Frame.GLOBAL_TERRAIN_ALT: Frame.GLOBAL_TERRAIN_ALT_INT,
}


@dataclass(frozen=True)
class MissionStore:
    """One store: what a download reads, how an item and a whole upload are checked and
    installed (``install`` raises MissionError and returns the accepted summary)."""

    name: str
    items: Callable[[], tuple[MissionItem, ...]]
    check_item: Callable[[MissionItem, int], None]
    install: Callable[[list[MissionItem]], str]
    capacity: int  # items a COUNT may announce


@dataclass
class Upload:
    mission_type: int
    count: int
    peer: tuple[int, int]
    items: list[MissionItem] = field(default_factory=list)
    refused: list[tuple[MissionItem, MissionError]] = field(default_factory=list)
    requested_us: int = 0  # when the window was last asked for or moved on
    next_request: int = 0  # the next seq to ask for
    retries: int = 0


def refusal_text(store: str, refused: list[tuple[MissionItem, MissionError]]) -> str:
    """One text naming every refused item (an unsupported one by its command), as many as a
    chunked STATUSTEXT holds, then how many more."""
    parts = []
    for item, err in refused:
        if err.result == Result.UNSUPPORTED:
            parts.append(f"#{item.seq} {command_name(item.command)}")
        else:
            parts.append(f"#{item.seq} " + str(err).removeprefix(f"item {item.seq}: "))
    head = f"{store} refused: "
    text = head + ", ".join(parts)
    if len(text.encode()) <= MAX_BYTES:
        return text
    for shown in range(len(parts) - 1, 0, -1):
        text = head + ", ".join(parts[:shown]) + f" and {len(parts) - shown} more"
        if len(text.encode()) <= MAX_BYTES:
            return text
    return head + f"{len(parts)} items"


def item_from_message(msg: Any) -> MissionItem:
    """MISSION_ITEM (float degrees) or MISSION_ITEM_INT (degE7) as an item with an _INT frame."""
    if msg.get_type() == "MISSION_ITEM_INT":
        lat_e7, lon_e7 = int(msg.x), int(msg.y)
    else:
        lat_e7, lon_e7 = int(round(msg.x * 1e7)), int(round(msg.y * 1e7))
    return MissionItem(
        msg.seq,
        msg.command,
        _INT_FRAME.get(msg.frame, msg.frame),
        msg.param1,
        msg.param2,
        msg.param3,
        msg.param4,
        lat_e7,
        lon_e7,
        msg.z,
        msg.current,
        msg.autocontinue,
    )


class MissionProtocol:
    def __init__(self, core: LinkContext, stores: dict[int, MissionStore]) -> None:
        self.core = core
        self.stores = stores

    def _ack(self, ch: Channel, peer: tuple[int, int], result: int, mission_type: int) -> None:
        ch.send(M.MAVLink_mission_ack_message(peer[0], peer[1], result, mission_type))

    @staticmethod
    def _peer(msg: Any) -> tuple[int, int]:
        return msg.get_srcSystem(), msg.get_srcComponent()

    def _refuse(self, ch: Channel, peer: tuple[int, int], mission_type: int, err: MissionError) -> None:
        self._ack(ch, peer, err.result, mission_type)
        self.core.statustext(M.MAV_SEVERITY_WARNING, f"{self.stores[mission_type].name} refused: {err}")
        ch.transfers.pop(mission_type, None)

    def _upload_of(self, kind: int) -> tuple[Channel, Upload] | None:
        """The upload of this type in progress, on whichever channel it runs."""
        for each in self.core.channels:
            up = each.transfers.get(kind)
            if up is not None:
                return each, up
        return None

    def _deny_other(self, ch: Channel, peer: tuple[int, int], kind: int) -> bool:
        """Another ground station is uploading this type: DENIED, and True."""
        busy = self._upload_of(kind)
        if busy is None or busy[1].peer == peer:
            return False
        self._ack(ch, peer, M.MAV_MISSION_DENIED, kind)
        name = self.stores[kind].name
        owner = busy[1].peer
        self.core.statustext(M.MAV_SEVERITY_WARNING, f"{name} upload denied: {owner[0]}/{owner[1]} is uploading")
        return True

    # --- upload ------------------------------------------------------------------------------
    def on_count(self, ch: Channel, msg: Any, now_us: int) -> None:
        kind, peer = msg.mission_type, self._peer(msg)
        if kind not in self.stores:
            self._ack(ch, peer, M.MAV_MISSION_UNSUPPORTED, kind)
            return
        if self._deny_other(ch, peer, kind):
            return
        store = self.stores[kind]
        if msg.count > store.capacity:
            self._ack(ch, peer, M.MAV_MISSION_NO_SPACE, kind)
            self.core.statustext(
                M.MAV_SEVERITY_WARNING, f"{store.name} refused: {no_space_text(msg.count, store.capacity)}"
            )
            return
        busy = self._upload_of(kind)  # this ground station's own upload, perhaps on another channel
        if busy is not None:
            del busy[0].transfers[kind]
        if msg.count == 0:
            self._install(ch, peer, kind, [])
            return
        up = ch.transfers[kind] = Upload(kind, msg.count, peer)
        self._request(ch, up, now_us)

    def _request(self, ch: Channel, up: Upload, now_us: int) -> None:
        """Ask for the items after those received, up to REQUEST_WINDOW ahead."""
        up.requested_us = now_us
        up.next_request = max(up.next_request, len(up.items))
        while up.next_request < min(up.count, len(up.items) + REQUEST_WINDOW):
            ch.send(M.MAVLink_mission_request_int_message(up.peer[0], up.peer[1], up.next_request, up.mission_type))
            up.next_request += 1

    def poll(self, ch: Channel, now_us: int) -> None:
        for up in list(ch.transfers.values()):
            if now_us - up.requested_us < MISSION_TIMEOUT_S * 1e6:
                continue
            if up.retries >= MISSION_RETRIES:
                self._ack(ch, up.peer, M.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)
                name = self.stores[up.mission_type].name
                self.core.statustext(M.MAV_SEVERITY_WARNING, f"{name} upload timed out; old one kept")
                del ch.transfers[up.mission_type]
                continue
            up.retries += 1
            up.next_request = len(up.items)  # ask the window again from the first missing item
            self._request(ch, up, now_us)

    def on_item(self, ch: Channel, msg: Any, now_us: int) -> None:
        kind, peer = msg.mission_type, self._peer(msg)
        guided = kind == M.MAV_MISSION_TYPE_MISSION and msg.current == GUIDED_ITEM  # not an upload's
        if not guided and self._deny_other(ch, peer, kind):
            return
        up: Upload | None = ch.transfers.get(kind)
        if up is None or up.peer != peer:
            self._outside_transfer(ch, msg, peer)
            return
        if msg.seq != len(up.items):
            return  # a duplicate, or one after a lost item: the requests stand, the timeout re-asks
        item = item_from_message(msg)
        store = self.stores[up.mission_type]
        try:
            store.check_item(item, up.count)
        except MissionError as err:
            up.refused.append((item, err))  # the transfer goes on: the end names every one
        up.items.append(item)
        up.retries = 0
        if len(up.items) < up.count:
            self._request(ch, up, now_us)
            return
        del ch.transfers[up.mission_type]
        if up.refused:
            self._ack(ch, peer, up.refused[0][1].result, up.mission_type)
            self.core.statustext(M.MAV_SEVERITY_WARNING, refusal_text(store.name, up.refused))
            return
        self._install(ch, peer, up.mission_type, up.items)

    def _install(self, ch: Channel, peer: tuple[int, int], kind: int, items: list[MissionItem]) -> None:
        try:
            summary = self.stores[kind].install(items)
        except MissionError as err:
            self._refuse(ch, peer, kind, err)
            return
        self._ack(ch, peer, M.MAV_MISSION_ACCEPTED, kind)
        self.core.statustext(M.MAV_SEVERITY_INFO, summary)

    def _outside_transfer(self, ch: Channel, msg: Any, peer: tuple[int, int]) -> None:
        kind = msg.mission_type
        if kind == M.MAV_MISSION_TYPE_MISSION and msg.current == GUIDED_ITEM:
            item = item_from_message(msg)
            problem = frame_problem(item.frame)
            if problem:
                ok, text = False, f"guided item: {problem}"
            else:
                relative = item.frame in RELATIVE_FRAMES
                ok, text = self.core.vehicle.reposition(item.lat_deg, item.lon_deg, item.alt_m, relative)
            self._ack(ch, peer, M.MAV_MISSION_ACCEPTED if ok else M.MAV_MISSION_ERROR, kind)
            if not ok:
                self.core.statustext(M.MAV_SEVERITY_WARNING, f"Guided point refused: {text}")
            return
        if kind == M.MAV_MISSION_TYPE_MISSION and msg.seq == 0:
            item = item_from_message(msg)
            ok, text = self.core.vehicle.set_home(item.lat_deg, item.lon_deg, item.alt_m, item.frame)
            self._ack(ch, peer, M.MAV_MISSION_ACCEPTED if ok else M.MAV_MISSION_ERROR, kind)
            if not ok:
                self.core.statustext(M.MAV_SEVERITY_WARNING, f"Home refused: {text}")
            return
        self._ack(ch, peer, M.MAV_MISSION_DENIED, kind)

    # --- download ----------------------------------------------------------------------------
    def on_request_list(self, ch: Channel, msg: Any, now_us: int) -> None:
        kind, peer = msg.mission_type, self._peer(msg)
        if kind not in self.stores:
            self._ack(ch, peer, M.MAV_MISSION_UNSUPPORTED, kind)
            return
        ch.send(M.MAVLink_mission_count_message(peer[0], peer[1], len(self.stores[kind].items()), kind))

    def on_request(self, ch: Channel, msg: Any, now_us: int) -> None:
        kind, peer = msg.mission_type, self._peer(msg)
        if kind not in self.stores:
            self._ack(ch, peer, M.MAV_MISSION_UNSUPPORTED, kind)
            return
        items = self.stores[kind].items()
        if not 0 <= msg.seq < len(items):
            self._ack(ch, peer, M.MAV_MISSION_INVALID_SEQUENCE, kind)
            return
        it = items[msg.seq]
        current = 1 if kind == M.MAV_MISSION_TYPE_MISSION and msg.seq == self.core.vehicle.mission_current else 0
        ch.send(
            M.MAVLink_mission_item_int_message(
                peer[0],
                peer[1],
                it.seq,
                it.frame,
                it.command,
                current,
                it.autocontinue,
                it.param1,
                it.param2,
                it.param3,
                it.param4,
                it.lat_e7,
                it.lon_e7,
                it.alt_m,
                kind,
            )
        )

    def on_ack(self, ch: Channel, msg: Any, now_us: int) -> None:
        """The end of a download: nothing is pending on our side."""

    def on_clear_all(self, ch: Channel, msg: Any, now_us: int) -> None:
        kind = msg.mission_type
        if kind not in self.stores:
            self._ack(ch, self._peer(msg), M.MAV_MISSION_UNSUPPORTED, kind)
            return
        self._install(ch, self._peer(msg), kind, [])

    def on_set_current(self, ch: Channel, msg: Any, now_us: int) -> None:
        v = self.core.vehicle
        if v.set_mission_current(msg.seq):
            ch.send(STREAM_BY_NAME["MISSION_CURRENT"].build(self.core, now_us))
        else:
            self.core.statustext(M.MAV_SEVERITY_WARNING, f"Mission item {msg.seq} does not exist")
