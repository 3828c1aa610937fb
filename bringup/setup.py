"""ament_python package ca3p_bringup; also installs with pip."""

from glob import glob

from setuptools import find_packages, setup

package_name = "ca3p_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={package_name: ["data/*", "data/**/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        # the ros2-run names (ros2 run <pkg> <name>) only where ros2 run looks; the console scripts (ca3p-*) also go
        # there under colcon (setup.cfg install_scripts) and to the PATH of a virtual environment under pip
        ("lib/" + package_name, glob("scripts/*")),
        ("share/" + package_name + "/config", glob("config/*")),
    ],
    install_requires=["setuptools", "mcap", "pyyaml", "numpy", "opencv-python-headless", "pillow"],
    zip_safe=False,
    maintainer="CA3P suite developers",
    maintainer_email="ca3p@example.com",
    description="Starts the CA3P node set, records runs to MCAP and replays them.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "ca3p-record = ca3p_bringup.record_node:main",
            "ca3p-replay = ca3p_bringup.replay:main",
            "ca3p-bringup = ca3p_bringup.bringup:main",
            "ca3p-perception-bench = ca3p_bringup.perception_bench:main",
            "ca3p-sweep = ca3p_bringup.sweep:main",
            "ca3p-plan-latency = ca3p_bringup.plan_latency:main",
            "ca3p-replay-bench = ca3p_bringup.replay_bench:main",
            "ca3p-cpu-table = ca3p_bringup.cpu_table:main",
            "ca3p-calibrate = ca3p_bringup.calibrate:main",
            "ca3p-graph = ca3p_bringup.ros_graph:main",
        ],
    },
)
