"""The MINAVE I in JSBSim: load from our own folder, trim, step, read the truth in SI.

Theory of operation
-------------------
The aircraft, engine and propeller definitions live in ``sitl/aircraft/minave`` and
``sitl/engine`` and are loaded by path, never from the jsbsim package's folders. ``reset``
sets the initial conditions, runs ``run_ic``, trims straight and level (JSBSim's
``do_simple_trim`` 1) and then moves the trimmed pitch/roll/yaw trim into the surface
commands, so what the autopilot's servos send is the whole command (the real MNAV has no
trim channel). JSBSim works in feet, pounds, slugs and Rankine: every value crosses into
SI in ``truth`` and ``set_wind`` and nowhere else.

Turbulence uses JSBSim's MIL-F-8785C (Dryden) model, ``atmosphere/turb-type`` 3, with the
standard's wind speed at 20 ft for light / moderate / severe and its probability-of-
exceedance index; the simulator's random seed makes it repeatable.
"""

from __future__ import annotations

import contextlib
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import jsbsim

__all__ = ["Truth", "JsbsimAircraft", "TURBULENCE_LEVELS", "TrimError", "AIRCRAFT_ROOT"]

FT = 0.3048
KT = 0.514444
PSF_TO_PA = 47.880258888889
AIRCRAFT_ROOT = Path(__file__).resolve().parent

# level: (wind speed at 20 ft in knots, MIL-F-8785C probability-of-exceedance index)
TURBULENCE_LEVELS = {"none": (0.0, 0), "light": (15.0, 1), "moderate": (30.0, 3), "severe": (45.0, 5)}


@contextlib.contextmanager
def _quiet_stdout():
    """Silence C-level stdout (JSBSim's banner and trim messages) for the block."""
    sys.stdout.flush()
    devnull = os.open(os.devnull, os.O_WRONLY)
    saved = os.dup(1)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


class TrimError(RuntimeError):
    """JSBSim could not trim the aircraft at the requested condition."""


@dataclass(frozen=True, slots=True)
class Truth:
    """The simulated aircraft's true state, SI units, NED / body FRD axes."""

    t_s: float
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    alt_agl_m: float
    vel_ned_mps: tuple[float, float, float]
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rates_rads: tuple[float, float, float]
    specific_force_mps2: tuple[float, float, float]
    airspeed_mps: float
    eas_mps: float
    alpha_rad: float
    beta_rad: float
    pressure_pa: float
    temperature_k: float
    wind_ned_mps: tuple[float, float, float]
    throttle: float
    motor_rpm: float
    motor_current_a: float


