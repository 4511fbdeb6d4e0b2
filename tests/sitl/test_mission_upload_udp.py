"""A mission of the size a ground station plans, uploaded over UDP on 127.0.0.1 by a
pymavlink client to the daemon flying SITL: a 1000-item mission within 5 s, and downloaded
back unchanged."""

from __future__ import annotations

import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.runners.orchestrate import free_udp_port
from tests.conftest import recv, start_session, stop_session, upload

pytestmark = pytest.mark.realtime  # against the wall clock (minave check)

M = mavlink
UPLOAD_LIMIT_S = 5.0


def grid(count: int, lat0: float = 19.51, lon0: float = -99.13) -> list[tuple]:
    """Home and ``count - 1`` waypoints on a 30 x 30 grid, 40 m apart."""
    items = [(M.MAV_FRAME_GLOBAL_INT, 16, 0, 0, 0, 0, int(lat0 * 1e7), int(lon0 * 1e7), 0.0)]
    for k in range(count - 1):
        row, col = divmod(k, 30)
        lat_e7 = int((lat0 + 0.00036 * (row + 1)) * 1e7)
        lon_e7 = int((lon0 + 0.00038 * col) * 1e7)
        items.append((M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 16, 0, 0, 0, 0, lat_e7, lon_e7, 100.0))
    return items


def timed_upload(conn, items) -> tuple[object, float]:
    t0 = time.monotonic()
    ack = upload(conn, items)
    return ack, time.monotonic() - t0


def test_a_1000_item_mission_uploads_over_udp_within_5_s_and_downloads_back(tmp_path):
    port = free_udp_port()
    s = start_session(tmp_path, gcs_url=f"udpout:127.0.0.1:{port}")
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    try:
        assert recv(conn, "HEARTBEAT", 30) is not None
        items = grid(1000)
        ack, seconds = timed_upload(conn, items)
        print(f"1000-item mission upload over UDP: {seconds:.2f} s")
        assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED, ack
        assert seconds <= UPLOAD_LIMIT_S
        conn.mav.mission_request_list_send(1, 1, 0)
        count = recv(conn, "MISSION_COUNT", 5)
        assert count is not None and count.count == 1000
        for seq in (1, 500, 999):
            conn.mav.mission_request_int_send(1, 1, seq, 0)
            got = recv(conn, "MISSION_ITEM_INT", 5, lambda m, seq=seq: m.seq == seq)
            assert (got.x, got.y, got.z) == (items[seq][6], items[seq][7], items[seq][8])
    finally:
        conn.close()
        stop_session(s)
