"""Packaging: the `pbdcell` library from src/, plus one thin package per service.

Each directory under services/ is installed as its own top-level package
(`services/robot-gateway` -> `pbdcell_robot_gateway`), so a service imports only
the library, never another service.
"""
from setuptools import find_packages, setup

SERVICE_DIRS = ["capture", "tracker", "calibrator", "planner", "robot-gateway", "ui"]

package_dir = {"": "src"}
packages = find_packages("src")
for directory in SERVICE_DIRS:
    package = "pbdcell_" + directory.replace("-", "_")
    package_dir[package] = f"services/{directory}"
    packages.append(package)

setup(packages=packages, package_dir=package_dir)
