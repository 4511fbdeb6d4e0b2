"""Real ground-station clients against the daemon flying SITL: MAVProxy and MAVSDK."""

import asyncio
import os
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from autopilot.params import ParamRegistry
from sitl.runners.launch import stop_process
from sitl.runners.stand import CALIBRATION_FILE, on_stand
from sitl.sim.scenario import load_scenario
from tests.conftest import start_session, stop_session

pytestmark = pytest.mark.realtime  # against the wall clock (minave check)

MAVPROXY = Path(sys.executable).parent / "mavproxy.py"


class Console:
    """MAVProxy headless, commands on stdin, output collected by a reader thread."""

    def __init__(self, port: int, state_dir: Path, modules: str = "param,wp,cmdlong,mode,arm") -> None:
        self.proc = subprocess.Popen(
            [
                sys.executable,
                str(MAVPROXY),
                f"--master=udpin:127.0.0.1:{port}",
                "--default-modules=",
                f"--load-module={modules}",
                f"--state-basedir={state_dir}",
                "--nowait",
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            env=dict(os.environ, PYTHONUNBUFFERED="1"),
            cwd=state_dir,
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line)

    def send(self, command: str) -> None:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def expect(self, text: str, timeout: float = 20.0) -> str:
        deadline = time.monotonic() + timeout
        for line in self.seen:
            if text in line:
                self.seen.remove(line)
                return line
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.2)
            except queue.Empty:
                continue
            if text in line:
                return line
            self.seen.append(line)
        raise AssertionError(f"MAVProxy never printed {text!r}; last lines: {''.join(self.seen[-15:])}")

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.close()
            stop_process(self.proc)


@pytest.fixture
def session(tmp_path):
    s = start_session(tmp_path)
    yield s
    stop_session(s)


def test_mavproxy_connects_shows_and_sets_params_loads_a_mission_and_switches_modes(session, tmp_path):
    console = Console(session.gcs_port, tmp_path)
    try:
        console.expect("Received", 30)  # "Received N parameters"
        console.send("param show LYA_K_S")
        assert "1.5" in console.expect("LYA_K_S")
        console.send("param set LYA_K_S 1.6")
        for _ in range(10):  # the set is confirmed by PARAM_VALUE
            time.sleep(0.5)
            console.send("param show LYA_K_S")
            if "1.6" in console.expect("LYA_K_S"):
                break
        else:
            raise AssertionError("MAVProxy never showed LYA_K_S = 1.6")
        mission = tmp_path / "box.txt"
        mission.write_text(
            "QGC WPL 110\n"
            "0\t1\t0\t16\t0\t0\t0\t0\t19.510000\t-99.130000\t0\t1\n"
            "1\t0\t3\t16\t0\t0\t0\t0\t19.516000\t-99.130000\t100\t1\n"
            "2\t0\t3\t16\t0\t0\t0\t0\t19.516000\t-99.124000\t100\t1\n"
            "3\t0\t3\t17\t0\t0\t0\t0\t19.510000\t-99.124000\t100\t1\n"
        )
        console.send(f"wp load {mission}")
        console.expect("ACCEPTED", 20)
        console.send("mode LOITER")
        console.expect("LOITER", 10)
        console.send("mode AUTO")
        console.expect("AUTO", 10)
        console.send("arm throttle")
        console.expect("COMPONENT_ARM_DISARM: ACCEPTED", 10)
    finally:
        console.close()


def test_mavproxy_calibrates_the_gyros_and_the_level_of_a_board_on_the_stand(tmp_path):
    """MAVProxy's ``gyrocal`` and ``ahrstrim`` (MAV_CMD_PREFLIGHT_CALIBRATION param1 = 1, param5
    = 2) against the daemon, disarmed, with the simulator holding the aircraft level and still."""
    with on_stand(load_scenario("quick_line"), "lyapunov", tmp_path) as port:
        console = Console(port, tmp_path, modules="calibration,cmdlong")
        try:
            console.expect("online system 1", 30)
            time.sleep(0.5)  # a second of samples on the daemon's clock (the stand runs at 10x)
            console.send("gyrocal")
            console.expect("Gyro offsets", 10)
            console.send("ahrstrim")
            console.expect("Level trim", 10)
        finally:
            console.close()
    stored = ParamRegistry.parse_param_text((tmp_path / CALIBRATION_FILE).read_text())
    assert stored["AHRS_TRIM_X"] != 0.0 and stored["INS_GYROFFS_X"] != 0.0  # the model's seeded biases


def test_mavsdk_connects_reads_telemetry_and_uploads_a_mission(tmp_path):
    pytest.importorskip("mavsdk")
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk

    port = None
    s = None

    async def scenario():
        m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        await m.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await m.first_autopilot(timeout_s=20.0)
        from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
        from mavsdk.plugins.mission_raw import MissionItem

        telemetry = TelemetryAsync(system)
        # GLOBAL_POSITION_INT reads 0, 0 until the estimate has its first fix (as ArduPlane's)
        async for pos in telemetry.subscribe_position():
            if pos.latitude_deg != 0.0 or pos.longitude_deg != 0.0:
                assert abs(pos.latitude_deg - 19.51) < 0.05
                break
        async for att in telemetry.subscribe_attitude_euler():
            assert abs(att.roll_deg) < 45
            break
        async for mode in telemetry.subscribe_flight_mode():
            assert mode.name == "MISSION"  # MAVSDK maps ArduPlane AUTO to MISSION
            break

        # MAVSDK's 'mission' plugin does not speak ArduPilot's mission convention (item 0 = home);
        # ArduPilot users upload through 'mission_raw', as done here, then read it back.
        def item(seq, lat, lon, command=16, current=0):
            return MissionItem(
                seq, 6, command, current, 1, 0.0, 0.0, 0.0, 0.0, int(lat * 1e7), int(lon * 1e7), 100.0, 0
            )

        items = [
            item(0, 19.51, -99.13, current=1),
            item(1, 19.516, -99.13),
            item(2, 19.516, -99.124),
            item(3, 19.51, -99.124, command=17),
        ]
        raw = MissionRawAsync(system)
        await raw.upload_mission(items)
        back = await raw.download_mission()
        assert [i.command for i in back] == [16, 16, 16, 17] and back[2].y == int(-99.124 * 1e7)

    from sitl.runners.orchestrate import free_udp_port

    port = free_udp_port()
    s = start_session(tmp_path, gcs_url=f"udpout:127.0.0.1:{port}")
    try:
        asyncio.run(asyncio.wait_for(scenario(), 60))
    finally:
        stop_session(s)
