"""Ground calibration of the IMU: gyro offsets and the level trim (ArduPlane's INS_GYROFFS_*
and AHRS_TRIM_*), and their use on every sample.

Theory of operation
-------------------
Neither error can be found in flight. A horizontal accelerometer bias b reads, in coordinated
flight as at rest, exactly like a tilt of b/g: the GPS-aided levelling (``attitude``) then
holds the attitude that much off, and the autopilot flies a bank that much steeper than it
believes (1 degree for b = 0.17 m/s^2). A gyro offset is learnt in flight by the attitude
filter's integral term, but only over tens of seconds, during which it tilts the attitude
by offset / AHRS_KP. So, as in ArduPlane, both are measured on the ground, disarmed, with the
aircraft still and (for the level trim) level, and kept as parameters:

- gyro (MAV_CMD_PREFLIGHT_CALIBRATION param1 = 1): INS_GYROFFS_X/Y/Z = the mean rate;
- level (param5 = 2, Mission Planner's "Calibrate Level", QGroundControl's "Level Horizon"):
  AHRS_TRIM_X/Y = the roll and pitch the accelerometer's mean reads.

Each sample is then corrected before any filter sees it: the offsets are taken from the rates,
and both vectors are rotated from the sensor's frame into the airframe's by the trim (the
frame the trim says is level). The window the calibrations average is the last
``WINDOW_SAMPLES`` raw samples, always kept, so a calibration answers at once; it is refused,
with the reason, when the window is short or shows motion, and nothing is changed then.
"""

from __future__ import annotations

import math
from collections import deque

from autopilot.params import ParamRegistry, ParamSpec
from hal.atmosphere import GRAVITY_MPS2
from hal.contracts import ImuSample

__all__ = ["PARAMS", "ImuCalibration"]

WINDOW_SAMPLES = 100  # raw IMU samples averaged (1 s at 100 Hz)
WINDOW_MIN_S = 0.5  # a calibration needs at least this much of them
STILL_RATE_SPREAD_RADS = math.radians(2.0)  # larger swings of any rate about its mean: moving
STILL_ACCEL_SPREAD_MPS2 = 0.5  # larger swings of any specific-force axis: moving
STILL_GRAVITY_TOLERANCE_MPS2 = 0.5  # the mean specific force's magnitude within this of g
TRIM_MAX_RAD = math.radians(10.0)  # ArduPlane's AHRS_TRIM range: more is a mounting error
GYRO_OFFSET_MAX_RADS = math.radians(10.0)

TRIM_NAMES = ("AHRS_TRIM_X", "AHRS_TRIM_Y")
GYRO_OFFSET_NAMES = ("INS_GYROFFS_X", "INS_GYROFFS_Y", "INS_GYROFFS_Z")

PARAMS = (
    *(
        ParamSpec(name, 0.0, -TRIM_MAX_RAD, TRIM_MAX_RAD, "rad", f"level trim, {axis} (set by the level calibration)")
        for name, axis in zip(TRIM_NAMES, ("roll", "pitch"), strict=True)
    ),
    *(
        ParamSpec(
            name, 0.0, -GYRO_OFFSET_MAX_RADS, GYRO_OFFSET_MAX_RADS, "rad/s", f"gyro offset, {axis} (gyro calibration)"
        )
        for name, axis in zip(GYRO_OFFSET_NAMES, "xyz", strict=True)
    ),
)

Vector = tuple[float, float, float]


def _mean(rows: list[Vector]) -> Vector:
    n = len(rows)
    return (sum(r[0] for r in rows) / n, sum(r[1] for r in rows) / n, sum(r[2] for r in rows) / n)


def _spread(rows: list[Vector], mean: Vector) -> float:
    return max(abs(r[i] - mean[i]) for r in rows for i in range(3))


def level_angles(accel: Vector) -> tuple[float, float]:
    """Roll and pitch that a specific force at rest says the sensor has."""
    fx, fy, fz = accel
    return math.atan2(-fy, -fz), math.atan2(fx, math.hypot(fy, fz))


