"""The daemon's own word on its state, heard on a MAVLink link of its own to the simulator.

A person throws the aircraft some seconds after it is armed, and a flight that has landed is
over once the autopilot has disarmed: both come from what the daemon reports, its HEARTBEAT's
armed flag and its EXTENDED_SYS_STATE's landed state, as a ground station reads them. The
watch drains a non-blocking UDP socket once a frame and decodes only those two messages
(their ids read from the MAVLink 2 header first), so a frame's cost is a few system calls. In
lockstep what the daemon says reaches the watch within the frame it was said in or the next
(the daemon's clock is the simulator's), so the times are sim times, to the HEARTBEAT's
period (1 s) for the arming and the disarm.

It also speaks, as a ground station's pilot would, once: a scenario's go-around
(``go_around_below_m``) sends MAV_CMD_DO_GO_AROUND the first time the aircraft, having
climbed above ``GO_AROUND_ARMED_M``, comes below that height still in the air.
"""

from __future__ import annotations

import socket

__all__ = ["VehicleWatch"]

HEARTBEAT_ID = 0
EXTENDED_SYS_STATE_ID = 245
ARMED_FLAG = 128  # MAV_MODE_FLAG_SAFETY_ARMED
LANDED_ON_GROUND = 1  # MAV_LANDED_STATE_ON_GROUND
LANDED_IN_AIR = 2
MAVLINK2_MAGIC = 0xFD
AUTOPILOT_COMPONENT = 1
MAV_CMD_DO_GO_AROUND = 191
GO_AROUND_ARMED_M = 20.0


class VehicleWatch:
    """``armed_s``: when the daemon first said it was armed; ``disarmed_s``: when it last said
    it was not, after being armed; ``flew``: it said IN_AIR while armed; ``finished``: it
    flew, and now says disarmed and ON_GROUND while the aircraft is on the ground (the flight
    is over: a daemon restarted in the air starts disarmed and says ON_GROUND until it resumes)."""

    def __init__(self, sock: socket.socket, go_around_below_m: float = 0.0) -> None:
        from pymavlink.dialects.v20 import ardupilotmega

        sock.setblocking(False)
        self.sock = sock
        self.mav = ardupilotmega.MAVLink(None)
        self.mav.robust_parsing = True
        self.armed = False
        self.armed_s: float | None = None
        self.disarmed_s: float | None = None
        self.landed_state = 0
        self.flew = False
        self.finished_s: float | None = None
        self.daemon: tuple[str, int] | None = None  # where its datagrams come from
        self.commands_sent: list[tuple[float, int]] = []
        self.go_around_below_m = go_around_below_m
        self._climbed = False
        self._go_around_sent = False
        self.aircraft_on_ground = True  # the simulator's truth (observe): a daemon restarted in the air says ON_GROUND

    @property
    def finished(self) -> bool:
        return self.finished_s is not None

    def poll(self, t_s: float) -> None:
        while True:
            try:
                data, self.daemon = self.sock.recvfrom(2048)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            if len(data) < 10 or data[0] != MAVLINK2_MAGIC:
                continue
            if data[7] | data[8] << 8 | data[9] << 16 not in (HEARTBEAT_ID, EXTENDED_SYS_STATE_ID):
                continue
            for msg in self.mav.parse_buffer(data) or ():
                self._heard(msg, t_s)

    def observe(self, t_s: float, height_m: float, on_ground: bool) -> None:
        """Once a frame: hear the daemon, and call the scenario's go-around when it is due."""
        self.aircraft_on_ground = on_ground
        self.poll(t_s)
        if self.go_around_below_m > 0.0 and not self._go_around_sent:
            self._climbed = self._climbed or height_m > GO_AROUND_ARMED_M
            if self._climbed and height_m < self.go_around_below_m and not on_ground:
                self._go_around_sent = self.command(t_s, MAV_CMD_DO_GO_AROUND, GO_AROUND_ARMED_M)

    def command(self, t_s: float, command: int, *params: float) -> bool:
        """Send COMMAND_LONG ``command`` to the daemon, as a ground station would (False: nothing
        heard from it yet, so nowhere to send)."""
        if self.daemon is None:
            return False
        p = (list(params) + [0.0] * 7)[:7]
        msg = self.mav.command_long_encode(1, 1, command, 0, *p)
        msg.pack(self.mav)
        try:
            self.sock.sendto(msg.get_msgbuf(), self.daemon)
        except OSError:
            return False
        self.commands_sent.append((t_s, command))
        return True

    def _heard(self, msg, t_s: float) -> None:
        if msg.get_srcComponent() != AUTOPILOT_COMPONENT:
            return
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            armed = bool(msg.base_mode & ARMED_FLAG)
            if armed and self.armed_s is None:
                self.armed_s = t_s
            if self.armed and not armed:
                self.disarmed_s = t_s
            self.armed = armed
        elif kind == "EXTENDED_SYS_STATE":
            self.landed_state = msg.landed_state
            if self.armed and msg.landed_state == LANDED_IN_AIR:
                self.flew = True
        landed = self.landed_state == LANDED_ON_GROUND and self.aircraft_on_ground
        if self.flew and not self.armed and landed and self.finished_s is None:
            self.finished_s = t_s

    def report(self) -> dict:
        return {
            "armed_s": self.armed_s,
            "disarmed_s": self.disarmed_s,
            "flew": self.flew,
            "finished_s": self.finished_s,
            "commands_sent": self.commands_sent,
        }
