"""Inner loops: the paper's roll loop, a TECS-class speed/height controller, pitch, rudder.

Theory of operation
-------------------
Surface commands are normalised to [-1, 1] in JSBSim's (and Beard & McLain's) sense:
+aileron rolls right, +elevator is trailing edge down (nose down), +rudder yaws nose left;
throttle is [0, 1]. The servo layer maps them to pulses with per-channel trim and reverse.

Roll (paper section IV-B): u = k_p (phi_d - phi) + k_d (phi_d' - p), with phi_d shaped from
the law's bank demand: it moves toward the demand at most at ROLL_SLEW and, within
ROLL_SLEW x ROLL_DEM_TAU of it, as a first-order lag of ROLL_DEM_TAU. A demand that only
slewed stopped dead on arrival, so phi_d' fell from 45 deg/s to 0 in one step while the
aircraft still rolled at that rate: the k_d term then slammed the aileron the other way and
the bank overshot full-bank steps by up to 0.9 degree (on the truth attitude; 0.3 with the
lag, ``tests/sitl/test_campaign.py``). aileron = trim +
ROLL_U_AIL u + a small integrator for the asymmetric trim the airframe needs. The
airframe's own roll damping adds to k_d (docs/law.md, section 4). The paper's k_p = 0.868 is
kept; the mapping ROLL_U_AIL = 8 and k_d = 0.15 (paper 0.041) were tuned on the JSBSim model
so that moderate turbulence during a saturated 17-degree capture turn leaves the true bank
within 2 degrees of the limit (`minave compare --scenario sinusoid_crosswind --truth`).

Speed and height (TECS, after Lambregts; the scheme ArduPlane's TECS and PX4's use):
specific potential energy g h and kinetic energy V^2/2. The throttle controls their sum
(total energy: climbing and accelerating both cost power), the pitch their balance (pitch
trades height for speed at constant power). Demands are rate-limited by the climb and
sink limits; each channel has a proportional path on the energy error, a damping path on
its rate, and an integrator. Pitch then goes to elevator through a P + rate loop with the
coordinated-turn pitch rate (g/V) sin(phi) tan(phi) fed forward.

Slowing without ballooning. A step down in the speed demand (the law slowing into a curve)
made a kinetic-energy error the throttle alone cannot remove: at idle the airframe loses
energy only as fast as its drag allows, while the pitch channel, weighting speed and height
alike (ArduPlane's TECS_SPDWEIGHT 1), turned the whole speed error into a pitch-up (18.6 deg
asked at the step). From a 2800 m field the aircraft climbed 14 m above its demand, then
dived it back into speed and flew the curve faster than cruise. Two of ArduPlane's cases
answer it, and both are taken:
  * the demand is kept one the throttle can meet (``AP_TECS::_update_speed_demand`` limits
    the demand's rate to half the energy rate of THR_MIN and THR_MAX, from TECS_SINK_MIN and
    TECS_CLMB_MAX): V_dem moves toward the target at most at c V_dem^2 down
    (``slowing_per_m``: SPEED_RATE_SHARE of the idle drag at this density, which goes as the
    equivalent airspeed squared) and SPEED_RATE_SHARE g TECS_CLMB_MAX / V up, its rate fed
    forward, and the energy errors are taken against V_dem. The law's speed plan reads the
    same c, so it starts slowing where that deceleration says;
  * while a law asks for a curve's airspeed (below cruise) the pitch weights speed alone
    (TECS_SPDWEIGHT 2, SPEED_FIRST_WEIGHT, ArduPlane's glide and underspeed case) and the
    height is the throttle's. In still air the rate-limited demand leaves nothing to balloon;
    in rising air (the high field's moderate turbulence added up to 50 J/kg over a lobe at
    idle throttle) the choice is where the energy goes, and in a curve the speed is what sets
    the turn: with weight 1 the rising air went into speed (the lobe flown at 15.9 m/s against
    12.7 asked) and the high-field figure eight's seeds 1-3 read 5.6 / 17.6 / 9.1 m RMS, with
    weight 2 3.1 / 15.9 / 9.2 m, the height a few metres off for the length of the curve
    (4.1 m RMS on seed 1) and returned by the throttle on the straight after it. Weighting
    height alone (0, ArduPlane's no-airspeed case) is the opposite trade, tried and reverted:
    it stopped the balloon (8.7 to 1.7 m) and tracked worse.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.params import ParamPair, ParamRegistry, ParamSpec
from hal.atmosphere import GRAVITY_MPS2

__all__ = [
    "PARAMS",
    "PAIRS",
    "ControlGains",
    "ControlMemory",
    "Surfaces",
    "roll_to_aileron",
    "tecs",
    "slowing_per_m",
    "pitch_to_elevator",
    "coordinate_rudder",
]


PARAMS = (
    ParamSpec("ROLL_KP", 0.868, 0.0, 10.0, "1/s^2", "roll loop proportional gain (paper k_p)"),
    ParamSpec("ROLL_KD", 0.15, 0.0, 5.0, "1/s", "roll loop derivative gain (paper k_d 0.041)"),
    ParamSpec("ROLL_KI", 0.3, 0.0, 5.0, "1/s^3", "roll loop integrator (holds bank against spiral and torque)"),
    ParamSpec("ROLL_SLEW", 45.0, 5.0, 360.0, "deg/s", "bank demand slew-rate limit"),
    ParamSpec("ROLL_DEM_TAU", 0.2, 0.0, 2.0, "s", "bank demand time constant near its target (0: slew-limited step)"),
    ParamSpec("ROLL_U_AIL", 8.0, 0.05, 20.0, "s^2", "aileron per unit roll command u (airframe mapping)"),
    ParamSpec("PTCH_KP", 1.2, 0.0, 10.0, "1/rad", "elevator per pitch error"),
    ParamSpec("PTCH_KQ", 0.25, 0.0, 5.0, "s/rad", "elevator per pitch-rate error"),
    ParamSpec("PTCH_KI", 0.3, 0.0, 5.0, "1/(rad s)", "pitch loop integrator"),
    ParamSpec("PTCH_LIM_DEG", 20.0, 5.0, 45.0, "deg", "pitch demand limit"),
    ParamSpec("TRIM_ELEV", 0.121, -1.0, 1.0, "", "elevator trim (normalised)"),
    ParamSpec("TRIM_AIL", 0.009, -1.0, 1.0, "", "aileron trim (normalised)"),
    ParamSpec("TRIM_RUD", -0.0014, -1.0, 1.0, "", "rudder trim (normalised)"),
    ParamSpec("TRIM_THR", 0.68, 0.0, 1.0, "", "cruise throttle at TRIM_ARSPD"),
    ParamSpec("TRIM_ARSPD", 17.0, 8.0, 25.0, "m/s", "cruise airspeed"),
    ParamSpec("ARSPD_MIN", 11.0, 6.0, 20.0, "m/s", "minimum airspeed demand"),
    ParamSpec("ARSPD_MAX", 24.0, 12.0, 30.0, "m/s", "maximum airspeed demand"),
    ParamSpec("TECS_CLMB_MAX", 3.0, 0.5, 10.0, "m/s", "maximum climb rate"),
    ParamSpec("TECS_SINK_MAX", 3.0, 0.5, 10.0, "m/s", "maximum sink rate"),
    ParamSpec(
        "TECS_SINK_MIN",
        3.0,
        0.1,
        10.0,
        "m/s",
        "sink rate at THR_MIN and TRIM_ARSPD at sea level: the idle drag (minave bench airframe)",
    ),
    ParamSpec("TECS_TCONST", 4.0, 1.0, 20.0, "s", "TECS time constant"),
    ParamSpec("TECS_THR_DAMP", 0.5, 0.0, 5.0, "s", "throttle damping on energy rate"),
    ParamSpec("TECS_PTCH_DAMP", 0.3, 0.0, 5.0, "s", "pitch damping on balance rate"),
    ParamSpec("TECS_INTEG", 0.15, 0.0, 2.0, "1/s", "TECS integrator gain"),
    ParamSpec("THR_MAX", 1.0, 0.0, 1.0, "", "throttle limit"),
    ParamSpec("THR_MIN", 0.0, 0.0, 1.0, "", "throttle floor in flight"),
    ParamSpec("RUD_K_R", 0.3, 0.0, 5.0, "s/rad", "rudder per yaw-rate error"),
    ParamSpec(
        "AIRSPEED_STALL",
        7.5,
        4.0,
        20.0,
        "m/s",
        "slowest level flight (minave bench airframe); ARSPD_MIN may not go below it",
    ),
)
PAIRS = (
    ParamPair("THR_MIN", "THR_MAX"),
    ParamPair("THR_MIN", "TRIM_THR"),
    ParamPair("TRIM_THR", "THR_MAX"),
    ParamPair("AIRSPEED_STALL", "ARSPD_MIN"),
    ParamPair("ARSPD_MIN", "TRIM_ARSPD"),
    ParamPair("TRIM_ARSPD", "ARSPD_MAX"),
)


# of the energy rate the throttle makes (idle drag slowing, full thrust speeding up) that the
# speed demand may use: ArduPlane's TECS rate-limits its demand at 0.5 of it, the other half
# left to the height loop
SPEED_RATE_SHARE = 0.5
SPEED_FIRST_WEIGHT = 2.0  # TECS_SPDWEIGHT while a law slows for a curve: the pitch holds the speed


@dataclass(frozen=True, slots=True)
class ControlGains:
    roll_kp: float
    roll_kd: float
    roll_ki: float
    roll_u_ail: float
    roll_slew_rads: float
    roll_dem_tau: float
    pitch_kp: float
    pitch_kq: float
    pitch_ki: float
    pitch_lim_rad: float
    trim_elev: float
    trim_ail: float
    trim_rud: float
    trim_thr: float
    trim_airspeed: float
    climb_max: float
    sink_max: float
    sink_min: float
    tconst: float
    thr_damp: float
    pitch_damp: float
    integ: float
    thr_max: float
    thr_min: float
    rud_k_r: float

    @classmethod
    def from_params(cls, p: ParamRegistry) -> ControlGains:
        return cls(
            p["ROLL_KP"],
            p["ROLL_KD"],
            p["ROLL_KI"],
            p["ROLL_U_AIL"],
            math.radians(p["ROLL_SLEW"]),
            p["ROLL_DEM_TAU"],
            p["PTCH_KP"],
            p["PTCH_KQ"],
            p["PTCH_KI"],
            math.radians(p["PTCH_LIM_DEG"]),
            p["TRIM_ELEV"],
            p["TRIM_AIL"],
            p["TRIM_RUD"],
            p["TRIM_THR"],
            p["TRIM_ARSPD"],
            p["TECS_CLMB_MAX"],
            p["TECS_SINK_MAX"],
            p["TECS_SINK_MIN"],
            p["TECS_TCONST"],
            p["TECS_THR_DAMP"],
            p["TECS_PTCH_DAMP"],
            p["TECS_INTEG"],
            p["THR_MAX"],
            p["THR_MIN"],
            p["RUD_K_R"],
        )


@dataclass(slots=True)
class ControlMemory:
    """The loops' integrators and filters (one instance per vehicle)."""

    roll_dem_prev: float = 0.0
    roll_integ: float = 0.0
    pitch_integ: float = 0.0
    thr_integ: float = 0.0
    seb_integ: float = 0.0
    h_dem: float | None = None
    v_dem: float = 0.0  # the speed demand, moved toward the target at the rates the airframe makes
    v_dot: float = 0.0
    roll_u: float = 0.0