class ImuCalibration:
    """Keeps the raw window, corrects samples with the stored calibration, runs calibrations."""

    def __init__(self, params: ParamRegistry) -> None:
        self.p = params
        self.window: deque[tuple[int, Vector, Vector]] = deque(maxlen=WINDOW_SAMPLES)
        self._offsets: Vector = (0.0, 0.0, 0.0)
        self._rotation: tuple[Vector, Vector, Vector] | None = None  # sensor -> airframe
        self._load()
        params.subscribe(self._on_param)

    def _on_param(self, name: str, value: float) -> None:
        if name in TRIM_NAMES or name in GYRO_OFFSET_NAMES:
            self._load()

    def _load(self) -> None:
        p = self.p
        self._offsets = (p["INS_GYROFFS_X"], p["INS_GYROFFS_Y"], p["INS_GYROFFS_Z"])
        roll, pitch = p["AHRS_TRIM_X"], p["AHRS_TRIM_Y"]
        if roll == 0.0 and pitch == 0.0:
            self._rotation = None
            return
        # the airframe's axes in the sensor's: a sensor reading v maps to R v (R = the trim's
        # body-to-level rotation, roll then pitch)
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        self._rotation = ((cp, sp * sr, sp * cr), (0.0, cr, -sr), (-sp, cp * sr, cp * cr))

    def correct(self, m: ImuSample) -> ImuSample:
        """Record the raw sample, return it corrected (the same object when nothing is stored)."""
        self.window.append((m.t_us, m.accel_mps2, m.gyro_rads))
        ox, oy, oz = self._offsets
        rot = self._rotation
        if rot is None and ox == 0.0 and oy == 0.0 and oz == 0.0:
            return m
        gx, gy, gz = m.gyro_rads
        gyro = (gx - ox, gy - oy, gz - oz)
        accel = m.accel_mps2
        if rot is not None:
            gyro, accel = _rotate(rot, gyro), _rotate(rot, accel)
        return ImuSample(m.t_us, accel, gyro, m.mag_gauss, m.temp_c)

    def _still_window(self) -> tuple[list[Vector], list[Vector]] | str:
        """The window's accel and gyro rows, or why they cannot be used."""
        if len(self.window) < 2 or (self.window[-1][0] - self.window[0][0]) * 1e-6 < WINDOW_MIN_S:
            return f"need {WINDOW_MIN_S:.1f} s of IMU samples"
        accel = [row[1] for row in self.window]
        gyro = [row[2] for row in self.window]
        a_mean, g_mean = _mean(accel), _mean(gyro)
        if _spread(gyro, g_mean) > STILL_RATE_SPREAD_RADS:
            return f"moving (rates swing {math.degrees(_spread(gyro, g_mean)):.1f} deg/s)"
        if _spread(accel, a_mean) > STILL_ACCEL_SPREAD_MPS2:
            return f"moving (accel swings {_spread(accel, a_mean):.2f} m/s^2)"
        norm = math.sqrt(sum(x * x for x in a_mean))
        if abs(norm - GRAVITY_MPS2) > STILL_GRAVITY_TOLERANCE_MPS2:
            return f"not at rest (|f| {norm:.2f} m/s^2)"
        return accel, gyro

    def calibrate_gyro(self) -> tuple[bool, str]:
        """INS_GYROFFS_* from the window's mean rates (the current offsets are raw-relative)."""
        rows = self._still_window()
        if isinstance(rows, str):
            return False, f"Gyro cal: {rows}"
        mean = _mean(rows[1])
        if max(abs(x) for x in mean) > GYRO_OFFSET_MAX_RADS:
            return False, f"Gyro cal: offset {math.degrees(max(map(abs, mean))):.1f} deg/s too large"
        self.p.update(dict(zip(GYRO_OFFSET_NAMES, mean, strict=True)))
        return True, "Gyro offsets {:.3f} {:.3f} {:.3f} deg/s".format(*(math.degrees(x) for x in mean))

    def calibrate_level(self) -> tuple[bool, str]:
        """AHRS_TRIM_X/Y from the roll and pitch the window's mean specific force reads."""
        rows = self._still_window()
        if isinstance(rows, str):
            return False, f"Level cal: {rows}"
        roll, pitch = level_angles(_mean(rows[0]))
        if max(abs(roll), abs(pitch)) > TRIM_MAX_RAD:
            return False, f"Level cal: roll {math.degrees(roll):.1f}, pitch {math.degrees(pitch):.1f} deg: not level"
        self.p.update({"AHRS_TRIM_X": roll, "AHRS_TRIM_Y": pitch})
        return True, f"Level trim roll {math.degrees(roll):.2f}, pitch {math.degrees(pitch):.2f} deg"


def _rotate(r: tuple[Vector, Vector, Vector], v: Vector) -> Vector:
    x, y, z = v
    return (
        r[0][0] * x + r[0][1] * y + r[0][2] * z,
        r[1][0] * x + r[1][1] * y + r[1][2] * z,
        r[2][0] * x + r[2][1] * y + r[2][2] * z,
    )
