"""Short runs of the benchmark commands: they measure what they say and lose nothing."""

from sitl.bench import bench_sitl


def test_bench_sitl_measures_every_stage_and_loses_no_frame():
    result = bench_sitl(sim_seconds=2.0)
    for key in ("bare_x_realtime", "inproc_x_realtime", "udp_x_realtime", "udp_blocking_x_realtime"):
        assert result[key] > 0
    assert result["physics_hz"] == 100.0 and result["frame_hz"] == 50.0
    assert result["udp_lost_frames"] == 0 and result["udp_timeouts"] == 0
