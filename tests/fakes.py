"""Shared fakes for in-process vehicle tests: a kinematic world that flies the vehicle's own
bank and altitude demands and feeds the null board's mailboxes, and a harness that runs the
daemon's real task table (scheduler, containment, adapter without links) on the manual clock."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from autopilot.daemon import Daemon
from autopilot.estimation.geodesy import LocalFrame
from autopilot.vehicle import Vehicle
from hal.contracts import AirspeedSample, BaroSample, BatterySample, GnssSample, ImuSample, RcSample, TruthSample
from hal.null import NullBoard

G = 9.80665
BATT_VOLT_MULT, BATT_AMP_PERVLT = 10.1, 17.0  # the parameters' defaults
HOME = (19.5, -99.1, 2240.0)
GPS_PERIOD_US = 250_000
OPEN_HARNESSES: list[Harness] = []  # tests/unit/conftest.py closes what a test left open


@dataclass
class World:
    """Coordinated, kinematic flight: bank follows the demand with a 0.2 s lag, the turn rate
    is g tan(bank)/V, the altitude follows the demand at 3 m/s at most."""

    north_m: float = 0.0
    east_m: float = 0.0
    alt_m: float = 100.0
    heading_rad: float = 0.0
    airspeed_mps: float = 17.0
    bank_rad: float = 0.0
    wind_ne_mps: tuple[float, float] = (0.0, 0.0)
    frame: LocalFrame = field(default_factory=lambda: LocalFrame(*HOME))
    imu: bool = True
    gps: bool = True
    baro: bool = True
    pitot: bool = True
    freeze_imu: bool = False
    rc: tuple[tuple[int, ...], bool] | None = None  # (channels, signal) or no receiver
    battery: tuple[float, float] | None = None  # (pack volts, amperes) through the default calibration
    accel_bias_mps2: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the IMU's own errors
    gyro_bias_rads: tuple[float, float, float] = (0.0, 0.0, 0.0)
    _n: int = 0
    _last_gps_us: int = -GPS_PERIOD_US
    _frozen: ImuSample | None = None

    def step(self, v: Vehicle, dt: float) -> None:
        bank_cmd = v.demands.roll_rad if math.isfinite(v.demands.roll_rad) else 0.0
        self.bank_rad += (max(-0.8, min(0.8, bank_cmd)) - self.bank_rad) * min(1.0, dt / 0.2)
        self.heading_rad += G * math.tan(self.bank_rad) / self.airspeed_mps * dt
        vn, ve = self.ground_velocity()
        self.north_m += vn * dt
        self.east_m += ve * dt
        target = v.demands.alt_rel_m if math.isfinite(v.demands.alt_rel_m) else self.alt_m
        climb = max(-3.0, min(3.0, target - self.alt_m))
        self.alt_m += climb * dt

    def ground_velocity(self) -> tuple[float, float]:
        return (
            self.airspeed_mps * math.cos(self.heading_rad) + self.wind_ne_mps[0],
            self.airspeed_mps * math.sin(self.heading_rad) + self.wind_ne_mps[1],
        )

    def publish(self, board: NullBoard) -> None:
        t = board.clock.now_us()
        self._n += 1
        lat, lon, alt = self.frame.to_lla(self.north_m, self.east_m, -self.alt_m)
        vn, ve = self.ground_velocity()
        dither = 1e-3 * math.sin(self._n)  # a live sensor never repeats itself exactly
        if self.imu:
            (bax, bay, baz), (bgx, bgy, bgz) = self.accel_bias_mps2, self.gyro_bias_rads
            sample = ImuSample(
                t,
                (dither + bax, bay, baz - G),
                (bgx, bgy, G * math.tan(self.bank_rad) / self.airspeed_mps + dither + bgz),
            )
            if self.freeze_imu:
                self._frozen = self._frozen or sample
                sample = ImuSample(t, self._frozen.accel_mps2, self._frozen.gyro_rads)
            else:
                self._frozen = None
            board.imu.put(sample)
        if self.gps and t - self._last_gps_us >= GPS_PERIOD_US:
            self._last_gps_us = t
            board.gnss.put(GnssSample(t, lat, lon, alt, (vn, ve, 0.0), 3, 10))
        if self.baro:
            board.baro.put(BaroSample(t, 101325.0 * (1 - alt / 44330.0) ** 5.255, 20.0, alt + dither))
        if self.pitot:
            board.airspeed.put(AirspeedSample(t, self.airspeed_mps + dither))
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
                (vn, ve, 0.0),
                self.bank_rad,
                0.0,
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
            self.world.step(self.vehicle, dt)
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
