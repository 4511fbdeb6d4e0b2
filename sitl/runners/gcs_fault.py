"""The ground-station side of the ``gcs_link_loss`` fault: a pymavlink GCS on its own link to
the daemon that answers every daemon heartbeat with a GCS heartbeat, except while one of the
scenario's ``gcs_link_loss`` windows is open (sim time, read from the daemon's ATTITUDE
``time_boot_ms``, so its cadence follows the simulator in lockstep as in real time).
``minave sitl``, the fault bench and campaigns all get it through ``run_sitl``; a ground
station of your own on another link keeps talking, so the daemon sees the loss only on this one
when none is connected."""

from __future__ import annotations

import threading

__all__ = ["HeartbeatGcs"]


class HeartbeatGcs:
    def __init__(self, port: int, windows: list[tuple[float, float]]) -> None:
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
        self.windows = windows
        self.sim_s = 0.0
        self.stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def silent(self) -> bool:
        return any(start <= self.sim_s < end for start, end in self.windows)

    def _run(self) -> None:
        m = self.conn.mav
        while not self.stop:
            msg = self.conn.recv_match(blocking=True, timeout=0.2)
            if msg is None:
                continue
            if msg.get_type() == "ATTITUDE":
                self.sim_s = msg.time_boot_ms / 1000.0
            if msg.get_type() == "HEARTBEAT" and not self.silent():
                m.heartbeat_send(6, 8, 0, 0, 0)  # MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID

    def close(self) -> None:
        self.stop = True
        self.thread.join(timeout=2)
        self.conn.close()
