"""Fixtures of the ca3p_sim tests."""

from __future__ import annotations

import pytest


@pytest.fixture
def worlds():
    """Make SimWorlds that are closed after the test."""
    from ca3p_sim.world import SimWorld

    made = []

    def make(scene, **kw):
        kw.setdefault("renderer", "tiny")
        w = SimWorld(scene, **kw)
        made.append(w)
        return w

    yield make
    for w in made:
        w.close()
