"""Fault by fault in SITL (ArduPlane autotest style): inject, check the failsafe, see recovery.

Each case flies a short lockstep line scenario with one ``[[faults]]`` entry through
``run_sitl``, which applies every fault the way ``minave sitl`` does: the simulator or the bus
injects it, and GCS link loss is a ground station of its own that falls silent in the window
(``sitl.runners.gcs_fault``); the daemon has no fault code of its own. The figures: time from fault start to the
named failsafe's STATUSTEXT, the worst cross-track during the fault, the time after the
fault until the aircraft is back within 5 m of the path (or in its failsafe mode's orbit),
and whether it stayed airborne.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from sitl.sim.scenario import toml_table, toml_value

__all__ = ["FAULT_CASES", "FaultCase", "run_fault_case", "fault_table"]

START_S = 30.0


@dataclass(frozen=True)
class FaultCase:
    name: str
    fault: dict
    expect: str  # substring of the failsafe's STATUSTEXT; "" when none is named
    sensors: dict = field(default_factory=dict)
    duration_s: float = 20.0
    flight_s: float = 100.0
    expect_mode: int | None = None


FAULT_CASES = (
    FaultCase("gps_loss", {"kind": "gps_loss"}, "GPS lost: dead reckoning", duration_s=15.0),
    FaultCase("gps_glitch", {"kind": "gps_glitch", "jump_m": 150.0}, "GPS glitch: fix rejected", duration_s=6.0),
    FaultCase("pitot_blockage", {"kind": "pitot_blockage"}, "Airspeed failed: synthetic", duration_s=20.0),
    FaultCase("imu_loss", {"kind": "imu_loss", "percent": 100.0}, "Stale sensor: imu", duration_s=2.0),
    FaultCase("imu_loss_partial", {"kind": "imu_loss", "percent": 30.0}, "", duration_s=20.0),
    FaultCase("bus_corruption", {"kind": "bus_corruption", "rate": 0.002}, "", duration_s=20.0),
    FaultCase("bus_delay", {"kind": "bus_delay", "frames": 3, "reorder": True}, "", duration_s=20.0),
    FaultCase("gcs_link_loss", {"kind": "gcs_link_loss"}, "GCS failsafe: RTL", duration_s=10.0, expect_mode=11),
    FaultCase("rc_loss", {"kind": "rc_loss"}, "RC short failsafe", sensors={"rc_receiver": True}, duration_s=8.0),
    FaultCase("motor_failure", {"kind": "motor_failure"}, "", duration_s=8.0),
    FaultCase("sensor_freeze", {"kind": "sensor_freeze"}, "Stale sensor: imu", duration_s=2.0),
)


def _scenario_text(case: FaultCase) -> str:
    fault = {**case.fault, "start_s": START_S, "duration_s": case.duration_s}
    return "\n".join(
        [
            toml_table(
                "start", {"lat_deg": 19.51, "lon_deg": -99.13, "alt_m": 120.0, "heading_deg": 10.0, "east_m": -40.0}
            ),
            toml_table("path", {"type": "line", "bearing_deg": 0.0, "length_m": 8000.0}),
            toml_table("run", {"duration_s": case.flight_s, "seed": 7}),
            toml_table("sensors", {"noise": True, **case.sensors}),
            "[[faults]]\n" + "".join(f"{k} = {toml_value(v)}\n" for k, v in fault.items()),
        ]
    )


def run_fault_case(case: FaultCase, out: Path) -> dict:
    from autopilot.guidance.common import path_errors
    from autopilot.guidance.paths import Line
    from sitl.runners.orchestrate import run_sitl
    from sitl.sim.scenario import load_scenario

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scenario_file = out / f"{case.name}.toml"
    scenario_file.write_text(_scenario_text(case))
    sc = load_scenario(str(scenario_file))
    metrics = run_sitl(sc, lockstep=True, out=out / case.name, gcs=None, report=False, progress=False)
    folder = out / case.name
    truth = json.loads((folder / "truth.json").read_text())
    events = json.loads((folder / "events.json").read_text())
    end = START_S + case.duration_s
    path = Line(0.0, 0.0, 0.0, 8000.0)
    xtrack = [
        abs(path_errors(n, e, *path.position(path.nearest(n, e)), 0.0)[1])
        for n, e in zip(truth["north_m"], truth["east_m"], strict=True)
    ]
    t = truth["t_s"]
    during = [x for ti, x in zip(t, xtrack, strict=True) if START_S <= ti < end]
    trigger = next(
        (ev["t_s"] for ev in events if case.expect and case.expect in ev["text"] and ev["t_s"] >= START_S - 0.05), None
    )
    recovered = None
    for ti, x in zip(t, xtrack, strict=True):
        if ti >= end and x < 5.0:
            recovered = ti - end
            break
    daemon = json.loads((folder / "daemon.json").read_text())
    return {
        "fault": case.name,
        "failsafe": case.expect or "(none named: flight continues)",
        "triggered": trigger is not None if case.expect else None,
        "trigger_after_s": round(trigger - START_S, 2) if trigger is not None else None,
        "xtrack_max_during_m": round(max(during), 2) if during else None,
        "recover_s": round(recovered, 1) if recovered is not None else None,
        "airborne": min(truth["alt_m"]) > 20.0,
        "completed": metrics["completed"],
        "final_mode": daemon.get("mode"),
        "events": [ev["text"] for ev in events if ev["t_s"] >= START_S - 0.05][:8],
        "mnav_bad_checksum": daemon.get("mnav_bad_checksum"),
        "min_alt_m": round(min(truth["alt_m"]), 1),
    }


def fault_table(rows: list[dict]) -> str:
    head = "| fault | failsafe | triggered after | max cross-track during | recovered after | airborne |"
    lines = [head, "|---|---|---|---|---|---|"]
    for r in rows:
        trig = (
            f"{r['trigger_after_s']} s"
            if r["trigger_after_s"] is not None
            else ("-" if r["triggered"] is None else "NOT TRIGGERED")
        )
        rec = f"{r['recover_s']} s" if r["recover_s"] is not None else "not within 5 m"
        lines.append(
            f"| {r['fault']} | {r['failsafe']} | {trig} | {r['xtrack_max_during_m']} m | {rec} | "
            f"{'yes' if r['airborne'] else 'NO'} |"
        )
    return "\n".join(lines)
