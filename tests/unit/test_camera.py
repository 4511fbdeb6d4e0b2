"""The camera trigger in process: a servo or relay shutter pulse per photo, distance and
interval triggering from the mission, CAMERA_FEEDBACK with the estimate's position and the
image index, CAM_MIN_INTERVAL."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission import Cmd
from tests.unit.test_link_protocol import Gcs
from tests.unit.test_mission_commands import at, do, flying, load, reached

M = mavlink


def test_a_distance_trigger_shoots_every_p1_metres_on_the_servo_output():
    h = flying()
    v = h.vehicle
    n0 = h.world.north_m
    load(h, [do(1, Cmd.DO_SET_CAM_TRIGG_DIST, 40.0, 0.0, 1.0), at(h, 2, n0 + 1500, 0), at(h, 3, n0 + 1500, 1500)])
    shutter = []
    for _ in range(400):
        h.run(0.1)
        shutter.append(h.null.servos.pulses_us[4])
        if h.world.north_m > n0 + 1000:
            break
    events = list(v.camera.events)
    assert len(events) >= 15 and [e.image_index for e in events] == list(range(1, len(events) + 1))
    home = v.nav.home
    spacing = []
    for a, b in zip(events, events[1:], strict=False):
        na, ea, _ = home.to_ned(a.lat_deg, a.lon_deg, home.alt0_m)
        nb, eb, _ = home.to_ned(b.lat_deg, b.lon_deg, home.alt0_m)
        spacing.append(math.dist((na, ea), (nb, eb)))
    assert all(38.0 <= s <= 43.0 for s in spacing), spacing
    on, off = v.params["CAM_SERVO_ON"], v.params["CAM_SERVO_OFF"]
    assert on in shutter and off in shutter
    assert 1 in reached(h)


def test_cam_trigg_dist_zero_stops_and_min_interval_drops_photos():
    h = flying()
    v = h.vehicle
    v.params.set("CAM_MIN_INTERVAL", 5.0)
    load(h, [do(1, Cmd.DO_SET_CAM_TRIGG_DIST, 20.0), at(h, 2, h.world.north_m + 3000, 0)])
    h.run(20.0)
    taken = v.camera.image_count
    assert 3 <= taken <= 5 and v.camera.missed > 0  # 340 m flown, one photo each 5 s at most
    v.camera.stop_capture()
    h.run(10.0)
    assert v.camera.image_count == taken


def test_a_relay_shutter_is_held_for_cam_duration():
    h = flying()
    v = h.vehicle
    v.params.set("CAM_TRIGG_TYPE", 1.0)
    v.params.set("CAM_DURATION", 0.5)
    load(h, [do(1, Cmd.DO_DIGICAM_CONTROL, x=1), at(h, 2, h.world.north_m + 3000, 0)])
    h.run(0.2)
    assert h.null.relays.states[0] and v.camera.image_count == 1
    h.run(0.5)
    assert not h.null.relays.states[0]


def test_image_start_capture_takes_its_count_at_its_interval():
    h = flying()
    v = h.vehicle
    load(h, [do(1, Cmd.IMAGE_START_CAPTURE, 0.0, 2.0, 4.0), at(h, 2, h.world.north_m + 3000, 0)])
    h.run(20.0)
    assert v.camera.image_count == 4
    times = [e.t_us for e in v.camera.events]
    assert all(abs((b - a) * 1e-6 - 2.0) < 0.05 for a, b in zip(times, times[1:], strict=False))


def test_a_camera_item_without_its_output_is_skipped():
    h = flying()
    h.vehicle.params.set("CAM_SERVO_CH", 12.0)  # the null board drives 8
    load(h, [do(1, Cmd.DO_SET_CAM_TRIGG_DIST, 40.0), at(h, 2, h.world.north_m + 3000, 0)])
    h.run(0.5)
    assert any(t.startswith("Skipping invalid cmd #1") for t in h.events)


def test_each_photo_is_sent_as_camera_feedback_with_its_index_and_count(tmp_path):
    g = Gcs(tmp_path)
    try:
        assert g.command(M.MAV_CMD_DO_DIGICAM_CONTROL, 0, 0, 0, 0, 1).result == M.MAV_RESULT_ACCEPTED
        fb = g.expect("CAMERA_FEEDBACK", 1.0)
        nav = g.v.nav
        assert fb.img_idx == 1 and fb.completed_captures == 1 and fb.flags == M.CAMERA_FEEDBACK_PHOTO
        assert fb.lat == pytest.approx(nav.lat_deg * 1e7, abs=2000) and fb.alt_rel == pytest.approx(
            nav.alt_rel_m, abs=2
        )
    finally:
        g.close()
