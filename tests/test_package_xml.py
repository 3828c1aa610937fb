"""Each package.xml declares the rosdep key of every third-party module its code imports (the system-ROS
route installs what package.xml names, and pip only what has no key: see the README's set-ups)."""

import ast
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"ca3p_msgs_py": "ca3p_msgs_py", "ca3p_planner": "ca3p_planner", "ca3p_controller": "ca3p_controller",
            "ca3p_perception": "ca3p_perception", "ca3p_sim": "ca3p_sim", "bringup": "ca3p_bringup"}

#: imported module -> its rosdep key (ros/rosdistro rosdep/python.yaml, or a ROS package name); None: no key,
#: installed by pip (the README's pip-only list)
ROSDEP_KEYS = {
    "numpy": "python3-numpy", "numba": "python3-numba", "scipy": "python3-scipy", "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "llvmlite": "python3-numba",  # numba's code generator, installed with it (the polygon kernels' fma intrinsic)
    "PIL": "python3-pil", "cv2": "python3-opencv", "pybullet": "python3-pybullet-pip",
    "pybullet_utils": "python3-pybullet-pip", "osqp": None, "mcap": None,
    "distributed": None,  # ca3p_msgs_py.cluster (--scheduler of ca3p-bench / ca3p-sweep): rosdistro has no key
    "rclpy": "rclpy", "ament_index_python": "ament_index_python", "std_msgs": "std_msgs",
    "geometry_msgs": "geometry_msgs", "sensor_msgs": "sensor_msgs", "nav_msgs": "nav_msgs",
    "visualization_msgs": "visualization_msgs", "diagnostic_msgs": "diagnostic_msgs",
    "trajectory_msgs": "trajectory_msgs", "builtin_interfaces": "builtin_interfaces",
    "rcl_interfaces": "rcl_interfaces", "rosgraph_msgs": "rosgraph_msgs", "std_srvs": "std_srvs",
    "tf2_msgs": "tf2_msgs", "nav2_msgs": "nav2_msgs",  # built into .venv at set-up (ca3p_msgs_py/interfaces/)
    **{p: folder for folder, p in PACKAGES.items()},
}


def _imported(folder: str) -> set[str]:
    names = set()
    for path in (ROOT / folder / PACKAGES[folder]).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("folder", sorted(PACKAGES))
def test_package_xml_declares_the_rosdep_key_of_every_import(folder):
    declared = {e.text for e in ET.parse(ROOT / folder / "package.xml").getroot() if e.tag in ("depend", "exec_depend")}
    own = PACKAGES[folder]
    third_party = {m for m in _imported(folder) if m in ROSDEP_KEYS and m != own}
    missing = {m: ROSDEP_KEYS[m] for m in third_party if ROSDEP_KEYS[m] and ROSDEP_KEYS[m] not in declared}
    assert not missing, f"{folder}/package.xml lacks exec_depend for {missing}"


def test_the_table_knows_every_non_stdlib_import():
    import sys
    unknown = {(f, m) for f in PACKAGES for m in _imported(f)
               if m not in ROSDEP_KEYS and m not in sys.stdlib_module_names and m != "setuptools"}
    assert not unknown, f"add these imports to ROSDEP_KEYS: {sorted(unknown)}"
