"""ament_python package ca3p_msgs_py; also installs with pip."""

from glob import glob

from setuptools import find_packages, setup

package_name = "ca3p_msgs_py"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={package_name: ["data/*", "data/**/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*")),
    ],
    install_requires=["setuptools"],
    # colcon test runs pytest (not unittest, whose test*.py pattern imports ca3p_msgs_py/testing.py as a test)
    extras_require={"test": ["pytest"]},
    zip_safe=False,
    maintainer="CA3P suite developers",
    maintainer_email="ca3p@example.com",
    description=("The CA3P suite's shared contract: scene model and files, plan types, tabletop rig, names, "
                 "QoS, process helper and codecs to standard ROS 2 messages."),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "ca3p-scene = ca3p_msgs_py.scene_cli:main"
        ],
    },
)
