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

        ],
    },
)