class JsbsimAircraft:
    def __init__(self, dt_s: float = 1.0 / 200.0, seed: int = 0) -> None:
        with _quiet_stdout():  # JSBSim prints a banner on stdout while loading
            self.fdm = jsbsim.FGFDMExec(str(AIRCRAFT_ROOT))
            self.fdm.set_debug_level(0)
            loaded = self.fdm.load_model("minave")
        if not loaded:
            raise RuntimeError(f"JSBSim could not load the MINAVE model from {AIRCRAFT_ROOT}")
        self.fdm.set_dt(dt_s)
        self.dt_s = dt_s
        self.seed = seed
        self.trim_controls: dict[str, float] = {}

    def reset(self, lat_deg: float, lon_deg: float, alt_agl_m: float, heading_deg: float,
              airspeed_mps: float, trim: bool = True) -> dict[str, float]:
        fdm = self.fdm
        fdm["simulation/randomseed"] = self.seed
        fdm["ic/lat-geod-deg"] = lat_deg
        fdm["ic/long-gc-deg"] = lon_deg
        fdm["ic/terrain-elevation-ft"] = 0.0
        fdm["ic/h-agl-ft"] = alt_agl_m / FT
        fdm["ic/psi-true-deg"] = heading_deg
        fdm["ic/vt-fps"] = airspeed_mps / FT
        fdm["ic/gamma-deg"] = 0.0
        fdm["ic/phi-deg"] = 0.0
        fdm.run_ic()
        fdm["propulsion/set-running"] = -1
        fdm["fcs/throttle-cmd-norm"] = 0.65
        if trim:
            try:
                with _quiet_stdout():
                    fdm["simulation/do_simple_trim"] = 1
            except Exception as err:  # jsbsim.TrimFailureError and friends
                raise TrimError(f"trim failed at {airspeed_mps} m/s, {alt_agl_m} m: {err}") from None
        self.trim_controls = {
            "aileron": fdm["fcs/aileron-cmd-norm"] + fdm["fcs/roll-trim-cmd-norm"],
            "elevator": fdm["fcs/elevator-cmd-norm"] + fdm["fcs/pitch-trim-cmd-norm"],
            "rudder": fdm["fcs/rudder-cmd-norm"] + fdm["fcs/yaw-trim-cmd-norm"],
            "throttle": fdm["fcs/throttle-cmd-norm"],
        }
        for axis in ("roll", "pitch", "yaw"):
            fdm[f"fcs/{axis}-trim-cmd-norm"] = 0.0
        self.set_controls(**self.trim_controls)
        return dict(self.trim_controls)

    def set_controls(self, aileron: float, elevator: float, rudder: float, throttle: float) -> None:
        fdm = self.fdm
        fdm["fcs/aileron-cmd-norm"] = aileron
        fdm["fcs/elevator-cmd-norm"] = elevator
        fdm["fcs/rudder-cmd-norm"] = rudder
        fdm["fcs/throttle-cmd-norm"] = throttle

    def set_wind(self, north_mps: float, east_mps: float, down_mps: float = 0.0) -> None:
        self.fdm["atmosphere/wind-north-fps"] = north_mps / FT
        self.fdm["atmosphere/wind-east-fps"] = east_mps / FT
        self.fdm["atmosphere/wind-down-fps"] = down_mps / FT

    def set_turbulence(self, level: str) -> None:
        if level not in TURBULENCE_LEVELS:
            raise ValueError(f"turbulence {level!r} unknown; expected one of {', '.join(TURBULENCE_LEVELS)}")
        w20_kt, index = TURBULENCE_LEVELS[level]
        self.fdm["atmosphere/turb-type"] = 3 if w20_kt > 0 else 0
        self.fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = w20_kt * KT / FT
        self.fdm["atmosphere/turbulence/milspec/severity"] = index

    def step(self, n: int = 1) -> None:
        run = self.fdm.run
        for _ in range(n):
            run()

    @property
    def time_s(self) -> float:
        return self.fdm["simulation/sim-time-sec"]

    def truth(self) -> Truth:
        f = self.fdm
        return Truth(
            t_s=f["simulation/sim-time-sec"],
            lat_deg=f["position/lat-geod-deg"],
            lon_deg=f["position/long-gc-deg"],
            alt_msl_m=f["position/h-sl-meters"],
            alt_agl_m=f["position/h-agl-ft"] * FT,
            vel_ned_mps=(f["velocities/v-north-fps"] * FT, f["velocities/v-east-fps"] * FT,
                         f["velocities/v-down-fps"] * FT),
            roll_rad=f["attitude/phi-rad"],
            pitch_rad=f["attitude/theta-rad"],
            yaw_rad=f["attitude/psi-rad"],
            rates_rads=(f["velocities/p-rad_sec"], f["velocities/q-rad_sec"], f["velocities/r-rad_sec"]),
            specific_force_mps2=(f["accelerations/a-pilot-x-ft_sec2"] * FT,
                                 f["accelerations/a-pilot-y-ft_sec2"] * FT,
                                 f["accelerations/a-pilot-z-ft_sec2"] * FT),
            airspeed_mps=f["velocities/vtrue-fps"] * FT,
            eas_mps=f["velocities/ve-fps"] * FT,
            alpha_rad=f["aero/alpha-rad"],
            beta_rad=f["aero/beta-rad"],
            pressure_pa=f["atmosphere/P-psf"] * PSF_TO_PA,
            temperature_k=f["atmosphere/T-R"] * (5.0 / 9.0),
            wind_ned_mps=(f["atmosphere/total-wind-north-fps"] * FT,
                          f["atmosphere/total-wind-east-fps"] * FT,
                          f["atmosphere/total-wind-down-fps"] * FT),
            throttle=f["fcs/throttle-pos-norm"],
            motor_rpm=f["propulsion/engine/propeller-rpm"],
            motor_current_a=f["propulsion/engine/current-amperes"],
        )


def pressure_altitude_m(pressure_pa: float) -> float:
    """ISA pressure altitude (the BMP085 formula, p0 = 101325 Pa)."""
    return 44330.0 * (1.0 - (pressure_pa / 101325.0) ** (1.0 / 5.255))

