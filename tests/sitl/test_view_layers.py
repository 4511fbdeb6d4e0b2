"""The view's map layers read from a real daemon: the mission and the fence over the mission
protocol (every mission type), the followed path over MAVLink FTP."""

import threading
import time

import pytest

pytest.importorskip("aiohttp")

from minave.view.server import VehicleLink  # noqa: E402
from minave.view.telemetry import Telemetry  # noqa: E402
from sitl.benches.runtime import bare_daemon  # noqa: E402
from sitl.runners.launch import stop_process  # noqa: E402
from sitl.runners.orchestrate import free_udp_port  # noqa: E402
from tests.conftest import upload  # noqa: E402

LAT, LON = 19.51, -99.13
WAYPOINTS = [(LAT + 0.001 * i, LON + 0.0005 * i) for i in range(4)]  # item 0 is home
FENCE = [(LAT - 0.01, LON - 0.01), (LAT - 0.01, LON + 0.01), (LAT + 0.01, LON + 0.01), (LAT + 0.01, LON - 0.01)]


def test_the_view_reads_the_mission_and_the_fence_it_draws(tmp_path):
    port = free_udp_port()
    proc = bare_daemon(tmp_path, port)
    telemetry = Telemetry()
    link = VehicleLink(f"udpout:127.0.0.1:{port}", telemetry, threading.Lock())
    try:
        deadline = time.monotonic() + 10
        while link.target is None and time.monotonic() < deadline:
            link.conn.mav.heartbeat_send(6, 8, 0, 0, 4)
            msg = link.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if msg is not None:
                link.fold_in(msg)
        assert link.target == (1, 1)
        items = [(0, 16, 0, 0, 0, 0, int(lat * 1e7), int(lon * 1e7), 100.0) for lat, lon in WAYPOINTS]
        assert upload(link.conn, items).type == 0
        fence = [(0, 5001, len(FENCE), 0, 0, 0, int(lat * 1e7), int(lon * 1e7), 0.0) for lat, lon in FENCE]
        assert upload(link.conn, fence, mission_type=1).type == 0
        link.read_layers()
        flat = [x for point in telemetry.mission_lla for x in point]
        assert flat == pytest.approx([x for point in WAYPOINTS[1:] for x in point], abs=1e-7)
        flat = [x for point in telemetry.fence_lla for x in point]
        assert flat == pytest.approx([x for point in FENCE for x in point], abs=1e-7)
        assert telemetry.path_lla == []  # no position yet: no home, so no path to draw
    finally:
        link.conn.close()
        stop_process(proc)