@dataclass(frozen=True, slots=True)
class Surfaces:
    aileron: float
    elevator: float
    throttle: float
    rudder: float


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def roll_to_aileron(g: ControlGains, m: ControlMemory, roll_dem: float, roll: float, p: float, dt: float) -> float:
    gap = roll_dem - m.roll_dem_prev
    if g.roll_dem_tau > 0.0 and dt > 0:
        gap *= min(1.0, dt / g.roll_dem_tau)
    step = g.roll_slew_rads * dt
    roll_dem = m.roll_dem_prev + _clip(gap, -step, step)
    roll_dem_rate = (roll_dem - m.roll_dem_prev) / dt if dt > 0 else 0.0
    m.roll_dem_prev = roll_dem
    err = roll_dem - roll
    u = g.roll_kp * err + g.roll_kd * (roll_dem_rate - p)
    m.roll_u = u
    m.roll_integ = _clip(m.roll_integ + g.roll_ki * err * dt, -0.2, 0.2)
    return _clip(g.trim_ail + g.roll_u_ail * u + m.roll_integ, -1.0, 1.0)


def tecs(
    g: ControlGains,
    m: ControlMemory,
    h_target: float,
    v_target: float,
    h: float,
    h_dot: float,
    v: float,
    accel_x: float,
    pitch: float,
    dt: float,
    eas2tas: float = 1.0,
    speed_weight: float = 1.0,
) -> tuple[float, float]:
    """(throttle, pitch demand) for a height and a true airspeed target (``eas2tas``: the air's
    true over equivalent airspeed, for the idle drag in ``slowing_per_m``)."""
    v = max(v, 3.0)
    m.v_dot += _clip(dt / 0.3, 0.0, 1.0) * ((accel_x - GRAVITY_MPS2 * math.sin(pitch)) - m.v_dot)
    if m.h_dem is None:
        m.h_dem = h
        m.v_dem = v
    m.h_dem += _clip(h_target - m.h_dem, -g.sink_max * dt, g.climb_max * dt)
    h_dot_dem = _clip(
        (m.h_dem - h) / g.tconst
        + (g.climb_max if h_target > m.h_dem + 0.1 else -g.sink_max if h_target < m.h_dem - 0.1 else 0.0),
        -g.sink_max,
        g.climb_max,
    )
    # the speed demand moves toward the target no faster than the airframe's share allows
    slow_step = slowing_per_m(g, eas2tas) * m.v_dem * m.v_dem * dt
    fast_step = SPEED_RATE_SHARE * GRAVITY_MPS2 * g.climb_max / v * dt
    v_dem_step = _clip(v_target - m.v_dem, -slow_step, fast_step)
    m.v_dem += v_dem_step
    v_dot_dem = _clip(v_dem_step / dt + (m.v_dem - v) / g.tconst, -2.0, 2.0) if dt > 0 else 0.0

    spe_err = GRAVITY_MPS2 * (m.h_dem - h)
    ske_err = 0.5 * (m.v_dem * m.v_dem - v * v)
    spe_dot_err = GRAVITY_MPS2 * (h_dot_dem - h_dot)
    ske_dot_dem = v * v_dot_dem
    ske_dot_err = ske_dot_dem - v * m.v_dot

    ste_dot_range = GRAVITY_MPS2 * (g.climb_max + g.sink_max)
    k_thr = 1.0 / (g.tconst * ste_dot_range)
    ste_dot_dem = GRAVITY_MPS2 * h_dot_dem + ske_dot_dem
    throttle_ff = g.trim_thr + ste_dot_dem / ste_dot_range * (g.thr_max - g.thr_min)
    ste_err = spe_err + ske_err
    m.thr_integ = _clip(m.thr_integ + ste_err * g.integ * k_thr * dt, -0.3, 0.3)
    throttle = throttle_ff + k_thr * (ste_err + (spe_dot_err + ske_dot_err) * g.thr_damp) + m.thr_integ
    throttle = _clip(throttle, g.thr_min, g.thr_max)

    height_weight = 2.0 - speed_weight
    seb_err = height_weight * spe_err - speed_weight * ske_err
    seb_dot_err = height_weight * spe_dot_err - speed_weight * ske_dot_err
    gain_inv = v * g.tconst * GRAVITY_MPS2
    m.seb_integ = _clip(m.seb_integ + seb_err * g.integ * dt / gain_inv, -g.pitch_lim_rad, g.pitch_lim_rad)
    seb_dot_dem = height_weight * GRAVITY_MPS2 * h_dot_dem - speed_weight * ske_dot_dem
    pitch_dem = (seb_err + (seb_dot_err * g.pitch_damp + seb_dot_dem) * g.tconst) / gain_inv
    pitch_dem = _clip(pitch_dem + m.seb_integ, -g.pitch_lim_rad, g.pitch_lim_rad)
    return throttle, pitch_dem


