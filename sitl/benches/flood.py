"""A MAVLink flood for the robustness check: garbage and valid-but-hostile messages.

    minave flood --port PORT --seconds S --rate N [--pid DAEMON_PID]

``run_flood`` sends N datagrams a second to 127.0.0.1:PORT for S seconds (loopback only): random bytes,
truncated frames, PARAM_REQUEST_LIST storms, oversized MISSION_COUNTs, unknown commands,
out-of-range PARAM_SETs, RC overrides for another system. With --pid it samples the
daemon's resident memory once a second ("rss_kb N" lines). Prints "sent N" at the end.
"""

from __future__ import annotations

import random
import socket
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink


def _rss_kb(pid: int) -> int:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def run_flood(port: int, seconds: float, rate: float, pid: int | None = None) -> int:
    rng = random.Random(1)
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    hostile = [
        m.pack(mav)
        for m in (
            mavlink.MAVLink_param_request_list_message(1, 1),
            mavlink.MAVLink_mission_count_message(1, 1, 60000, 0),
            mavlink.MAVLink_command_long_message(1, 1, 42424, 0, 0, 0, 0, 0, 0, 0, 0),
            mavlink.MAVLink_param_set_message(1, 1, b"LYA_K_S", 1e9, 9),
            mavlink.MAVLink_rc_channels_override_message(7, 1, 2000, 1000, 2000, 1000, 0, 0, 0, 0),
            mavlink.MAVLink_mission_item_int_message(1, 1, 5, 6, 16, 0, 1, 0, 0, 0, 0, 1, 1, 1, 0),
            mavlink.MAVLink_request_data_stream_message(1, 1, 0, 0, 1),
        )
    ]
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    target = ("127.0.0.1", port)
    sent = 0
    start = time.perf_counter()
    next_rss = start
    period = 1.0 / rate
    deadline = start
    while time.perf_counter() - start < seconds:
        r = rng.random()
        if r < 0.4:
            data = rng.randbytes(rng.randrange(1, 280))
        elif r < 0.5:
            frame = rng.choice(hostile)
            data = frame[: rng.randrange(1, len(frame))]
        else:
            data = rng.choice(hostile)
        try:
            sock.sendto(data, target)
            sent += 1
        except OSError:
            pass
        deadline += period
        if pid and time.perf_counter() >= next_rss:
            print(f"rss_kb {_rss_kb(pid)}", flush=True)
            next_rss += 1.0
        pause = deadline - time.perf_counter()
        if pause > 0.0005:
            time.sleep(pause)
    print(f"sent {sent} in {time.perf_counter() - start:.1f} s", flush=True)
    return 0
