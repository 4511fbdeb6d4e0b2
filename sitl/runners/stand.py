"""The ground calibration before a SITL flight: the board on a level stand, as a user does it.

Theory of operation
-------------------
An accelerometer's bias cannot be told from a tilt in flight (``autopilot.estimation.
calibration``); an ArduPlane user calibrates the gyros and the level once on the ground and the
board keeps the result as parameters. ``calibrate_on_stand`` does the same for a simulated
board: the simulator runs the scenario with its seed (so the sensors have the biases they will
have in the flight) with the aircraft held level and still (``minave simulator --stand``,
lockstep held to ``STAND_SPEEDUP`` x real time); the real daemon, disarmed, answers a ground
station (pymavlink) that waits for ``STAND_SETTLE_S`` of the daemon's clock and then sends
MAV_CMD_PREFLIGHT_CALIBRATION twice, gyro (param1 = 1) then level (param5 = 2), as Mission
Planner's buttons do. The daemon stores the result in its parameter file, which the flight's
daemon then loads: nothing the simulator knows of its biases reaches the daemon except through
its sensors.
"""

from __future__ import annotations

import contextlib
import dataclasses
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.estimation.calibration import GYRO_OFFSET_NAMES, TRIM_NAMES
from autopilot.params import ParamRegistry
from sitl.runners.gcs_replay import UdpPeer
from sitl.runners.launch import daemon_command, daemon_env, simulator_command, stop_process
from sitl.sim.scenario import Scenario

__all__ = ["calibrate_on_stand", "on_stand", "StandError", "CALIBRATION_FILE"]

CALIBRATION_FILE = "calibration.param"  # the board's parameter file, in the run's folder
STAND_SPEEDUP = 10.0  # the stand's frames, held to this multiple of real time
STAND_DURATION_S = 120.0  # of the simulator's clock: far longer than the calibrations take
STAND_SETTLE_S = 1.5  # of the daemon's clock before the first calibration (its window is 1 s)
REPLY_TIMEOUT_S = 10.0  # wall clock, for the heartbeat and each acknowledgement


class StandError(RuntimeError):
    """The calibration on the stand did not complete; the message says which step."""


@contextlib.contextmanager
def on_stand(sc: Scenario, law: str, out: Path, seed: int | None = None) -> Iterator[int]:
    """The daemon, disarmed, with the simulator holding ``sc``'s aircraft on the stand; yields
    the UDP port its MAVLink goes to (``udpin:127.0.0.1:PORT`` for a ground station). The
    daemon's parameter file is ``out/CALIBRATION_FILE``. Both processes end on leaving."""
    from sitl.runners.orchestrate import DaemonSupervisor, daemon_config, free_udp_port, state_file_for

    stand = out / "stand"
    stand.mkdir(parents=True, exist_ok=True)
    (stand / "stop").unlink(missing_ok=True)
    bus_port, gcs_port = free_udp_port(), free_udp_port()
    config = daemon_config(sc, law, stand, bus_port, f"udpout:127.0.0.1:{gcs_port}", False, True)
    config = dataclasses.replace(
        config,
        params=dataclasses.replace(config.params, file=str(out / CALIBRATION_FILE)),
        vehicle=dataclasses.replace(config.vehicle, initial_mode="MANUAL", auto_arm=False),
    )
    (stand / "daemon.toml").write_text(config.to_toml())
    sim_cmd = simulator_command(
        sc.source,
        bus_port,
        stand,
        STAND_DURATION_S,
        seed=seed,
        lockstep=True,
        paced=True,
        speedup=STAND_SPEEDUP,
        stand=True,
    )
    daemon = DaemonSupervisor(daemon_command(stand / "daemon.toml"), daemon_env(), stand, echo=False)
    sim = None
    try:
        daemon.start()
        sim = subprocess.Popen(sim_cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=daemon_env())
        yield gcs_port
    finally:
        (stand / "stop").touch()
        if sim is not None:
            try:
                sim.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
        stop_process(sim)
        daemon.stop()
        state_file_for(stand, bus_port).unlink(missing_ok=True)


def calibrate_on_stand(sc: Scenario, law: str, out: Path, seed: int | None = None) -> dict[str, float]:
    """Calibrate the gyros and the level of the board that will fly ``sc``; the stored values
    (also in ``out/CALIBRATION_FILE``, which the flight's daemon is to load)."""
    param_file = out / CALIBRATION_FILE
    param_file.unlink(missing_ok=True)
    with on_stand(sc, law, out, seed) as gcs_port:
        peer = UdpPeer(f"udpin:127.0.0.1:{gcs_port}")
        try:
            _wait_settled(peer)
            for step, params in (("gyro", (1, 0, 0, 0, 0, 0, 0)), ("level", (0, 0, 0, 0, 2, 0, 0))):
                _calibrate(peer, step, params)
        finally:
            peer.close()
    if not param_file.exists():
        raise StandError(f"the daemon wrote no parameter file ({param_file})")
    stored = ParamRegistry.parse_param_text(param_file.read_text(), str(param_file))
    return {name: stored[name] for name in (*GYRO_OFFSET_NAMES, *TRIM_NAMES)}


def _wait_settled(peer: UdpPeer) -> None:
    """Until the daemon's clock has run ``STAND_SETTLE_S`` (its SYSTEM_TIME's boot time)."""
    deadline = time.monotonic() + REPLY_TIMEOUT_S
    while time.monotonic() < deadline:
        msg = peer.recv(lambda m: m.get_type() in ("SYSTEM_TIME", "ATTITUDE"), 1.0)
        if msg is not None and msg.time_boot_ms >= STAND_SETTLE_S * 1000:
            return
    raise StandError(f"the daemon on the stand sent no clock past {STAND_SETTLE_S} s in {REPLY_TIMEOUT_S} s")


def _calibrate(peer: UdpPeer, step: str, params: tuple[int, ...]) -> None:
    peer.send(peer.mav.command_long_encode(1, 1, mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, *params))
    ack = peer.recv(
        lambda m: m.get_type() == "COMMAND_ACK" and m.command == mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, REPLY_TIMEOUT_S
    )
    if ack is None:
        raise StandError(f"{step} calibration: no acknowledgement in {REPLY_TIMEOUT_S} s")
    if ack.result != mavlink.MAV_RESULT_ACCEPTED:
        text = peer.recv(lambda m: m.get_type() == "STATUSTEXT", 1.0)
        reason = text.text if text is not None else "no reason sent"
        raise StandError(f"{step} calibration refused (MAV_RESULT {ack.result}): {reason}")