def slowing_per_m(g: ControlGains, eas2tas: float = 1.0) -> float:
    """c in dV/dt = -c V^2: the deceleration TECS asks of the airspeed V, SPEED_RATE_SHARE of
    the idle drag. Drag goes as the dynamic pressure, rho V^2 = rho0 V_eas^2; TECS_SINK_MIN
    at TRIM_ARSPD at sea level is its measure (the drag deceleration there is g sink / V)."""
    v = g.trim_airspeed
    return SPEED_RATE_SHARE * GRAVITY_MPS2 * g.sink_min / (v * v * v * eas2tas * eas2tas)


def pitch_to_elevator(
    g: ControlGains, m: ControlMemory, pitch_dem: float, pitch: float, roll: float, q: float, v: float, dt: float
) -> float:
    v = max(v, 5.0)
    roll = _clip(roll, -1.2, 1.2)
    q_turn = GRAVITY_MPS2 / v * math.sin(roll) * math.tan(roll)
    err = pitch_dem - pitch
    m.pitch_integ = _clip(m.pitch_integ + g.pitch_ki * err * dt, -0.3, 0.3)
    return _clip(g.trim_elev - g.pitch_kp * err + g.pitch_kq * (q - q_turn) - m.pitch_integ, -1.0, 1.0)


def coordinate_rudder(g: ControlGains, roll: float, r: float, v: float) -> float:
    r_turn = GRAVITY_MPS2 / max(v, 5.0) * math.sin(roll)
    return _clip(g.trim_rud + g.rud_k_r * (r - r_turn), -1.0, 1.0)
