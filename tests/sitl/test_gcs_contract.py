"""The ground stations people fly with, against the real daemon flying SITL over UDP: the
QGroundControl and Mission Planner connect sequences replayed with their timeouts, MAVProxy's
ftp, param ftp, fence and rally modules, MAVSDK's Ftp plugin, and flights into a fence and
home to a rally point."""

from __future__ import annotations

import asyncio
import math
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission import read_wpl
from sitl.runners.gcs_replay import UdpPeer, mission_planner_connect, qgc_connect
from sitl.runners.orchestrate import FENCE_FILE, RALLY_FILE, free_udp_port
from tests.conftest import recv, start_session, stop_session, wait_for
from tests.sitl.test_gcs_clients import Console

pytestmark = pytest.mark.realtime  # against the wall clock (minave check)

M = mavlink


@pytest.fixture
def udp_session(tmp_path):
    port = free_udp_port()
    s = start_session(tmp_path, gcs_url=f"udpout:127.0.0.1:{port}")
    peer = UdpPeer(f"udpin:127.0.0.1:{port}")
    yield s, peer
    peer.close()
    stop_session(s)


def test_qgc_connect_sequence_completes_against_the_daemon_with_no_error_or_retry(udp_session):
    _, peer = udp_session
    replay = qgc_connect(peer)
    assert replay.retries == 0, replay.steps
    assert len(replay.params) > 100 and replay.counts[1] == 0 and replay.counts[2] == 0


def test_mission_planner_connect_reads_banner_version_and_parameters(udp_session):
    _, peer = udp_session
    replay = mission_planner_connect(peer)
    assert replay.banner and "minave V" in replay.banner[0]
    assert replay.retries == 0


def test_mavproxy_ftp_lists_and_gets_the_logs_and_fetches_params_over_ftp(tmp_path):
    s = start_session(tmp_path / "run")
    console = Console(s.gcs_port, tmp_path)
    try:
        console.expect("Received", 30)
        console.send("module load ftp")
        time.sleep(2.0)
        console.send("param ftp")
        console.expect("parameters (ftp)", 20)
        console.send("ftp list /")
        console.expect("flight.tlog", 15)
        time.sleep(1.0)
        console.send(f"ftp get /onboard.csv {tmp_path / 'onboard.csv'}")
        console.expect("Wrote", 30)
        got = (tmp_path / "onboard.csv").read_text()
        assert got.startswith("t_s,") and len(got.splitlines()) > 5
    finally:
        console.close()
        stop_session(s)


def _square_wpl(path, lat0: float, lon0: float, half_deg: float) -> None:
    rows = ["QGC WPL 110"]
    corners = [(half_deg, -half_deg), (half_deg, half_deg), (-half_deg, half_deg), (-half_deg, -half_deg)]
    for i, (dlat, dlon) in enumerate(corners):
        rows.append(f"{i}\t0\t0\t5001\t4\t0\t0\t0\t{lat0 + dlat:.7f}\t{lon0 + dlon:.7f}\t0\t1")
    path.write_text("\n".join(rows) + "\n")


def test_mavproxy_fence_load_and_rally_load_reach_the_daemon(tmp_path):
    run = tmp_path / "run"
    s = start_session(run)
    console = Console(s.gcs_port, tmp_path)
    try:
        console.expect("Received", 30)
        console.send("module load fence")
        console.send("module load rally")
        time.sleep(2.0)
        fence = tmp_path / "fence.txt"
        _square_wpl(fence, 19.51, -99.13, 0.01)
        console.send(f"fence load {fence}")
        rally = tmp_path / "rally.txt"
        rally.write_text("QGC WPL 110\n0\t0\t3\t5100\t0\t0\t0\t0\t19.515\t-99.13\t90\t0\n")  # as `rally save` writes
        console.send(f"rally load {rally}")
        assert wait_for(lambda: (run / FENCE_FILE).exists() and (run / RALLY_FILE).exists(), 20)
        fence_items = read_wpl(run / FENCE_FILE)
        assert [i.command for i in fence_items] == [5001] * 4 and fence_items[0].param1 == 4.0
        (point,) = read_wpl(run / RALLY_FILE)
        assert point.command == 5100 and abs(point.lat_deg - 19.515) < 1e-6 and point.alt_m == 90.0
    finally:
        console.close()
        stop_session(s)


def test_mavproxys_legacy_rally_altitude_in_millimetres_is_refused_with_its_reason(tmp_path):
    """MAVProxy's loader for the old RALLY format sends its altitude x 1000: refused, not flown."""
    run = tmp_path / "run"
    s = start_session(run)
    console = Console(s.gcs_port, tmp_path)
    try:
        console.expect("Received", 30)
        console.send("module load rally")
        time.sleep(2.0)
        rally = tmp_path / "rally.txt"
        rally.write_text("RALLY 19.515 -99.13 90 0 0 0\n")
        console.send(f"rally load {rally}")
        assert "altitude 90000 m" in console.expect("Rally refused", 20)
        assert not (run / RALLY_FILE).exists()
    finally:
        console.close()
        stop_session(s)


