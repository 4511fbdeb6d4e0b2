"""Shared fakes for in-process vehicle tests: a point-mass world flown by the vehicle's servo
outputs, feeding the null board's mailboxes, and a harness that runs the daemon's real task
table (scheduler, containment, adapter without links) on the manual clock.

Theory of operation (``World``)
-------------------------------
The world reads back the pulses the vehicle last wrote to the null board's servos and decodes
them with the airframe's own servo calibration (1000-2000 us, centre 1500, none reversed: a
SERVOn_* parameter that disagrees mis-drives the aircraft, as it would the real one). It then
flies a point mass in coordinated flight through the air, in the world's own frame: north,
east and ``alt_m`` metres above home, whose altitude is ``HOME[2]`` AMSL; the aircraft starts
over home at home's altitude (as the SITL starts in the air where the daemon takes home), so
the daemon's home is ``HOME`` and its home-relative altitude is ``alt_m``.

* Roll: the aileron, less its trim, asks a roll rate proportional to it and to the dynamic
  pressure's square root (airspeed); the roll rate follows with a first-order lag and is
  limited.
* Pitch: the elevator (+ trailing edge down, nose down) sets the angle of attack through a
  first-order lag; lift is the trim lift scaled by the dynamic pressure and by the angle of
  attack's excess over trim, capped at the stall. The flight-path angle turns with lift less
  gravity, the heading with the lift's horizontal part, g n sin(bank) / (V cos(gamma)); the
  pitch attitude is path angle plus angle of attack.
* Energy: thrust, quadratic in throttle (rpm follows the ESC's voltage) and independent of
  airspeed, less parasitic drag (~ V^2) and induced drag (~ n^2 / V^2), less g sin(gamma).
* Wind is a steady horizontal air mass: it moves the aircraft over the ground, not the air.

The constants are the MINAVE I's (the ``TRIM_*`` defaults come from the team's JSBSim model):
at 17 m/s true airspeed at home's density it trims level at aileron 0.009, elevator 0.121 and
throttle 0.68; full throttle climbs at 4 m/s there, idle glides at 1 in 4.7, full aileron rolls
at 160 deg/s. The default gains fly it; a sign error in a loop or the mixer does not.

Sensors: the IMU is the exact specific force (kinematic acceleration less gravity, in body
axes) and the body rates of the flown attitude, so the real attitude filter (``truth=False``)
can fly it; GPS (4 Hz, 0.1 s late as the estimator expects) and truth carry the same velocity,
climb included; the barometer reads the ISA pressure of the AMSL altitude at 20 degC, the pitot
the equivalent airspeed at that density.

The ground (``ground``; a world built ``on_ground`` has one) is flat at home's altitude: parked
(``on_ground``) nothing moves and the IMU reads level and at rest. ``launch`` throws it as
ArduPilot's SITL does (10 m/s^2 for 1 s by hand): lifted to ``height_m``, pushed along the
heading for the duration on a path held at the launch pitch, then released to fly. Meeting the
ground it lands on its belly: the altitude clamps at 0, the path angle and bank go to 0, and
it slides on friction (GROUND_FRICTION g, less thrust, plus drag, without wind) to rest,
parked again; ``touchdown`` keeps where and how it first touched (north, east, sink m/s,
airspeed m/s). Lift above the weight while sliding takes it off again.

Not modelled: sideslip and the rudder, moments and inertia beyond the two lags, engine lag,
compressibility, turbulence, sensor noise beyond a tiny dither, wheels (thrust alone cannot
overcome the belly's friction). It is a test fake, not the simulator.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from autopilot.daemon import Daemon
from autopilot.estimation.geodesy import LocalFrame
from hal.atmosphere import AIR_GAS_CONSTANT_J_KG_K, GRAVITY_MPS2, RHO0_KGPM3, isa_pressure_pa, pressure_altitude_m
from hal.contracts import AirspeedSample, BaroSample, BatterySample, GnssSample, ImuSample, RcSample, TruthSample
from hal.null import NullBoard

G = GRAVITY_MPS2
BATT_VOLT_MULT, BATT_AMP_PERVLT = 10.1, 17.0  # the parameters' defaults
HOME = (19.5, -99.1, 2240.0)
GPS_PERIOD_US = 250_000
GPS_LAG_US = 100_000  # the receiver's latency (GPS_LAG_S's default)
AIR_TEMP_C = 20.0


def air_pressure(alt_amsl_m: float) -> float:
    return isa_pressure_pa(min(max(alt_amsl_m, -1000.0), 30_000.0))  # finite however far it flies


def air_density(alt_amsl_m: float) -> float:
    return air_pressure(alt_amsl_m) / (AIR_GAS_CONSTANT_J_KG_K * (AIR_TEMP_C + 273.15))


# The airframe (MINAVE I, 0.95 kg, S 0.30 m^2): trim point, control powers, limits.
V_TRIM_MPS = 17.0
RHO_TRIM = air_density(HOME[2])
AILERON_TRIM, ELEVATOR_TRIM, THROTTLE_TRIM = 0.009, 0.121, 0.68
ROLL_RATE_PER_AILERON = math.radians(160.0)  # rad/s per unit aileron at V_TRIM
ROLL_TAU_S = 0.3
ROLL_RATE_MAX = math.radians(150.0)
ALPHA_TRIM_RAD = math.radians(-0.6)
ALPHA_PER_ELEVATOR = 0.126  # rad of angle of attack per unit elevator (20 deg throw)
ALPHA_TAU_S = 0.2
ALPHA_LIFT_SPAN_RAD = 0.042  # CL_trim / CL_alpha: this much more alpha doubles the lift
LOAD_MAX = 4.7  # CL_max / CL_trim: the stall caps the lift
DRAG_TRIM = 2.08  # m/s^2: drag over mass at the trim point (lift over drag 4.7)
INDUCED_SHARE = 0.25  # of the trim drag
THRUST_FULL = DRAG_TRIM / THROTTLE_TRIM**2  # m/s^2 at full throttle: thrust ~ throttle^2 (rpm ~ volts)
V_MIN_MPS, V_MAX_MPS, GAMMA_MAX_RAD = 1.0, 60.0, 1.45  # keep the integration finite
GROUND_FRICTION = 0.5  # sliding friction coefficient of the belly
REST_SPEED_MPS = 0.2  # sliding slower than this: at rest


def decode_servos(pulses_us: tuple[float, ...] | None) -> tuple[float, float, float]:
    """(aileron, elevator, throttle) from the pulses; before the first write: neutral, idle."""
    if pulses_us is None:
        return AILERON_TRIM, ELEVATOR_TRIM, 0.0
    ail, elev, thr = pulses_us[0], pulses_us[1], pulses_us[2]
    return (ail - 1500.0) / 500.0, (elev - 1500.0) / 500.0, min(max((thr - 1000.0) / 1000.0, 0.0), 1.0)


OPEN_HARNESSES: list[Harness] = []  # tests/unit/conftest.py closes what a test left open


@dataclass
class World:
    """A servo-driven point mass (see the module's theory of operation). ``alt_m`` is metres
    above ``HOME`` (``HOME[2]`` AMSL), ``airspeed_mps`` the true airspeed, ``bank_rad`` and
    ``heading_rad`` the attitude flown; each may be set between steps (a teleport). The daemon
    takes home at its first fix: a world started elsewhere than over ``HOME`` at ``alt_m`` 0
    (without a restored home) puts the daemon's home there. A world handed to a second Harness
    flies on (an in-flight restart of the daemon, not of the aircraft)."""

    north_m: float = 0.0
    east_m: float = 0.0
    alt_m: float = 0.0
    heading_rad: float = 0.0
    airspeed_mps: float = V_TRIM_MPS
    bank_rad: float = 0.0
    path_angle_rad: float = 0.0
    alpha_rad: float = ALPHA_TRIM_RAD
    roll_rate_rads: float = 0.0
    wind_ne_mps: tuple[float, float] = (0.0, 0.0)
    frame: LocalFrame = field(default_factory=lambda: LocalFrame(*HOME))
    on_ground: bool = False  # parked: nothing moves, the IMU reads level and at rest
    ground: bool | None = None  # a ground at alt_m 0 to land on (None: as on_ground)
    touchdown: tuple[float, float, float, float] | None = None  # (north, east, sink, airspeed) first contact
    sliding: bool = False
    _launch_left_s: float = 0.0
    _launch_accel_mps2: float = 0.0
    imu: bool = True
    gps: bool = True
    gps_sats: int = 10  # what the receiver reports of its fix
    gps_h_acc_m: float = 1.0
    baro: bool = True
    baro_glitch_pa: float | None = None  # the barometer reads this pressure instead of the air's
    pitot: bool = True
    freeze_imu: bool = False
    rc: tuple[tuple[int, ...], bool] | None = None  # (channels, signal) or no receiver
    battery: tuple[float, float] | None = None  # (pack volts, amperes) through the default calibration
    accel_bias_mps2: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the IMU's own errors
    gyro_bias_rads: tuple[float, float, float] = (0.0, 0.0, 0.0)
    _n: int = 0
    _last_gps_us: int = -GPS_PERIOD_US
    _frozen: ImuSample | None = None
    _past: deque[tuple[int, tuple]] = field(default_factory=lambda: deque(maxlen=64))  # (t_us, fix): GPS latency
    _specific_force: tuple[float, float, float] = (0.0, 0.0, -G)
    _body_rates: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.ground is None:
            self.ground = self.on_ground

    @property
    def pitch_rad(self) -> float:
        return self.path_angle_rad + self.alpha_rad

    def launch(
        self,
        accel_mps2: float = 10.0,
        duration_s: float = 1.0,
        pitch_deg: float = 5.0,
        height_m: float = 1.5,
        bank_deg: float = 0.0,
    ) -> None:
        """Throw it (hand 10 m/s^2 for 1 s, catapult 15 for 2, bungee 7 for 4) along its heading
        from ``height_m`` on a path at ``pitch_deg``; a bad throw: nose down, banked, too slow."""
        self.on_ground = self.sliding = False
        self.alt_m = max(self.alt_m, height_m)
        self.airspeed_mps = max(self.airspeed_mps, V_MIN_MPS)
        self.path_angle_rad, self.bank_rad = math.radians(pitch_deg), math.radians(bank_deg)
        self.alpha_rad = ALPHA_TRIM_RAD
        self._launch_left_s, self._launch_accel_mps2 = duration_s, accel_mps2

    def step(self, pulses_us: tuple[float, ...] | None, dt: float) -> None:
        if self.on_ground:
            self.airspeed_mps = self.bank_rad = self.path_angle_rad = self.roll_rate_rads = 0.0
            self._specific_force, self._body_rates = (0.0, 0.0, -G), (0.0, 0.0, 0.0)
            return
        if self.sliding:
            self._slide(pulses_us, dt)
            return
        aileron, elevator, throttle = decode_servos(pulses_us)
        v, gamma, phi = self.airspeed_mps, self.path_angle_rad, self.bank_rad
        q_ratio = air_density(HOME[2] + self.alt_m) * v * v / (RHO_TRIM * V_TRIM_MPS * V_TRIM_MPS)
        roll_lag = min(1.0, dt / ROLL_TAU_S)
        rate_cmd = ROLL_RATE_PER_AILERON * (aileron - AILERON_TRIM) * math.sqrt(q_ratio)
        roll_rate = min(
            max(self.roll_rate_rads + roll_lag * (rate_cmd - self.roll_rate_rads), -ROLL_RATE_MAX), ROLL_RATE_MAX
        )
        alpha_cmd = ALPHA_TRIM_RAD + ALPHA_PER_ELEVATOR * (ELEVATOR_TRIM - elevator)
        alpha_dot = (alpha_cmd - self.alpha_rad) * min(1.0 / ALPHA_TAU_S, 1.0 / dt)
        load = q_ratio * (1.0 + (self.alpha_rad - ALPHA_TRIM_RAD) / ALPHA_LIFT_SPAN_RAD)
        load = min(max(load, -0.5 * LOAD_MAX * q_ratio), LOAD_MAX * q_ratio)  # n = lift / weight
        drag = DRAG_TRIM * ((1.0 - INDUCED_SHARE) * q_ratio + INDUCED_SHARE * load * load / max(q_ratio, 0.05))
        thrust = THRUST_FULL * throttle * throttle
        v_safe = max(v, 3.0)
        v_dot = thrust - drag - G * math.sin(gamma)
        gamma_dot = G * (load * math.cos(phi) - math.cos(gamma)) / v_safe
        psi_dot = G * load * math.sin(phi) / (v_safe * math.cos(gamma))
        if self._launch_left_s > 0.0:  # the hand or the catapult guides it: the path is held
            self._launch_left_s -= dt
            v_dot += self._launch_accel_mps2
            gamma_dot = psi_dot = 0.0
            roll_rate = 0.0
        self._imu_from(v_dot, gamma_dot, psi_dot, alpha_dot, roll_rate)
        vn, ve = self.ground_velocity()
        self.north_m += vn * dt
        self.east_m += ve * dt
        self.alt_m += v * math.sin(gamma) * dt
        self.airspeed_mps = min(max(v + v_dot * dt, V_MIN_MPS), V_MAX_MPS)
        self.path_angle_rad = min(max(gamma + gamma_dot * dt, -GAMMA_MAX_RAD), GAMMA_MAX_RAD)
        self.heading_rad = math.remainder(self.heading_rad + psi_dot * dt, math.tau)
        self.bank_rad = math.remainder(phi + roll_rate * dt, math.tau)
        self.roll_rate_rads = roll_rate
        self.alpha_rad += alpha_dot * dt
        if self.ground and self.alt_m <= 0.0:
            self._touch_down()

    def _touch_down(self) -> None:
        v, gamma = self.airspeed_mps, self.path_angle_rad
        if self.touchdown is None:
            self.touchdown = (self.north_m, self.east_m, max(-v * math.sin(gamma), 0.0), v)
        self.alt_m = 0.0
        self.path_angle_rad = self.bank_rad = self.roll_rate_rads = 0.0
        self.airspeed_mps = v * math.cos(gamma)
        self.sliding = True

    def _slide(self, pulses_us: tuple[float, ...] | None, dt: float) -> None:
        """On the belly: friction and drag slow it, thrust pushes; lift above the weight lifts it."""
        _, elevator, throttle = decode_servos(pulses_us)
        v = self.airspeed_mps
        q_ratio = air_density(HOME[2]) * v * v / (RHO_TRIM * V_TRIM_MPS * V_TRIM_MPS)
        alpha_cmd = ALPHA_TRIM_RAD + ALPHA_PER_ELEVATOR * (ELEVATOR_TRIM - elevator)
        self.alpha_rad += (alpha_cmd - self.alpha_rad) * min(dt / ALPHA_TAU_S, 1.0)
        load = min(q_ratio * (1.0 + (self.alpha_rad - ALPHA_TRIM_RAD) / ALPHA_LIFT_SPAN_RAD), LOAD_MAX * q_ratio)
        if load > 1.0:
            self.sliding = False  # flying again
            return
        friction = GROUND_FRICTION * G * (1.0 - max(load, 0.0))
        v_dot = THRUST_FULL * throttle * throttle - DRAG_TRIM * q_ratio - friction
        self.airspeed_mps = max(v + v_dot * dt, 0.0)
        self.north_m += v * math.cos(self.heading_rad) * dt
        self.east_m += v * math.sin(self.heading_rad) * dt
        self._specific_force, self._body_rates = (v_dot if self.airspeed_mps > 0.0 else 0.0, 0.0, -G), (0.0, 0.0, 0.0)
        if self.airspeed_mps < REST_SPEED_MPS:
            self.sliding, self.on_ground = False, True

    def ground_velocity(self) -> tuple[float, float]:
        if self.sliding:
            return self.airspeed_mps * math.cos(self.heading_rad), self.airspeed_mps * math.sin(self.heading_rad)
        return self._air_velocity()

    def _imu_from(self, v_dot: float, gamma_dot: float, psi_dot: float, alpha_dot: float, roll_rate: float) -> None:
        """Specific force and body rates of the attitude (bank, path angle + alpha, heading)."""
        v, gamma, psi = self.airspeed_mps, self.path_angle_rad, self.heading_rad
        cg, sg, cs, ss = math.cos(gamma), math.sin(gamma), math.cos(psi), math.sin(psi)
        an = v_dot * cg * cs - v * gamma_dot * sg * cs - v * psi_dot * cg * ss
        ae = v_dot * cg * ss - v * gamma_dot * sg * ss + v * psi_dot * cg * cs
        ad = -v_dot * sg - v * gamma_dot * cg - G  # less gravity: the specific force
        phi, theta = self.bank_rad, self.pitch_rad
        cp, sp, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        self._specific_force = (
            ct * cs * an + ct * ss * ae - st * ad,
            (sp * st * cs - cp * ss) * an + (sp * st * ss + cp * cs) * ae + sp * ct * ad,
            (cp * st * cs + sp * ss) * an + (cp * st * ss - sp * cs) * ae + cp * ct * ad,
        )
        theta_dot = gamma_dot + alpha_dot
        self._body_rates = (
            roll_rate - psi_dot * st,
            theta_dot * cp + psi_dot * ct * sp,
            -theta_dot * sp + psi_dot * ct * cp,
        )

    def _air_velocity(self) -> tuple[float, float]:
        horizontal = self.airspeed_mps * math.cos(self.path_angle_rad)
        return (
            horizontal * math.cos(self.heading_rad) + self.wind_ne_mps[0],
            horizontal * math.sin(self.heading_rad) + self.wind_ne_mps[1],
        )

    def publish(self, board: NullBoard) -> None:
        t = board.clock.now_us()
        self._n += 1
        lat, lon, _ = self.frame.to_lla(self.north_m, self.east_m, 0.0)
        alt = self.frame.alt0_m + self.alt_m  # a flat earth: the same height for the GPS and the baro at any range
        vn, ve = self.ground_velocity() if not self.on_ground else (0.0, 0.0)
        vd = -self.airspeed_mps * math.sin(self.path_angle_rad)
        dither = 1e-3 * math.sin(self._n)  # a live sensor never repeats itself exactly
        if self.imu:
            (fx, fy, fz), (p, q, r) = self._specific_force, self._body_rates
            (bax, bay, baz), (bgx, bgy, bgz) = self.accel_bias_mps2, self.gyro_bias_rads
            accel, gyro = (fx + dither + bax, fy + bay, fz + baz), (p + bgx, q + bgy, r + dither + bgz)
            sample = ImuSample(t, accel, gyro, temp_c=AIR_TEMP_C)
            if self.freeze_imu:
                self._frozen = self._frozen or sample
                sample = ImuSample(t, self._frozen.accel_mps2, self._frozen.gyro_rads, temp_c=AIR_TEMP_C)
            else:
                self._frozen = None
            board.imu.put(sample)
        if self._past and t < self._past[-1][0]:
            self._past.clear()  # a new board: its clock starts again
        self._past.append((t, (lat, lon, alt, (vn, ve, vd))))
        if self.gps and not 0 <= t - self._last_gps_us < GPS_PERIOD_US:
            self._last_gps_us = t
            fix = next(f for at, f in reversed(self._past) if at <= t - GPS_LAG_US or at == self._past[0][0])
            board.gnss.put(GnssSample(t, *fix, 3, self.gps_sats, h_acc_m=self.gps_h_acc_m))
        if self.baro and self.baro_glitch_pa is not None:
            p = self.baro_glitch_pa
            board.baro.put(BaroSample(t, p, AIR_TEMP_C, pressure_altitude_m(p) if p >= 0.0 else math.nan))
        elif self.baro:
            board.baro.put(BaroSample(t, air_pressure(alt), AIR_TEMP_C, alt + dither))
        if self.pitot:
            eas = self.airspeed_mps * math.sqrt(air_density(alt) / RHO0_KGPM3)
            board.airspeed.put(AirspeedSample(t, eas + dither))
        if self.rc is not None:
            board.rc.put(RcSample(t, self.rc[0], self.rc[1]))
        if self.battery is not None:
            volts, amps = self.battery
            board.battery.put(BatterySample(t, volts / BATT_VOLT_MULT, amps / BATT_AMP_PERVLT))
        board.truth.put(
            TruthSample(
                t,
                lat,
                lon,
                alt,
                (vn, ve, vd),
                self.bank_rad,
                self.pitch_rad,
                self.heading_rad,
                self.airspeed_mps,
                self.wind_ne_mps,
            )
        )


class Harness:
    """The daemon's wiring on a null board; ``run(seconds)`` flies it at 100 Hz, the IO worker
    drained after each cycle."""

    def __init__(
        self, cfg: dict | None = None, world: World | None = None, truth: bool = True, battery: bool = False
    ) -> None:
        cfg = dict(cfg or {})
        cfg.setdefault("link", {"urls": []})
        vehicle_cfg = {"initial_mode": "AUTO", "auto_arm": True, "truth": truth} | cfg.get("vehicle", {})
        cfg["vehicle"] = vehicle_cfg
        self.null = NullBoard(with_truth=True, with_battery=battery)
        self.world = world or World()
        self.daemon = Daemon(cfg, self.null.board)
        OPEN_HARNESSES.append(self)
        self.vehicle = self.daemon.vehicle
        self.vehicle.on_event = None
        self.events: list[str] = []
        self.vehicle.on_event = lambda t, sev, text: self.events.append(text)

    @property
    def now_us(self) -> int:
        return self.null.clock.now_us()

    def run(self, seconds: float, dt: float = 0.01) -> None:
        for _ in range(round(seconds / dt)):
            self.null.clock.advance(dt)
            self.world.step(self.null.servos.pulses_us, dt)
            self.world.publish(self.null)
            self.daemon.scheduler.run_due(self.now_us)
            self.daemon.io.drain(5.0)  # the disk keeps up with the manual clock: replies are deterministic

    def run_until(self, predicate, seconds: float, dt: float = 0.01) -> bool:
        for _ in range(round(seconds / dt)):
            self.run(dt, dt)
            if predicate():
                return True
        return False

    def latlon(self, north_m: float, east_m: float) -> tuple[float, float]:
        lat, lon, _ = self.world.frame.to_lla(north_m, east_m, 0.0)
        return lat, lon

    def close(self) -> None:
        if self in OPEN_HARNESSES:
            OPEN_HARNESSES.remove(self)
            self.daemon.adapter.close()
            self.daemon.io.close()
