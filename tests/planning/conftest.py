"""Shared fixtures of the planning tests: group weights for the small hand-made world."""

from __future__ import annotations

import pytest


@pytest.fixture
def weights() -> dict[str, float]:
    """Group weights for the small test world, in its group order.

    Group order: tree, building, water, sand, rock, grass, road. A fresh dict each
    test, so a test that changes one cannot change another's.
    """
    return {
        "tree": 0.2,
        "building": -1.0,
        "water": -0.6,
        "sand": 0.0,
        "rock": 0.2,
        "grass": 0.6,
        "road": 1.0,
    }
