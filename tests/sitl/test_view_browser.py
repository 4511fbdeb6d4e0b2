"""The live view in a real browser: headless Chromium (Debian's chromium and chromium-driver,
driven by Selenium) on the page of a real ``minave view`` process watching a real-time SITL
flight over UDP. Each test saves a screenshot under its tmp_path; without Chromium the module
reports itself skipped with the reason."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import time
import urllib.request

import pytest

from minave.bench_view import headless_chromium
from minave.cli import sitl_command, view_address, view_command, view_ready
from sitl.runners.launch import start_process, stop_process
from sitl.runners.orchestrate import free_tcp_port, free_udp_port
from tests.conftest import wait_for

CHROMIUM, CHROMEDRIVER = shutil.which("chromium"), shutil.which("chromedriver")
pytestmark = [
    pytest.mark.skipif(
        CHROMIUM is None or CHROMEDRIVER is None,
        reason="headless Chromium not installed (apt-get install chromium chromium-driver; .ci/run does)",
    ),
    pytest.mark.realtime,  # a live session against the wall clock (minave check)
    pytest.mark.xdist_group("cpu"),  # Chromium
]


def _state(port: int) -> dict:
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/state.json", timeout=5) as r:
        return json.loads(r.read())


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """A real-time SITL flight of the paper scenario and a view watching it."""
    folder = tmp_path_factory.mktemp("view-flight")
    gcs_port, web_port = free_udp_port(), free_tcp_port()
    sim = subprocess.Popen(
        sitl_command("--speedup", "1", "--duration", "240", "--no-report")
        + ["--gcs", f"udpout:127.0.0.1:{gcs_port}", "--out", str(folder / "flight")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    view = None
    try:
        view, line = start_process(view_command(f"udpin:127.0.0.1:{gcs_port}", web_port), view_ready(web_port))
        wait_for(
            lambda: _state(web_port)["link_ok"] and _state(web_port)["gains"], 60, 0.2, "the vehicle's link and gains"
        )
        yield {"sim": sim, "view": view, "port": web_port, "address": view_address(line)}
    finally:
        stop_process(view)
        stop_process(sim, timeout_s=15)


@pytest.fixture(scope="module")
def browser():
    driver = headless_chromium(1400, 1000, console_log=True)
    try:
        yield driver
    finally:
        driver.quit()


@pytest.fixture(scope="module")
def page(flight, browser):
    browser.get(flight["address"])  # with the run's token: the page may command
    wait_for(lambda: browser.execute_script("return window.minave.state() !== null"), 20, 0.2, "the first snapshot")
    return browser


def _type_into(driver, element_id: str, text: str) -> None:
    from selenium.webdriver.common.keys import Keys

    field = driver.find_element("id", element_id)
    field.click()  # focused, the page leaves the field to the user
    field.send_keys(Keys.CONTROL, "a")
    field.send_keys(text)


def _text(driver, element_id: str) -> str:
    return driver.find_element("id", element_id).text


def test_the_page_loads_with_no_console_errors_and_draws_every_panel(page, tmp_path):
    wait_for(lambda: page.execute_script("return window.minave.layers().path.length > 100"), 20, 0.2, "the path layer")
    errors = [e for e in page.get_log("browser") if e["level"] == "SEVERE"]
    page.save_screenshot(str(tmp_path / "page.png"))
    assert errors == []
    assert page.find_element("css selector", "#three canvas")  # WebGL came up
    assert len(page.find_elements("css selector", "#plots .uplot")) == 6


def test_every_plot_labels_its_y_axis_with_quantity_and_unit(page):
    plots = page.execute_script("return window.minave.plots()")
    assert len(plots) == 6
    units = {"along-path error": "m", "cross-path error": "m", "course error": "deg", "bank demand": "deg"}
    units |= {"airspeed": "m/s", "altitude": "m"}
    assert [p["title"] for p in plots] == list(units)
    for plot in plots:
        symbol, _, unit = plot["ylabel"].partition(" [")
        assert symbol and unit == units[plot["title"]] + "]", plot
        assert plot["xlabel"] == "vehicle time [s]"


def test_the_map_s_inset_follows_the_aircraft_at_50_m_across(page, tmp_path):
    inset = page.execute_script("return window.minave.inset()")
    assert inset["metres_across"] == 50
    assert inset["scale_px_per_m"] * 50 == pytest.approx(inset["width_px"])
    assert page.find_element("id", "map-inset").is_displayed()
    page.find_element("id", "map-inset").screenshot(str(tmp_path / "inset.png"))


def test_instruments_show_the_mavlink_state_within_one_update(flight, page, tmp_path):
    # the view's MAVLink state sampled every ~20 ms before and after the DOM is read: what the
    # page shows lies within those values, widened by what the value moves in two updates (0.2 s
    # at 10 Hz: the snapshot the page holds may be a period old when the window begins, and is
    # drawn at the next animation frame) and the page's rounding; widened by one update, one
    # read in the four full suites of the tenth session was older (airspeed 16.9 m/s shown, the
    # window 17.11 m/s and up)
    for _ in range(5):
        window = []
        for _ in range(10):
            window.append(_state(flight["port"]))
            time.sleep(0.02)
        shown = {k: float(_text(page, k + "-value")) for k in ("airspeed", "alt", "heading", "roll")}
        window.append(_state(flight["port"]))
        for key, field, rounding in (
            ("airspeed", "airspeed_mps", 0.05),
            ("alt", "alt_m", 0.05),
            ("heading", "heading_deg", 0.5),
            ("roll", "roll_deg", 0.05),
        ):
            values = [w[field] for w in window]
            one_update = max(abs(b - a) for a, b in zip(values, values[5:], strict=False))  # over ~0.1 s
            lag = 2.0 * one_update
            lo, hi = min(values) - lag - rounding, max(values) + lag + rounding
            assert lo <= shown[key] <= hi, (key, shown[key], values)
        time.sleep(0.3)
    t0 = float(page.execute_script("return window.minave.state().time_boot_ms"))
    time.sleep(1.0)
    assert float(page.execute_script("return window.minave.state().time_boot_ms")) > t0  # it moves
    page.save_screenshot(str(tmp_path / "instruments.png"))


def test_a_gain_changed_on_the_page_reaches_the_daemon_and_a_refused_one_shows_why(flight, page, tmp_path):
    _type_into(page, "gain-LYA_K_S", "1.25")
    page.find_element("id", "gain-LYA_K_S-set").click()
    wait_for(lambda: "accepted" in _text(page, "gain-LYA_K_S-status"), 10, 0.2, "the PARAM_VALUE echo")
    assert _state(flight["port"])["gains"]["LYA_K_S"] == pytest.approx(1.25)
    _type_into(page, "gain-LYA_K_S", "500")  # LYA_K_S's range is 0.01..20
    page.find_element("id", "gain-LYA_K_S-set").click()
    status = wait_for(
        lambda: (t := _text(page, "gain-LYA_K_S-status")).startswith("refused") and t, 10, 0.2, "the refusal"
    )
    row = page.find_element("id", "gain-row-LYA_K_S")
    page.execute_script("arguments[0].scrollIntoView({block: 'center'})", row)
    row.screenshot(str(tmp_path / "gains.png"))
    # the daemon's reason names the range, once, and the row's name is not said again
    assert "20" in status and status.count("outside") == 1 and "LYA_K_S" not in status and "Refused" not in status
    assert _state(flight["port"])["gains"]["LYA_K_S"] == pytest.approx(1.25)


def test_each_gain_shows_its_unit_range_and_description(page):
    assert _text(page, "gain-LYA_K_S-unit") == "1/s"
    spec = _text(page, "gain-LYA_K_S-spec")
    assert "range 0.01 … 20 1/s" in spec and "particle along-track gain" in spec
    field = page.find_element("id", "gain-LYA_K_S")
    assert (field.get_attribute("min"), field.get_attribute("max")) == ("0.01", "20")
    assert _text(page, "gain-NAV_BANK_MAX-unit")  # every row, the bank limit too


def test_a_mode_button_changes_the_mode(flight, page, tmp_path):
    page.find_element("id", "mode-LOITER").click()
    wait_for(lambda: _text(page, "mode") == "LOITER", 10, 0.2, "LOITER on the page")
    assert _state(flight["port"])["mode"] == "LOITER"
    page.find_element("id", "mode-AUTO").click()
    wait_for(lambda: _text(page, "mode") == "AUTO", 10, 0.2, "AUTO again")
    page.save_screenshot(str(tmp_path / "modes.png"))


def test_a_tab_opened_later_starts_with_the_last_minute_on_its_plots(flight, page, tmp_path):
    wait_for(lambda: _state(flight["port"])["time_boot_ms"] > 40_000, 60, 0.5, "40 s of flight")
    page.get(flight["address"])  # a new page: only what the view sent it
    wait_for(lambda: page.execute_script("return window.minave.state() !== null"), 20, 0.1, "the first snapshot")
    plots = page.execute_script("return window.minave.plots()")
    page.save_screenshot(str(tmp_path / "history.png"))
    assert all(p["span_s"] >= 25.0 and p["points"] >= 200 for p in plots), plots  # not one snapshot's worth


def test_the_mission_path_stays_on_the_map_after_an_rtl(flight, page, tmp_path):
    auto_path = page.execute_script("return window.minave.layers().auto_path")
    assert len(auto_path) > 100
    page.find_element("id", "mode-RTL").click()
    wait_for(lambda: _text(page, "mode") == "RTL", 10, 0.2, "RTL on the page")
    # the view reads the followed path every 5 s: wait for the RTL's, which is another
    wait_for(
        lambda: page.execute_script(
            "const l = window.minave.layers(); return l.path.length && l.path[0][0] !== l.auto_path[0][0]"
        ),
        20,
        0.2,
        "the RTL's path on the map",
    )
    time.sleep(0.5)
    page.find_element("id", "map").screenshot(str(tmp_path / "rtl-map.png"))
    assert page.execute_script("return window.minave.layers().auto_path") == auto_path
    page.find_element("id", "mode-AUTO").click()
    wait_for(lambda: _text(page, "mode") == "AUTO", 10, 0.2, "AUTO again")


def test_a_click_on_the_map_flies_there_in_guided(flight, page, tmp_path):
    from selenium.webdriver.common.action_chains import ActionChains

    canvas = page.find_element("id", "map")
    before = _state(flight["port"])
    ActionChains(page).move_to_element_with_offset(canvas, 60, -40).click().perform()
    wait_for(lambda: _text(page, "mode") == "GUIDED", 10, 0.2, "GUIDED after the click")
    target = page.execute_script("return window.minave.layers().guided")
    if target is None:
        target = wait_for(lambda: page.execute_script("return window.minave.layers().guided"), 5, 0.2, "the target")
    # the aircraft turns toward the point: its bearing to the target and its course converge
    time.sleep(15)
    after = _state(flight["port"])
    page.save_screenshot(str(tmp_path / "guided.png"))
    bearing = math.degrees(math.atan2(target[1] - after["east_m"], target[0] - after["north_m"])) % 360
    distance = math.hypot(target[0] - after["north_m"], target[1] - after["east_m"])
    off = abs((after["heading_deg"] - bearing + 180) % 360 - 180)
    assert before["mode"] != "GUIDED" and after["mode"] == "GUIDED"
    assert off < 60 or distance < 250  # heading for it, or already loitering round it


def test_the_page_stays_readable_on_a_phone(page, tmp_path):
    page.set_window_size(390, 844)
    try:
        time.sleep(1.0)
        overflow = page.execute_script("return document.documentElement.scrollWidth - window.innerWidth")
        page.save_screenshot(str(tmp_path / "phone.png"))
        assert overflow <= 0  # one column, nothing wider than the screen
        width = page.execute_script("return document.getElementById('map').getBoundingClientRect().width")
        assert width > 300
    finally:
        page.set_window_size(1400, 1000)


def test_link_loss_shows_the_banner(flight, page, tmp_path):
    flight["sim"].terminate()
    flight["sim"].wait(timeout=15)
    wait_for(lambda: page.find_element("id", "banner-link").is_displayed(), 15, 0.2, "the link-lost banner")
    page.save_screenshot(str(tmp_path / "link-lost.png"))
    assert _text(page, "link") == "LINK LOST"
