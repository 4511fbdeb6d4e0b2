"""Checks of the JSBSim MINAVE model: trim, speed envelope, turn and roll mode.

``minave bench airframe`` prints these figures; the tests assert them.
"""

from __future__ import annotations

import math

from sitl.sim.jsbsim_model import JsbsimAircraft, TrimError

__all__ = [
    "trim_point",
    "speed_envelope",
    "level_turn_hold",
    "roll_time_constant",
    "idle_sink_rate",
    "airframe_report",
]

LAT, LON = 19.51, -99.13


def trim_point(airspeed_mps: float, alt_m: float = 100.0) -> dict:
    ac = JsbsimAircraft()
    trim = ac.reset(LAT, LON, alt_m, 0.0, airspeed_mps)
    t = ac.truth()
    return trim | {"alpha_deg": math.degrees(t.alpha_rad), "rpm": t.motor_rpm, "current_a": t.motor_current_a}


def speed_envelope(lo: float = 5.0, hi: float = 30.0, step: float = 0.5) -> tuple[float, float]:
    """(slowest, fastest) airspeed at which straight-and-level flight trims."""
    speeds = []
    v = lo
    while v <= hi + 1e-9:
        try:
            trim = trim_point(v)
            if trim["throttle"] <= 1.0:
                speeds.append(v)
        except TrimError:
            pass
        v += step
    return min(speeds), max(speeds)


def level_turn_hold(bank_deg: float = 17.0, seconds: float = 30.0) -> dict:
    """Trim a level turn (JSBSim trim mode 5) and hold it hands-off; altitude and bank drift."""
    ac = JsbsimAircraft()
    ac.reset(LAT, LON, 100.0, 0.0, 17.0, trim=False)
    ac.fdm["ic/phi-deg"] = bank_deg
    ac.fdm.run_ic()
    ac.fdm["fcs/throttle-cmd-norm"] = 0.65
    from sitl.sim.jsbsim_model import quiet_stdout

    with quiet_stdout():
        ac.fdm["simulation/do_simple_trim"] = 5
    elevator = ac.fdm["fcs/elevator-cmd-norm"] + ac.fdm["fcs/pitch-trim-cmd-norm"]
    h0 = ac.truth().alt_msl_m
    ac.step(int(seconds / ac.dt_s))
    t = ac.truth()
    return {
        "elevator_norm": elevator,
        "alt_change_m": t.alt_msl_m - h0,
        "bank_deg": math.degrees(t.roll_rad),
        "turn_rate_rads": t.rates_rads[2] / math.cos(t.roll_rad),
    }


def roll_time_constant(aileron_step: float = 0.1) -> float:
    """Seconds from an aileron step to 63 % of the peak roll rate (servo lag included)."""
    ac = JsbsimAircraft()
    trim = ac.reset(LAT, LON, 100.0, 0.0, 17.0)
    ac.set_controls(trim["aileron"] + aileron_step, trim["elevator"], trim["rudder"], trim["throttle"])
    rates = []
    for _ in range(int(1.0 / ac.dt_s)):
        ac.step()
        rates.append(ac.truth().rates_rads[0])
    peak = max(rates, key=abs)
    for i, p in enumerate(rates):
        if abs(p) >= 0.632 * abs(peak):
            return (i + 1) * ac.dt_s
    return math.nan


def idle_sink_rate(airspeed_mps: float = 17.0, alt_m: float = 100.0, seconds: float = 1.0) -> float:
    """The idle drag as a sink rate (TECS_SINK_MIN): trimmed level at ``airspeed_mps``, the
    throttle cut to 0 with the surfaces held, the total energy lost over ``seconds`` (before
    the flight path has bent much) over g."""
    ac = JsbsimAircraft()
    trim = ac.reset(LAT, LON, alt_m, 0.0, airspeed_mps)
    ac.set_controls(trim["aileron"], trim["elevator"], trim["rudder"], 0.0)
    before = ac.truth()
    ac.step(int(seconds / ac.dt_s))
    after = ac.truth()
    g = 9.80665
    energy = 0.5 * (after.airspeed_mps**2 - before.airspeed_mps**2) + g * (after.alt_msl_m - before.alt_msl_m)
    return -energy / (g * seconds)


def airframe_report() -> dict:
    cruise = trim_point(17.0)
    slow, fast = speed_envelope()
    turn = level_turn_hold()
    return {
        "cruise_throttle": cruise["throttle"],
        "cruise_elevator_norm": cruise["elevator"],
        "cruise_alpha_deg": cruise["alpha_deg"],
        "cruise_current_a": cruise["current_a"],
        "min_level_speed_mps": slow,
        "max_level_speed_mps": fast,
        "turn17_alt_change_30s_m": turn["alt_change_m"],
        "turn17_bank_after_30s_deg": turn["bank_deg"],
        "turn17_elevator_norm": turn["elevator_norm"],
        "roll_time_constant_s": roll_time_constant(),
        "idle_sink_at_17mps_mps": idle_sink_rate(),
    }
