"""Shared fixtures: the built-in lab world as shapely polygons, for method tests."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import shapely

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def lab():
    """(obstacles, bounds, start, goal, trials) of robot/worlds/lab.json."""
    w = json.loads((ROOT / "robot" / "worlds" / "lab.json").read_text())
    obstacles = [shapely.Polygon(p) for p in w["obstacles"]]
    trials = [(tuple(t["start"]), tuple(t["goal"])) for t in w["trials"]]
    return obstacles, tuple(w["bounds"]), tuple(w["start"]), tuple(w["goal"]), trials
