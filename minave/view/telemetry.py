"""What the page shows, folded from MAVLink messages: sans-IO, one object per vehicle.

``Telemetry.ingest(msg, now_s)`` takes any message the vehicle sends; ``snapshot(now_s)`` is
the JSON-able state the page draws, sent over the WebSocket at the view's rate. Positions are
north/east metres about the vehicle's home (HOME_POSITION), so the map needs no tiles. The
link is lost when no HEARTBEAT came for ``LINK_LOST_S``; a failsafe is the heartbeat's
CRITICAL or EMERGENCY state, with the last warning the vehicle sent as its reason. The
camera's trigger count is the newest CAMERA_FEEDBACK's image index.

Parameter changes: ``param_asked(name, value)`` records a PARAM_SET the page asked for; the
vehicle's PARAM_VALUE echo settles it: accepted when the echoed value is the asked one,
refused otherwise, with the reason the vehicle gave in the STATUSTEXT that came with it
(without the "Refused: NAME:" the row already says). A text longer than one STATUSTEXT
arrives in MAVLink 2 chunks (one ``id``, ``chunk_seq`` from 0, a short chunk ends it) and is
shown once, whole; a single full STATUSTEXT with no id (a vehicle that sends no continuation)
is marked ``cut``: its text may go on. The gains' units, ranges and descriptions come from the parameter specs of
this install (``GAIN_SPECS``), the daemon's own table: PARAM_VALUE carries none of them.

The plots' history: ``record()`` (at the view's rate) keeps the last ``HISTORY_S`` of each
series in ``PLOTS`` by the vehicle's boot time; ``history()`` is what a tab that connects
now is sent, so it opens on a full minute instead of empty plots.

Map layers: the path the vehicle follows now (``path_lla``, read over FTP) changes with
the mode (an RTL follows a loiter circle about home); ``auto_path_lla`` keeps the last path
it followed in AUTO, so the mission's path stays on the map after an RTL.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from autopilot.estimation.geodesy import LocalFrame
from autopilot.guidance import LAW_BY_CODE
from autopilot.vehicle.core import all_params
from autopilot.vehicle.modes import Mode

__all__ = ["Telemetry", "LINK_LOST_S", "gains_of_law", "PLOTS", "HISTORY_S", "GAIN_SPECS", "STATUSTEXT_LEN"]

LINK_LOST_S = 3.0  # QGroundControl's "communication lost" after 3 s without a heartbeat
CONSOLE_LINES = 200
CONSOLE_SENT = 30  # the newest lines in each snapshot; the page keeps what it has seen
TRACK_POINTS = 3000  # the flown track kept for the map (5 minutes at 10 Hz)
MAV_STATE_CRITICAL, MAV_STATE_EMERGENCY = 5, 6
REFUSED_SEVERITY = 4  # STATUSTEXT at WARNING or worse may be a refusal's reason
STATUSTEXT_LEN = 50  # characters in one STATUSTEXT
PARTIAL_TEXTS = 8  # long texts being joined at once
HISTORY_S = 60.0  # the plots' window, kept here so a new tab opens on it
HISTORY_ROWS = 6000  # a bound on the rows kept (60 s at 100 Hz)
# the plots, in the page's order: (snapshot key, quantity, its symbol on the y axis, unit)
PLOTS = (
    ("es_m", "along-path error", "e_s", "m"),
    ("ed_m", "cross-path error", "e_d", "m"),
    ("psi_err_deg", "course error", "psi~", "deg"),
    ("roll_cmd_deg", "bank demand", "phi_d", "deg"),
    ("airspeed_mps", "airspeed", "V_a", "m/s"),
    ("alt_m", "altitude", "h", "m"),
)


def gains_of_law(law_code: int) -> list[str]:
    """The parameter names a user tunes for the law with this NAV_LAW code."""
    law = LAW_BY_CODE.get(law_code)
    return ["NAV_BANK_MAX"] + [spec.name for spec in law.module.PARAMS] if law else []


def _gain_specs() -> dict[str, dict[str, Any]]:
    registry = all_params()
    names = {name for code in LAW_BY_CODE for name in gains_of_law(code)}
    return {
        name: {
            "unit": (spec := registry.spec(name)).unit,
            "min": spec.min,
            "max": spec.max,
            "default": spec.default,
            "description": spec.description,
        }
        for name in sorted(names)
    }


GAIN_SPECS = _gain_specs()  # every law's gains: unit, range, default and description


def refusal_reason(name: str, text: str) -> str:
    """A refusal's STATUSTEXT without the "Refused:" and the parameter's name the page's row
    already shows ("Refused: LYA_K_S: 500 1/s outside ..." -> "500 1/s outside ...")."""
    reason = text.removeprefix("Refused:").strip()
    return reason.removeprefix(name).removeprefix(":").strip() or text


@dataclass
class ParamChange:
    name: str
    asked: float
    state: str = "pending"  # pending, accepted, refused
    value: float | None = None
    reason: str = ""
    cut: bool = False  # the reason filled its STATUSTEXT: the vehicle's text may go on (or end there)

    def because(self, text: str, whole: bool = False) -> None:
        self.reason = refusal_reason(self.name, text)
        self.cut = not whole and len(text.encode()) >= STATUSTEXT_LEN


@dataclass
class Telemetry:
    home: LocalFrame | None = None
    last_heartbeat_s: float | None = None
    mode: str = "?"
    armed: bool = False
    system_status: int = 0
    time_boot_ms: int = 0
    roll_deg: float = 0.0
    pitch_deg: float = 0.0
    yaw_deg: float = 0.0
    turn_rate_dps: float = 0.0
    airspeed_mps: float = 0.0
    ground_speed_mps: float = 0.0
    heading_deg: float = 0.0
    alt_m: float = 0.0
    climb_mps: float = 0.0
    north_m: float = 0.0
    east_m: float = 0.0
    roll_cmd_deg: float = 0.0
    xtrack_m: float = 0.0
    es_m: float = 0.0
    ed_m: float = 0.0
    psi_err_deg: float = 0.0
    particle_ne: tuple[float, float] | None = None
    guided_ne: tuple[float, float] | None = None
    path_lla: list[tuple[float, float]] = field(default_factory=list)
    auto_path_lla: list[tuple[float, float]] = field(default_factory=list)
    mission_lla: list[tuple[float, float]] = field(default_factory=list)
    fence_lla: list[tuple[float, float]] = field(default_factory=list)
    params: dict[str, float] = field(default_factory=dict)
    changes: dict[str, ParamChange] = field(default_factory=dict)
    console: deque = field(default_factory=lambda: deque(maxlen=CONSOLE_LINES))
    track: deque = field(default_factory=lambda: deque(maxlen=TRACK_POINTS))
    plot_rows: deque = field(default_factory=lambda: deque(maxlen=HISTORY_ROWS))  # (t_s, values)
    last_warning: str = ""
    rejected: int = 0  # messages with a non-finite field, dropped where they enter
    console_count: int = 0
    partial_texts: dict[int, list[bytes]] = field(default_factory=dict)  # a long STATUSTEXT's chunks so far
    photos: int = 0  # the camera's trigger count: the newest CAMERA_FEEDBACK's image index (from 1)

    # --- in ---------------------------------------------------------------------------------
    def ingest(self, msg: Any, now_s: float) -> None:
        handler = HANDLERS.get(msg.get_type())
        if handler is None:
            return
        if any(isinstance(v, float) and not math.isfinite(v) for v in msg.to_dict().values()):
            self.rejected += 1  # a NaN or inf would not even encode as JSON for the page
            return
        handler(self, msg, now_s)

    def _on_heartbeat(self, m: Any, now_s: float) -> None:
        if m.type == 6:  # a ground station's heartbeat (MAV_TYPE_GCS), not the vehicle's
            return
        self.last_heartbeat_s = now_s
        self.armed = bool(m.base_mode & 128)
        self.system_status = m.system_status
        try:
            self.mode = Mode(m.custom_mode).name
        except ValueError:
            self.mode = f"mode {m.custom_mode}"

    def _on_attitude(self, m: Any, now_s: float) -> None:
        self.time_boot_ms = m.time_boot_ms
        self.roll_deg, self.pitch_deg = math.degrees(m.roll), math.degrees(m.pitch)
        self.yaw_deg = math.degrees(m.yaw) % 360.0
        self.turn_rate_dps = math.degrees(m.yawspeed)

    def _on_vfr_hud(self, m: Any, now_s: float) -> None:
        self.airspeed_mps, self.ground_speed_mps = m.airspeed, m.groundspeed
        self.heading_deg, self.alt_m, self.climb_mps = float(m.heading), m.alt, m.climb

    def _on_home_position(self, m: Any, now_s: float) -> None:
        self.home = LocalFrame(m.latitude * 1e-7, m.longitude * 1e-7, m.altitude * 1e-3)

    def _ne(self, lat_deg: float, lon_deg: float) -> tuple[float, float] | None:
        if self.home is None:
            return None
        n, e, _ = self.home.to_ned(lat_deg, lon_deg, self.home.alt0_m)
        return n, e

    def _on_global_position_int(self, m: Any, now_s: float) -> None:
        ne = self._ne(m.lat * 1e-7, m.lon * 1e-7)
        if ne is not None:
            self.north_m, self.east_m = ne
            if not self.track or math.dist(self.track[-1], ne) > 1.0:
                self.track.append((round(ne[0], 1), round(ne[1], 1)))

    def _on_nav_controller_output(self, m: Any, now_s: float) -> None:
        self.roll_cmd_deg, self.xtrack_m = m.nav_roll, m.xtrack_error

    def _on_camera_feedback(self, m: Any, now_s: float) -> None:
        self.photos = max(self.photos, m.img_idx)  # a lost feedback is still counted by the next

    def _on_debug_vect(self, m: Any, now_s: float) -> None:
        if m.name == "PATH_ERR":
            self.es_m, self.ed_m, self.psi_err_deg = m.x, m.y, math.degrees(m.z)

    def _on_position_target_global_int(self, m: Any, now_s: float) -> None:
        self.particle_ne = self._ne(m.lat_int * 1e-7, m.lon_int * 1e-7)

    def _on_statustext(self, m: Any, now_s: float) -> None:
        raw = m.text.encode() if isinstance(m.text, str) else bytes(m.text)
        raw = raw.rstrip(b"\0")
        text_id, seq = getattr(m, "id", 0) or 0, getattr(m, "chunk_seq", 0) or 0
        whole = bool(text_id)
        if text_id:
            if seq == 0:
                self.partial_texts.pop(text_id, None)
                while len(self.partial_texts) >= PARTIAL_TEXTS:  # texts whose end never came
                    del self.partial_texts[next(iter(self.partial_texts))]
            parts = self.partial_texts.setdefault(text_id, [])
            if len(parts) != seq:  # a chunk was lost: the text is shown from this one
                parts.clear()
            parts.append(raw)
            if len(raw) >= STATUSTEXT_LEN:
                return  # more to come
            raw = b"".join(self.partial_texts.pop(text_id))
        text = raw.decode(errors="replace")
        self.console_count += 1
        self.console.append({"id": self.console_count, "severity": m.severity, "text": text})
        if m.severity <= REFUSED_SEVERITY:
            self.last_warning = text
            for change in self.changes.values():
                if change.state == "pending" and change.name in text:
                    change.because(text, whole)

    def _on_param_value(self, m: Any, now_s: float) -> None:
        name = m.param_id if isinstance(m.param_id, str) else bytes(m.param_id).decode()
        name = name.rstrip("\0")
        self.params[name] = m.param_value
        change = self.changes.get(name)
        if change is not None and change.state == "pending":
            change.value = float(f"{m.param_value:.7g}")  # a float32 on the wire
            if abs(m.param_value - change.asked) <= 1e-6 * max(1.0, abs(change.asked)):
                change.state = "accepted"
            else:
                change.state = "refused"
                if not change.reason:
                    change.because(self.last_warning or "the vehicle kept its value")

    # --- out --------------------------------------------------------------------------------
    def param_asked(self, name: str, value: float, now_s: float) -> None:
        self.changes[name] = ParamChange(name, value)

    def layers_read(
        self, path: list[tuple[float, float]], mission: list, fence: list, in_auto_throughout: bool
    ) -> None:
        """The map's layers as just read from the vehicle; ``in_auto_throughout``: the vehicle
        was in AUTO when the read began and is still, so the path is the mission's."""
        self.path_lla, self.mission_lla, self.fence_lla = path, mission, fence
        if in_auto_throughout and path:
            self.auto_path_lla = path

    def record(self) -> None:
        """One row of the plots at the vehicle's boot time (none while it stands still); a
        boot time that goes back (the vehicle restarted) begins the history again."""
        if self.time_boot_ms == 0:
            return  # nothing heard yet
        t = self.time_boot_ms / 1000.0
        if self.plot_rows and t == self.plot_rows[-1][0]:
            return
        if self.plot_rows and t < self.plot_rows[-1][0]:
            self.plot_rows.clear()
        self.plot_rows.append((t, tuple(round(getattr(self, key), 2) for key, *_ in PLOTS)))
        while self.plot_rows[0][0] < t - HISTORY_S:
            self.plot_rows.popleft()

    def history(self) -> dict[str, Any]:
        """The plots (key, quantity, symbol, unit), their last HISTORY_S and the gains' specs: what a
        tab is sent when it connects."""
        return {
            "window_s": HISTORY_S,
            "plots": [
                {"key": key, "quantity": quantity, "symbol": symbol, "unit": unit}
                for key, quantity, symbol, unit in PLOTS
            ],
            "t_s": [t for t, _ in self.plot_rows],
            "series": {key: [row[i] for _, row in self.plot_rows] for i, (key, *_) in enumerate(PLOTS)},
            "gain_specs": GAIN_SPECS,
        }

    def link_ok(self, now_s: float) -> bool:
        return self.last_heartbeat_s is not None and now_s - self.last_heartbeat_s < LINK_LOST_S

    def _points_ne(self, points: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out = []
        for lat, lon in points:
            ne = self._ne(lat, lon)
            if ne is not None:
                out.append((round(ne[0], 1), round(ne[1], 1)))
        return out

    def snapshot(self, now_s: float) -> dict[str, Any]:
        failsafe = self.system_status in (MAV_STATE_CRITICAL, MAV_STATE_EMERGENCY)
        law = int(self.params.get("NAV_LAW", 0))
        return {
            "now_s": round(now_s, 3),
            "time_boot_ms": self.time_boot_ms,
            "link_ok": self.link_ok(now_s),
            "since_heartbeat_s": None if self.last_heartbeat_s is None else round(now_s - self.last_heartbeat_s, 1),
            "mode": self.mode,
            "armed": self.armed,
            "failsafe": self.last_warning if failsafe else "",
            "roll_deg": round(self.roll_deg, 2),
            "pitch_deg": round(self.pitch_deg, 2),
            "yaw_deg": round(self.yaw_deg, 1),
            "turn_rate_dps": round(self.turn_rate_dps, 2),
            "airspeed_mps": round(self.airspeed_mps, 2),
            "ground_speed_mps": round(self.ground_speed_mps, 2),
            "heading_deg": round(self.heading_deg, 1),
            "alt_m": round(self.alt_m, 2),
            "climb_mps": round(self.climb_mps, 2),
            "north_m": round(self.north_m, 1),
            "east_m": round(self.east_m, 1),
            "roll_cmd_deg": round(self.roll_cmd_deg, 2),
            "xtrack_m": round(self.xtrack_m, 2),
            "es_m": round(self.es_m, 2),
            "ed_m": round(self.ed_m, 2),
            "psi_err_deg": round(self.psi_err_deg, 2),
            "photos": self.photos,
            "particle_ne": self.particle_ne and [round(self.particle_ne[0], 1), round(self.particle_ne[1], 1)],
            "law": LAW_BY_CODE[law].name if law in LAW_BY_CODE else str(law),
            "gains": {name: float(f"{self.params[name]:.7g}") for name in gains_of_law(law) if name in self.params},
            "console": list(self.console)[-CONSOLE_SENT:],
            "changes": {
                c.name: {"asked": c.asked, "state": c.state, "value": c.value, "reason": c.reason, "cut": c.cut}
                for c in self.changes.values()
            },
        }

    def map_layers(self) -> dict[str, Any]:
        """The slower-changing map: the path followed now and the last one followed in AUTO,
        mission, fence, home and the flown track."""
        return {
            "home_lla": self.home and [self.home.lat0_deg, self.home.lon0_deg],
            "path": self._points_ne(self.path_lla),
            "auto_path": self._points_ne(self.auto_path_lla),
            "mission": self._points_ne(self.mission_lla),
            "fence": self._points_ne(self.fence_lla),
            "track": list(self.track),
            "guided": self.guided_ne and list(self.guided_ne),
        }


HANDLERS = {
    "HEARTBEAT": Telemetry._on_heartbeat,
    "ATTITUDE": Telemetry._on_attitude,
    "VFR_HUD": Telemetry._on_vfr_hud,
    "HOME_POSITION": Telemetry._on_home_position,
    "GLOBAL_POSITION_INT": Telemetry._on_global_position_int,
    "NAV_CONTROLLER_OUTPUT": Telemetry._on_nav_controller_output,
    "DEBUG_VECT": Telemetry._on_debug_vect,
    "POSITION_TARGET_GLOBAL_INT": Telemetry._on_position_target_global_int,
    "STATUSTEXT": Telemetry._on_statustext,
    "PARAM_VALUE": Telemetry._on_param_value,
    "CAMERA_FEEDBACK": Telemetry._on_camera_feedback,
}