def test_mavsdk_ftp_plugin_lists_and_downloads_the_tlog(tmp_path):
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.ftp import FtpAsync

    port = free_udp_port()
    s = start_session(tmp_path / "run", gcs_url=f"udpout:127.0.0.1:{port}")
    local = tmp_path / "down"
    local.mkdir()

    async def scenario():
        m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        await m.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await m.first_autopilot(timeout_s=20.0)
        ftp = FtpAsync(system)
        listing = await ftp.list_directory("/")
        names = {entry.name for entry in listing.entries}
        assert {"flight.tlog", "@PARAM", "daemon.toml"} <= names
        async for _progress in ftp.download("/flight.tlog", str(local), True):
            pass

    try:
        asyncio.run(asyncio.wait_for(scenario(), 60))
        assert (local / "flight.tlog").stat().st_size > 1000
    finally:
        stop_session(s)


def test_a_flight_into_the_fence_breaches_and_returns_home(tmp_path):
    from pymavlink import mavutil

    port = free_udp_port()
    s = start_session(tmp_path, gcs_url=f"udpout:127.0.0.1:{port}")
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    try:
        assert recv(conn, "HEARTBEAT", 20) is not None
        for name, value in (("FENCE_TYPE", 2), ("FENCE_RADIUS", 150.0), ("FENCE_ENABLE", 1)):
            conn.mav.param_set_send(1, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
            assert recv(conn, "PARAM_VALUE", 5, lambda m, n=name: m.param_id == n).param_value == value
        texts: list[str] = []  # every STATUSTEXT on the way: the breach's may come before its FENCE_STATUS

        def noting_texts(condition):
            def check(m) -> bool:
                if m.get_type() == "STATUSTEXT":
                    texts.append(m.text)
                    return False
                return condition(m)

            return check

        status = recv(conn, ["FENCE_STATUS", "STATUSTEXT"], 60, noting_texts(lambda m: m.breach_status == 1))
        assert status is not None and status.breach_type == 3
        rtl = noting_texts(lambda m: m.get_srcComponent() == 1 and m.custom_mode == 11)
        assert recv(conn, ["HEARTBEAT", "STATUSTEXT"], 10, rtl) is not None
        breach = "Fence breach: boundary"
        assert breach in texts or recv(conn, "STATUSTEXT", 3, lambda m: m.text == breach) is not None, texts
        cleared = recv(conn, "FENCE_STATUS", 90, lambda m: m.breach_status == 0)
        assert cleared is not None, "RTL never brought it back inside the fence"
    finally:
        conn.close()
        stop_session(s)


def test_rtl_flies_to_a_rally_point_closer_than_home(tmp_path):
    from pymavlink import mavutil

    port = free_udp_port()
    s = start_session(tmp_path, gcs_url=f"udpout:127.0.0.1:{port}")
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    try:
        pos = recv(conn, "GLOBAL_POSITION_INT", 20, lambda m: m.lat != 0)
        assert pos is not None
        lat, lon = 19.513, -99.13  # on quick_line's path, ~330 m north of its start
        conn.mav.mission_count_send(1, 1, 1, 2)
        req = recv(conn, "MISSION_REQUEST_INT", 5, lambda m: m.mission_type == 2)
        assert req is not None
        conn.mav.mission_item_int_send(
            1, 1, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 5100, 0, 1, 0, 0, 0, 0, int(lat * 1e7), int(lon * 1e7), 120, 2
        )
        assert recv(conn, "MISSION_ACK", 5).type == M.MAV_MISSION_ACCEPTED

        def rally_distance_m() -> float:
            p = recv(conn, "GLOBAL_POSITION_INT", 2)
            north = (lat - p.lat * 1e-7) * 111_320.0
            east = (lon - p.lon * 1e-7) * 111_320.0 * math.cos(math.radians(lat))
            return math.hypot(north, east)

        # the line passes it: RTL once it is nearer the rally point than home
        assert wait_for(lambda: rally_distance_m() < 120.0, 60), "never came near the rally point"
        conn.mav.command_long_send(1, 1, M.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0, 0)
        assert recv(conn, "STATUSTEXT", 5, lambda m: "rally point 1" in m.text) is not None
        time.sleep(20.0)  # a turn and a half of orbiting
        distances = [rally_distance_m() for _ in range(10)]
        assert max(distances) < 300.0, distances  # orbiting the rally point (LOITER_RAD 120 m)
        nav = recv(conn, "NAV_CONTROLLER_OUTPUT", 2)
        pos = recv(conn, "GLOBAL_POSITION_INT", 2)
        assert abs(nav.alt_error + pos.relative_alt / 1000.0 - 120.0) < 5.0  # climbing to its altitude
    finally:
        conn.close()
        stop_session(s)
