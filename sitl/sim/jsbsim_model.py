"""The MINAVE I in JSBSim: load from our own folder, trim, step, read the truth in SI.

Theory of operation
-------------------
The aircraft, engine and propeller definitions live in ``sitl/sim/aircraft/minave`` and
``sitl/sim/engine`` and are loaded by path, never from the jsbsim package's folders. ``reset``
sets the initial conditions, runs ``run_ic``, trims straight and level (JSBSim's
``do_simple_trim`` 1) and then moves the trimmed pitch/roll/yaw trim into the surface
commands, so what the autopilot's servos send is the whole command (the real MNAV has no
trim channel). JSBSim works in feet, pounds, slugs and Rankine: every value crosses into
SI in ``truth`` and ``set_wind`` and nowhere else.

Physics step: 100 Hz by default (two steps per 50 Hz bus frame). The step is set before the
model loads, because the FCS filters (the servo lags) take their coefficients from the step
at load time. With that, an aileron step's roll-rate response at 100 Hz matches 400 Hz to
within 0.01 rad/s (``tests/unit/test_airframe.py``), and JSBSim's own default is 120 Hz. Trim, on
the other hand, depends on the load-time step: in a probe it converged at 100-125, 140 and
150 Hz and failed at 130 and at 160-300 Hz (the brushless motor's steady-state search,
docs/airframe.md, section 5).

Per run, as MAV3DSim let its user change the aerodynamic coefficients, an aircraft may come
from another JSBSim root (``AircraftSpec.root``, holding ``aircraft/<model>/<model>.xml`` and
``engine/``; the model must have the MINAVE I's control and sensor properties), and its named
coefficients (``aero/coefficient/*``, declared in the model) and mass properties (the
``mass_balance`` elements emptywt, ixx, iyy, izz) overridden: a coefficient is set as a
property after loading, a mass property rewritten in a copy of the model before it; an unknown
name is an AircraftError that lists the known ones, and a condition that no longer trims is a
TrimError naming the overrides.

On the ground (``reset(on_ground=True)``) the aircraft starts at rest on its belly contacts at
the height and pitch where they carry it (``REST_AGL_M``, ``REST_PITCH_DEG``: measured with the
model's contacts, so it starts without a bounce), the terrain's height as given, the throttle
at zero and no trim. ``set_launch`` writes the launcher's force (local NED) and moment (body)
into the model's ``external_reactions`` (``sitl.sim.launch``).

Turbulence uses JSBSim's MIL-F-8785C (Dryden) model, ``atmosphere/turb-type`` 3, with the
standard's wind speed at 20 ft for light / moderate / severe and its probability-of-
exceedance index; the simulator's random seed makes it repeatable.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from pathlib import Path
from typing import NamedTuple

import jsbsim

__all__ = [
    "Truth",
    "JsbsimAircraft",
    "TURBULENCE_LEVELS",
    "TrimError",
    "AIRCRAFT_ROOT",
    "AircraftSpec",
    "AircraftError",
    "PACKAGED",
]

FT = 0.3048
KT = 0.514444
LBF = 4.4482216152605
SLUG_FT2 = 1.3558179483314  # kg m^2
SLUG = 14.593902937206  # kg
REST_AGL_M = 0.0745  # the CG's height at rest on the belly contacts (the model's, measured)
REST_PITCH_DEG = 0.33  # and its pitch (the nose's contact carries less, so sinks less)
PSF_TO_PA = 47.880258888889
AIRCRAFT_ROOT = Path(__file__).resolve().parent

# level: (wind speed at 20 ft in knots, MIL-F-8785C probability-of-exceedance index)
TURBULENCE_LEVELS = {"none": (0.0, 0), "light": (15.0, 1), "moderate": (30.0, 3), "severe": (45.0, 5)}


@contextlib.contextmanager
def quiet_stdout():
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


class AircraftError(ValueError):
    """An aircraft root, coefficient or mass property a scenario names does not exist."""


MASS_ELEMENTS = {"emptywt": "KG", "ixx": "KG*M2", "iyy": "KG*M2", "izz": "KG*M2"}
COEFFICIENT_PREFIX = "aero/coefficient/"


class AircraftSpec(NamedTuple):
    model: str = "minave"
    root: str | None = None  # a JSBSim root (aircraft/<model>/, engine/); None: the packaged MINAVE I
    coefficients: tuple[tuple[str, float], ...] = ()
    mass: tuple[tuple[str, float], ...] = ()

    def describe(self) -> str:
        parts = [self.model if self.root is None else f"{self.model} from {self.root}"]
        parts += [f"{k} = {v:g}" for k, v in self.coefficients + self.mass]
        return ", ".join(parts)


PACKAGED = AircraftSpec()


def _prepared_root(spec: AircraftSpec) -> Path:
    """The root JSBSim loads from: the packaged one or the scenario's, or a copy of it with
    the mass properties rewritten."""
    import re
    import shutil
    import tempfile

    root = Path(spec.root) if spec.root else AIRCRAFT_ROOT
    if not (root / "aircraft" / spec.model / f"{spec.model}.xml").exists():
        raise AircraftError(f"[aircraft] no aircraft/{spec.model}/{spec.model}.xml under {root}")
    if not spec.mass:
        return root
    copy = Path(tempfile.mkdtemp(prefix="minave-aircraft-"))
    shutil.copytree(root, copy, dirs_exist_ok=True, ignore=shutil.ignore_patterns("*.py", "__pycache__"))
    xml = copy / "aircraft" / spec.model / f"{spec.model}.xml"
    text = xml.read_text()
    for name, value in spec.mass:
        if name not in MASS_ELEMENTS:
            raise AircraftError(f"[aircraft.mass] {name!r} unknown; expected one of {', '.join(MASS_ELEMENTS)}")
        pattern = re.compile(rf"<{name} unit=\"[^\"]*\">\s*[-0-9.eE]+\s*</{name}>")
        if not pattern.search(text):
            raise AircraftError(f"[aircraft.mass] {name}: the model has no <{name}> element")
        text = pattern.sub(f'<{name} unit="{MASS_ELEMENTS[name]}"> {value!r} </{name}>', text, count=1)
    xml.write_text(text)
    return copy


class Truth(NamedTuple):
    """The simulated aircraft's true state, SI units, NED / body FRD axes (an immutable record,
    built once a frame: a NamedTuple costs a quarter of a frozen dataclass)."""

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
    on_ground: bool = False  # a contact carries load: the ground pushes on it (its WOW)


# Read every frame, in this order, through property nodes bound once (a bound node read costs
# a third of ``fdm[name]``, which looks the name up each time).
_TRUTH_PROPERTIES = (
    "simulation/sim-time-sec",
    "position/lat-geod-deg",
    "position/long-gc-deg",
    "position/h-sl-meters",
    "position/h-agl-ft",
    "velocities/v-north-fps",
    "velocities/v-east-fps",
    "velocities/v-down-fps",
    "attitude/phi-rad",
    "attitude/theta-rad",
    "attitude/psi-rad",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "accelerations/a-pilot-x-ft_sec2",
    "accelerations/a-pilot-y-ft_sec2",
    "accelerations/a-pilot-z-ft_sec2",
    "velocities/vtrue-fps",
    "velocities/ve-fps",
    "aero/alpha-rad",
    "aero/beta-rad",
    "atmosphere/P-psf",
    "atmosphere/T-R",
    "atmosphere/total-wind-north-fps",
    "atmosphere/total-wind-east-fps",
    "atmosphere/total-wind-down-fps",
    "fcs/throttle-pos-norm",
    "propulsion/engine/propeller-rpm",
    "propulsion/engine/current-amperes",
    "forces/fbz-gear-lbs",
)
_CONTROL_PROPERTIES = ("fcs/aileron-cmd-norm", "fcs/elevator-cmd-norm", "fcs/rudder-cmd-norm", "fcs/throttle-cmd-norm")


class JsbsimAircraft:
    def __init__(self, dt_s: float = 1.0 / 100.0, seed: int = 0, spec: AircraftSpec = PACKAGED) -> None:
        root = _prepared_root(spec)
        with quiet_stdout():  # JSBSim prints a banner on stdout while loading
            self.fdm = jsbsim.FGFDMExec(str(root))
            self.fdm.set_debug_level(0)
            # Before loading: the FCS filters (the servo lags) take their coefficients from the
            # step at load time; set after, they would keep JSBSim's default 1/120 s.
            self.fdm.set_dt(dt_s)
            loaded = self.fdm.load_model(spec.model)
        if not loaded:
            raise AircraftError(f"JSBSim could not load the {spec.model} model from {root}")
        self.spec = spec
        manager = self.fdm.get_property_manager()
        for name, value in spec.coefficients:
            if manager.get_node(COEFFICIENT_PREFIX + name) is None:
                catalog = self.fdm.query_property_catalog(COEFFICIENT_PREFIX).splitlines()
                known = sorted(line.split()[0].split("/")[-1] for line in catalog if line.strip())
                raise AircraftError(
                    f"[aircraft.coefficients] {name!r} is not a coefficient of {spec.model}; known: {', '.join(known)}"
                )
            self.fdm[COEFFICIENT_PREFIX + name] = value
        self.dt_s = dt_s
        self._truth_readers = [self._node(name).get_double_value for name in _TRUTH_PROPERTIES]
        self._control_writers = [self._node(name).set_double_value for name in _CONTROL_PROPERTIES]
        self.seed = seed
        self.trim_controls: dict[str, float] = {}

    def _node(self, name: str):
        node = self.fdm.get_property_manager().get_node(name)
        if node is None:
            raise RuntimeError(f"the MINAVE JSBSim model has no property {name!r}")
        return node

    def reset(
        self,
        lat_deg: float,
        lon_deg: float,
        alt_agl_m: float,
        heading_deg: float,
        airspeed_mps: float,
        trim: bool = True,
        on_ground: bool = False,
        terrain_m: float = 0.0,
    ) -> dict[str, float]:
        """Initial conditions, ``alt_agl_m`` above the ground at ``airspeed_mps`` and trimmed
        straight and level, or at rest on the ground (``on_ground``: the two unused); the
        controls that hold it, which it starts with."""
        fdm = self.fdm
        fdm["simulation/randomseed"] = self.seed
        fdm["ic/lat-geod-deg"] = lat_deg
        fdm["ic/long-gc-deg"] = lon_deg
        fdm["ic/terrain-elevation-ft"] = terrain_m / FT  # the field above sea level; the air at h-sl
        fdm["ic/psi-true-deg"] = heading_deg
        if on_ground:
            return self._rest_on_ground()
        fdm["ic/h-agl-ft"] = alt_agl_m / FT
        wind_n, wind_e, wind_d = (fdm[f"atmosphere/wind-{axis}-fps"] for axis in ("north", "east", "down"))
        if wind_n or wind_e:
            # run_ic sets the air mass from the initial conditions, still air unless told (the
            # wind set_wind gave would be zeroed): the wind there, and the ground velocity that
            # the airspeed along the heading makes in it, so that the trim is relative to the air
            fdm["ic/vw-mag-fps"] = math.hypot(wind_n, wind_e)
            fdm["ic/vw-dir-deg"] = math.degrees(math.atan2(wind_e, wind_n))  # the way it blows
            heading = math.radians(heading_deg)
            fdm["ic/vn-fps"] = airspeed_mps / FT * math.cos(heading) + wind_n
            fdm["ic/ve-fps"] = airspeed_mps / FT * math.sin(heading) + wind_e
            fdm["ic/vd-fps"] = 0.0
        else:
            fdm["ic/vt-fps"] = airspeed_mps / FT
            fdm["ic/gamma-deg"] = 0.0
        fdm["ic/phi-deg"] = 0.0
        fdm.run_ic()
        fdm["atmosphere/wind-down-fps"] = wind_d  # the initial conditions carry no vertical wind
        fdm["propulsion/set-running"] = -1
        fdm["fcs/throttle-cmd-norm"] = 0.65
        if trim:
            try:
                with quiet_stdout():
                    fdm["simulation/do_simple_trim"] = 1
            except Exception as err:  # jsbsim.TrimFailureError and friends
                overrides = f" with {self.spec.describe()}" if self.spec.coefficients or self.spec.mass else ""
                raise TrimError(f"trim failed at {airspeed_mps} m/s, {alt_agl_m} m{overrides}: {err}") from None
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

    def _rest_on_ground(self) -> dict[str, float]:
        fdm = self.fdm
        wind = [fdm[f"atmosphere/wind-{axis}-fps"] for axis in ("north", "east", "down")]
        fdm["ic/h-agl-ft"] = REST_AGL_M / FT
        fdm["ic/vt-fps"] = 0.0
        fdm["ic/theta-deg"] = REST_PITCH_DEG
        fdm["ic/phi-deg"] = 0.0
        fdm.run_ic()
        for axis, value in zip(("north", "east", "down"), wind, strict=True):  # run_ic stilled the air
            fdm[f"atmosphere/wind-{axis}-fps"] = value
        # not propulsion/set-running: that spins the propeller up to its running speed (the
        # brushless motor starts from rest without it)
        self.trim_controls = {"aileron": 0.0, "elevator": 0.0, "rudder": 0.0, "throttle": 0.0}
        self.set_controls(**self.trim_controls)
        return dict(self.trim_controls)

    @property
    def mass_kg(self) -> float:
        return self.fdm["inertia/mass-slugs"] * SLUG

    @property
    def inertia_kgm2(self) -> tuple[float, float, float]:
        ixx, iyy, izz = (self.fdm[f"inertia/i{axis}-slugs_ft2"] * SLUG_FT2 for axis in ("xx", "yy", "zz"))
        return ixx, iyy, izz

    def set_launch(self, force_ned_n: tuple[float, float, float], moment_body_nm: tuple[float, float, float]) -> None:
        """The launcher's force (N, local NED, at the CG) and moment (N m, body axes)."""
        fdm = self.fdm
        force = math.sqrt(sum(f * f for f in force_ned_n))
        fdm["external_reactions/launch/magnitude"] = force / LBF
        if force > 0.0:
            for axis, f in zip("xyz", force_ned_n, strict=True):
                fdm[f"external_reactions/launch/{axis}"] = f / force
        moment = math.sqrt(sum(m * m for m in moment_body_nm))
        fdm["external_reactions/launch-hold/magnitude-lbsft"] = moment / (LBF * FT)
        if moment > 0.0:
            for axis, m in zip("lmn", moment_body_nm, strict=True):
                fdm[f"external_reactions/launch-hold/{axis}"] = m / moment

    def set_controls(self, aileron: float, elevator: float, rudder: float, throttle: float) -> None:
        set_aileron, set_elevator, set_rudder, set_throttle = self._control_writers
        set_aileron(aileron)
        set_elevator(elevator)
        set_rudder(rudder)
        set_throttle(throttle)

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
        (
            t,
            lat,
            lon,
            h_sl_m,
            h_agl_ft,
            vn,
            ve,
            vd,
            phi,
            theta,
            psi,
            p,
            q,
            r,
            ax,
            ay,
            az,
            vtrue,
            ve_fps,
            alpha,
            beta,
            p_psf,
            t_r,
            wn,
            we,
            wd,
            throttle,
            rpm,
            amps,
            gear_z_lbs,
        ) = [read() for read in self._truth_readers]
        return Truth(
            t,
            lat,
            lon,
            h_sl_m,
            h_agl_ft * FT,
            (vn * FT, ve * FT, vd * FT),
            phi,
            theta,
            psi,
            (p, q, r),
            (ax * FT, ay * FT, az * FT),
            vtrue * FT,
            ve_fps * FT,
            alpha,
            beta,
            p_psf * PSF_TO_PA,
            t_r * (5.0 / 9.0),
            (wn * FT, we * FT, wd * FT),
            throttle,
            rpm,
            amps,
            gear_z_lbs < 0.0,
        )
