"""What pyproject.toml cannot say: config/ is installed as the package ``minave_data``, and a
built wheel carries the git commit it was built from (``autopilot/GIT_COMMIT``, read by
``autopilot.version``; a source checkout reads .git instead)."""

import subprocess
from pathlib import Path

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py


class BuildWithCommit(build_py):
    def run(self) -> None:
        super().run()
        try:
            commit = subprocess.run(
                ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True, cwd=Path(__file__).parent
            ).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return  # not built from a checkout: the version reports no commit
        target = Path(self.build_lib) / "autopilot" / "GIT_COMMIT"
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(commit + "\n")


setup(
    packages=[*find_packages(include=["autopilot*", "hal*", "sitl*", "minave", "minave.*"]), "minave_data"],
    package_dir={"minave_data": "config"},
    cmdclass={"build_py": BuildWithCommit},
)
