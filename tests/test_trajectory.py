"""Trapezoidal profile against its closed form; the tracker's reference and feedback."""

import math

import numpy as np
import pytest

from robot.trajectory import Tracker, Trapezoid


def test_trapezoid_reaches_v_max():
    prof = Trapezoid(2.0, v_max=0.5, a_max=0.5)
    assert prof.peak_speed == 0.5
    # 1 s up (0.25 m), 3 s cruise (1.5 m), 1 s down (0.25 m).
    assert prof.duration == pytest.approx(5.0)
    assert prof.sample(0.5) == pytest.approx((0.0625, 0.25, 0.5))
    assert prof.sample(2.5) == pytest.approx((1.0, 0.5, 0.0))
    assert prof.sample(4.5) == pytest.approx((2.0 - 0.0625, 0.25, -0.5))
    assert prof.sample(5.0) == pytest.approx((2.0, 0.0, 0.0))
    assert prof.sample(-1.0) == (0.0, 0.0, 0.0)


def test_short_move_is_triangular():
    prof = Trapezoid(0.2, v_max=0.5, a_max=0.5)
    assert prof.peak_speed == pytest.approx(math.sqrt(0.1))
    assert prof.duration == pytest.approx(2 * math.sqrt(0.1) / 0.5)
    s, v, a = prof.sample(prof.duration / 2)
    assert (s, v) == pytest.approx((0.1, math.sqrt(0.1)))
    assert prof.sample(prof.duration)[0] == pytest.approx(0.2)


@pytest.mark.parametrize("distance", [0.05, 0.25, 0.5, 1.0, 3.7])
def test_profile_is_continuous_and_bounded(distance):
    prof = Trapezoid(distance)
    t = np.linspace(0, prof.duration, 2001)
    s, v, a = np.array([prof.sample(x) for x in t]).T
    assert np.all(np.diff(s) >= -1e-12)
    assert np.max(v) <= 0.5 + 1e-12 and np.max(np.abs(a)) <= 0.5 + 1e-12
    # Position is the integral of speed.
    assert np.trapezoid(v, t) == pytest.approx(distance, rel=1e-4)


def test_zero_distance():
    prof = Trapezoid(0.0)
    assert prof.duration == 0.0 and prof.sample(1.0) == (0.0, 0.0, 0.0)


def test_tracker_feed_forward_and_feedback():
    tr = Tracker((0.0, 0.0), (0.0, 2.0), yaw=0.0, kp=2.0, k_yaw=3.0)
    pos, vel = tr.reference(2.5)
    assert pos == pytest.approx([0.0, 1.0]) and vel == pytest.approx([0.0, 0.5])
    # On the reference: pure feed-forward.
    assert tr.world_twist(2.5, (0.0, 1.0, 0.0)) == pytest.approx([0.0, 0.5, 0.0])
    # 0.1 m to the right and 0.1 rad off: pulled back, heading corrected.
    assert tr.world_twist(2.5, (0.1, 1.0, 0.1)) == pytest.approx([-0.2, 0.5, -0.3])
    # Body frame of a robot facing +y: forward is map +y.
    assert tr.body_twist(2.5, (0.0, 1.0, math.pi / 2)) == pytest.approx(
        [0.5, 0.0, 3.0 * -math.pi / 2], abs=1e-12
    )
