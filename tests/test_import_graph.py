"""The package import graph: read from every module's imports (ast), held to the layering of docs/DESIGN.

``ca3p_msgs_py`` is the base and imports none of the others; planner, controller, perception and sim stand on
it and import no sibling (planner and controller share the model in ``ca3p_msgs_py.mechanics``; perception
never needs the simulator); ``ca3p_bringup`` is the one package that may import them all. A package's
package.xml declares every suite package it imports.
"""

from __future__ import annotations

import ast
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: package name -> its folder (the ament package folder holding package.xml and the Python package)
PACKAGES = {"ca3p_msgs_py": "ca3p_msgs_py", "ca3p_planner": "ca3p_planner", "ca3p_controller": "ca3p_controller",
            "ca3p_perception": "ca3p_perception", "ca3p_sim": "ca3p_sim", "ca3p_bringup": "bringup"}
BASE = {"ca3p_msgs_py"}
#: the suite packages each package may import (besides itself)
ALLOWED = {"ca3p_msgs_py": set(), "ca3p_planner": BASE, "ca3p_controller": BASE, "ca3p_perception": BASE,
           "ca3p_sim": BASE, "ca3p_bringup": set(PACKAGES) - {"ca3p_bringup"}}


def imported_modules(path: Path) -> set[str]:
    """Absolute module names ``path`` imports anywhere (top level or inside functions); relative imports are
    within its own package and left out."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def package_imports(package: str) -> dict[str, set[str]]:
    """The other suite packages ``package`` imports: {package: {importing module, ...}}."""
    out: dict[str, set[str]] = {}
    src = ROOT / PACKAGES[package] / package
    for path in sorted(src.rglob("*.py")):
        for mod in imported_modules(path):
            top = mod.split(".")[0]
            if top in PACKAGES and top != package:
                out.setdefault(top, set()).add(str(path.relative_to(ROOT)))
    return out


def import_graph() -> dict[str, dict[str, set[str]]]:
    """{package: {imported package: {importing module, ...}}} for every suite package."""
    return {p: package_imports(p) for p in PACKAGES}


def declared_dependencies(package: str) -> set[str]:
    """The suite packages ``package``'s package.xml declares (any ``*depend`` tag)."""
    root = ET.parse(ROOT / PACKAGES[package] / "package.xml").getroot()
    return {e.text.strip() for e in root if e.tag.endswith("depend") and e.text and e.text.strip() in PACKAGES}


def test_imports_are_read_from_source():
    """The reader sees imports at module level and inside functions, and skips relative ones."""
    graph = import_graph()
    assert "ca3p_msgs_py" in graph["ca3p_planner"] and "ca3p_msgs_py" in graph["ca3p_controller"]
    bench = "bringup/ca3p_bringup/perception_bench.py"
    assert bench in graph["ca3p_bringup"]["ca3p_sim"]  # imported inside main()
    assert bench in graph["ca3p_bringup"]["ca3p_perception"]


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_no_cross_import(package):
    bad = {dep: sorted(mods) for dep, mods in package_imports(package).items() if dep not in ALLOWED[package]}
    assert not bad, f"{package} must not import {sorted(bad)} (only {sorted(ALLOWED[package]) or 'none'}): {bad}"


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_imported_packages_are_declared(package):
    missing = set(package_imports(package)) - declared_dependencies(package)
    assert not missing, f"{PACKAGES[package]}/package.xml does not declare {sorted(missing)}, which it imports"


def test_planner_and_controller_share_only_the_base():
    graph = import_graph()
    assert "ca3p_controller" not in graph["ca3p_planner"] and "ca3p_planner" not in graph["ca3p_controller"]
    assert "ca3p_sim" not in graph["ca3p_perception"] and "ca3p_perception" not in graph["ca3p_sim"]
    assert not graph["ca3p_msgs_py"]
    importers = {p for p, deps in graph.items() for d in deps if d not in BASE}
    assert importers <= {"ca3p_bringup"}, importers
