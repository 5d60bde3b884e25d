"""ament_python packaging of drillstring_sim (works with pip and with colcon)."""

from __future__ import annotations

import os
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "drillstring_sim"
HERE = Path(__file__).resolve().parent

# ROS 2 Jazzy from PyPI wheels. In a sourced ROS 2 install (ROS_DISTRO set, e.g. under colcon)
# rclpy and the message packages come from that install instead and are declared in package.xml.
ROS_WHEELS = (
    []
    if os.environ.get("ROS_DISTRO")
    else [
        "ros-jazzy-rclpy[fastrtps]",
        "ros-jazzy-common-interfaces",
    ]
)

setup(
    name=PACKAGE,
    version="0.1.0",
    description="Real-time simulator of a deep-water riserless drill-string (ROS 2 Jazzy)",
    long_description=(HERE / "README.md").read_text(encoding="utf-8"),
    long_description_content_type="text/markdown",
    license="Apache-2.0",
    maintainer="drillstring_sim maintainers",
    maintainer_email="drillstring-sim@example.org",
    python_requires=">=3.11",
    packages=find_packages(exclude=["tests", "tests.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        (f"share/{PACKAGE}/config/cases", sorted(glob("config/cases/*.yaml"))),
        (f"share/{PACKAGE}/config/sweeps", sorted(glob("config/sweeps/*.yaml"))),
        (f"share/{PACKAGE}/config/scenarios", sorted(glob("config/scenarios/*.yaml"))),
        (f"share/{PACKAGE}/config/foxglove", sorted(glob("config/foxglove/*.json"))),
        (f"share/{PACKAGE}/config/rviz", sorted(glob("config/rviz/*.rviz"))),
        # `ros2 launch drillstring_sim sim.launch.py` finds launch files in share/PKG/launch.
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),
        # `ros2 run drillstring_sim sim_node` for pip installs (drillstring_sim/_launcher/sim_node);
        # under colcon, setup.cfg's install_scripts puts the console script at the same place.
        (
            f"lib/{PACKAGE}",
            [
                f"{PACKAGE}/_launcher/sim_node",
                f"{PACKAGE}/_launcher/softtorque_node",
                f"{PACKAGE}/_launcher/ahc_node",
                f"{PACKAGE}/_launcher/autodriller_node",
                f"{PACKAGE}/_launcher/example_controller",
            ],
        ),
    ],
    install_requires=[
        "numpy>=1.26",
        "scipy>=1.11",
        "numba>=0.59",
        "pyyaml>=6.0",
        "mcap>=1.1",
        "matplotlib>=3.8",
        "tqdm>=4.66",
        # the model's set-up on one BLAS thread (model/blas.py): faster starts, the same bits
        # on every machine
        "threadpoolctl>=3.1",
        *ROS_WHEELS,
    ],
    extras_require={
        "dev": [
            "pytest>=8",
            "pytest-timeout>=2.2",
            # the default suite on two workers (make test): most of its time is nodes started
            # and waited for, which a second worker overlaps (half the wall time on 2 cores)
            "pytest-xdist>=3.5",
            "ruff>=0.6",
            "colcon-common-extensions",
            "setuptools<80",
            "mcap-ros2-support>=0.5",
            "rosbags>=0.10",
        ],
        # `drillstring-sim sweep`: cases as Dask tasks (LocalCluster or a running scheduler),
        # the results table as Parquet, the Dask dashboard.
        "sweep": [
            "dask[distributed]>=2024.8",
            "pyarrow>=15",
            "bokeh>=3.1",  # the Dask dashboard
        ],
        # `drillstring-sim dashboard` (Bokeh: server, widgets, streaming plots; BokehJS served
        # from the package, no internet), `drillstring-sim foxglove` (foxglove-sdk: the Foxglove
        # WebSocket server), and a headless browser for `bench --node --dashboard` and the
        # browser tests (Playwright, driving the system's Chromium: no browser download).
        "view": [
            "bokeh>=3.1",
            "foxglove-sdk>=0.30",
            "playwright>=1.45",
        ],
        # drillstring_sim.envs: the plant as Gymnasium environments (Farama's standard RL API)
        "gym": ["gymnasium>=1.0"],
    },
    zip_safe=False,
    entry_points={
        "console_scripts": [
            f"drillstring-sim = {PACKAGE}.cli:main",
            f"sim_node = {PACKAGE}.node.launch:main",
            f"softtorque_node = {PACKAGE}.node.launch:softtorque_main",
            f"ahc_node = {PACKAGE}.node.launch:ahc_main",
            f"autodriller_node = {PACKAGE}.node.launch:autodriller_main",
            f"example_controller = {PACKAGE}.node.example_controller:main",
        ],
    },
)
