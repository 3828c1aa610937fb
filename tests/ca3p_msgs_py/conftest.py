"""Fixtures of the ca3p_msgs_py tests."""

from __future__ import annotations

import pytest
from ca3p_msgs_py.scene_io import load_scene


@pytest.fixture(params=["paper_scene0", "paper_scene1", "ur5_tabletop"])
def scene(request):
    """Shipped scenes with boxes and polygons, movable and fixed obstacles."""
    return load_scene(request.param)
