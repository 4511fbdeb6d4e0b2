"""The one thing pyproject.toml cannot say: config/ is installed as the package ``minave_data``."""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages(include=["autopilot*", "hal*", "sitl*", "minave", "minave.*"]), "minave_data"],
    package_dir={"minave_data": "config"},
)
