"""What a built wheel puts into site-packages: the four folders the card names (autopilot, hal,
sitl; config as minave_data) and the package minave, which holds everything else (the live
view among it), so installing minave adds no other top-level import name."""

import shutil
import subprocess
import sys
import zipfile

from tests.conftest import ROOT

TOP_LEVEL_PACKAGES = {"autopilot", "hal", "sitl", "minave", "minave_data"}


# what a build leaves in a checkout (setuptools' build/lib keeps a package that has since moved)
NOT_SOURCE = shutil.ignore_patterns(".git", "build", "*.egg-info", "__pycache__", ".*_cache", ".venv*", "runs")


def test_the_wheel_adds_only_the_card_s_packages_and_minave_to_site_packages(tmp_path):
    source = tmp_path / "source"
    shutil.copytree(ROOT, source, ignore=NOT_SOURCE)
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp_path), str(source)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = tmp_path.glob("minave-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    top = {name.split("/")[0] for name in names if not name.split("/")[0].endswith(".dist-info")}
    assert top == TOP_LEVEL_PACKAGES
    assert "minave/view/server.py" in names and "minave/view/static/index.html" in names
    assert "minave_data/scenarios/survey.plan" in names  # a scenario's plan ships beside it
