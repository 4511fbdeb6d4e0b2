"""The ARM check: the wheel installed on Debian armhf from wheels only, the daemon flying the
paper scenario under qemu-arm-static against SITL on the host."""

from __future__ import annotations

import shutil

import pytest

from sitl.benches import armhf as bench_armhf
from sitl.benches.armhf import REQUIRED_TOOLS, ArmCheckError

pytestmark = [pytest.mark.realtime, pytest.mark.xdist_group("cpu")]  # the CPU-bound emulation (minave check)

MISSING = [pkg for tool, pkg in REQUIRED_TOOLS.items() if shutil.which(tool) is None]


def test_the_arm_check_names_the_debian_packages_it_lacks(monkeypatch):
    monkeypatch.setattr(bench_armhf.shutil, "which", lambda tool: None if tool == "qemu-arm-static" else "/bin/x")
    with pytest.raises(ArmCheckError, match="apt-get install qemu-user-static"):
        bench_armhf.bench_armhf()


@pytest.mark.skipif(bool(MISSING), reason=f"needs the Debian packages {', '.join(MISSING)} (.ci/run installs them)")
def test_the_daemon_installed_from_armv7l_wheels_flies_60_s_under_arm_emulation():
    result = bench_armhf.bench_armhf(seconds=60.0)
    assert result["installed"] and result["completed"]
    assert result["xtrack_rms_m"] is not None and result["xtrack_rms_m"] <= 1.5
    assert any("armv7l" in w or "none-any" in w for w in result["arm_wheels"])
    assert result["cycle_us_median"] > result["host_cycle_us_median"]  # it really ran emulated
