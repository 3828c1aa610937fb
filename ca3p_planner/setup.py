"""ament_python package ca3p_planner; also installs with pip."""

from glob import glob

from setuptools import find_packages, setup

package_name = "ca3p_planner"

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
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="CA3P suite developers",
    maintainer_email="ca3p@example.com",
    description="CA3P contact-aware planar push planner (CA3P-s, RRTc), plan validator, benchmark, /plan node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "ca3p-validate = ca3p_planner.validator:main",
            "ca3p-planner-node = ca3p_planner.node:main",
            "ca3p-plan = ca3p_planner.cli_plan:main",
            "ca3p-bench = ca3p_planner.bench:main",
            "ca3p-bench-compare = ca3p_planner.bench_compare:main",
        ],
    },
)
