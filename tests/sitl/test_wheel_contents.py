"""What a built wheel puts into site-packages: the four folders the card names (autopilot, hal,
sitl; config as minave_data) and the package minave, which holds everything else (the live
view among it), so installing minave adds no other top-level import name."""

import subprocess
import sys
import zipfile

from tests.conftest import ROOT

TOP_LEVEL_PACKAGES = {"autopilot", "hal", "sitl", "minave", "minave_data"}


def test_the_wheel_adds_only_the_card_s_packages_and_minave_to_site_packages(tmp_path):
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp_path), str(ROOT)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = tmp_path.glob("minave-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    top = {name.split("/")[0] for name in names if not name.split("/")[0].endswith(".dist-info")}
    assert top == TOP_LEVEL_PACKAGES
    assert "minave/view/server.py" in names and "minave/view/static/index.html" in names
