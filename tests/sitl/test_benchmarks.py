"""Short runs of the benchmark commands: they measure what they say and lose nothing."""

from sitl.benches.runtime import bench_sitl


def test_bench_sitl_measures_every_stage_and_loses_no_frame():
    result = bench_sitl(sim_seconds=2.0)
    for key in ("jsbsim_load_s", "trim_s", "simulation_start_s", "daemon_start_s"):
        assert 0.0 < result[key] < 60.0, key
    # each stage adds work to the one before: bare JSBSim, + sensors and codec, + the UDP bus
    assert result["bare_x_realtime"] > result["inproc_x_realtime"] > result["udp_blocking_x_realtime"] > 1.0
    assert result["physics_hz"] == 100.0 and result["frame_hz"] == 50.0
    assert result["udp_lost_frames"] == 0 and result["udp_timeouts"] == 0
