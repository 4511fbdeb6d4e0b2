"""TECS asked to slow (a curve ahead): the excess energy goes into drag, not into height."""

import math

from autopilot.control import loops
from autopilot.params import ParamRegistry

GAINS = loops.ControlGains.from_params(ParamRegistry(list(loops.PARAMS)))


def test_a_demand_to_slow_cuts_the_throttle_and_does_not_pitch_up():
    m = loops.ControlMemory()
    # level at its height, 17 m/s, asked for 11 m/s (the curvature preview's ARSPD_MIN)
    throttle, pitch_dem = loops.tecs(GAINS, m, 100.0, 11.0, 100.0, 0.0, 17.0, 0.0, 0.0, 0.02)
    assert throttle == GAINS.thr_min
    assert pitch_dem <= math.radians(0.5)  # no nose-up trade of speed for height


def test_a_small_gust_above_the_demand_keeps_the_balanced_weighting():
    # within SLOWING_BLEND_MPS the speed and height weigh alike: pitch up trades the gust's speed
    _, pitch_dem = loops.tecs(GAINS, loops.ControlMemory(), 100.0, 17.0, 100.0, 0.0, 17.8, 0.0, 0.0, 0.02)
    assert pitch_dem > 0.0
