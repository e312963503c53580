"""Shared fixtures: the built-in lab world as shapely polygons, for method tests."""

from __future__ import annotations

import gc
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


@pytest.fixture
def frozen_gc():
    """For tests whose emulated controllers run on the wall clock: by then the test process
    holds millions of objects (hypothesis, PyBullet), and a full garbage collection can stall
    every thread for longer than a 0.2 s watchdog, which no real controller would see. The
    objects made so far are kept out of the collector for the test's duration."""
    gc.collect()
    gc.freeze()
    yield
    gc.unfreeze()
