"""The robot's laser scanners, as the description gives them, cast as PyBullet ray batches."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from robot.bullet import p
from robot.sim import Simulator
from vrmap.scan import Scan

MAX_RAYS = 16383
"""rayTestBatch returns nothing for 16384 rays or more: larger scans go in batches."""


class SimLidar:
    """Every scanner of the robot in `sim` (`sim.description.scanners`, in that order: a
    beam's `sensor` index is its scanner's position there).

    Each scanner casts its beams from its frame on the body as it stands (tilt included).
    A hit gets Gaussian noise of its scanner's stddev (or `sigma` m for all, if given);
    a beam drops out with probability `dropout` (default the description's scan_dropout;
    range NaN, hits True: invalid). A hit closer than the scanner's min range is invalid
    too. The merged scan's max_range is the shortest scanner's: farther hits count as no
    return (free up to max_range, unknown beyond), so no beam claims more than every
    scanner could see. Noise comes from `sim.rng`, so a seeded simulator scans reproducibly.

    The beams are cast from the scanners as simulated (`sim.body`: a mismatch may have
    turned them on their mounts); a merged scan reports each beam's angle as the robot's
    description has it (the cast angle minus its scanner's mounting error), so a turned
    scanner shows the world turned, as a real one does.
    """

    def __init__(self, sim: Simulator, sigma: float | None = None,
                 dropout: float | None = None) -> None:
        self.sim = sim
        scanners = sim.body.scanners
        self._yaw_error = np.array([s.yaw - d.yaw for s, d in
                                    zip(scanners, sim.description.scanners, strict=True)])
        self._offsets = [((s.x, s.y, s.z), p.getQuaternionFromEuler((0.0, 0.0, s.yaw)))
                         for s in scanners]
        counts = [s.samples for s in scanners]
        self._own = np.concatenate([np.linspace(s.min_angle, s.max_angle, s.samples)
                                    * (-1.0 if s.flipped else 1.0) for s in scanners])
        """Beam directions about each scanner's x axis, rad, counter-clockwise seen from
        above (a scanner mounted upside down counts them the other way), scan order."""
        self._sensor = np.repeat(np.arange(len(scanners)), counts)
        self.max_range = min(s.max_range for s in scanners)
        self.scan_time = sim.body.scan_time
        """s one scan takes: a revolution of the slowest scanner (the bases wait it out)."""
        self._min_range = np.repeat([s.min_range for s in scanners], counts)
        self._sigma = np.repeat([s.noise if sigma is None else sigma for s in scanners], counts)
        self.dropout = sim.description.settings["scan_dropout"] if dropout is None else dropout

    def __len__(self) -> int:
        """Beams of a merged scan of every scanner."""
        return len(self._sensor)

    def sensor_poses(self) -> np.ndarray:
        """(k, 4) rows (x, y, z, yaw) of each scanner's frame in map, m and rad (yaw: the
        direction of its x axis)."""
        base = self.sim.link_pose()
        rows = []
        for offset in self._offsets:
            (x, y, z), (qx, qy, qz, qw) = p.multiplyTransforms(*base, *offset)
            rows.append((x, y, z, math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))))
        return np.array(rows)

    def scan(self, at: Sequence[float] | None = None, every: int = 1) -> Scan:
        """One merged scan of every scanner at the robot's current pose, in map; placed as
        seen from base pose `at` (x m, y m, yaw rad: where the robot believes it is) if
        given, as a real base places its readings. `every` k > 1 casts only every k-th
        beam (what a scan matcher would thin a full scan to)."""
        beams = slice(None, None, every)
        sensor = self._sensor[beams]
        poses = self.sensor_poses()
        angles = poses[sensor, 3] + self._own[beams]
        angles = np.remainder(angles + math.pi, math.tau) - math.pi
        origins = poses[sensor, :3]
        ranges, hits = self._cast(origins, angles, self._sigma[beams], self._min_range[beams])
        if self._yaw_error.any():
            angles = angles - self._yaw_error[sensor]
            angles = np.remainder(angles + math.pi, math.tau) - math.pi
        scan = Scan(
            origins=origins[:, :2].copy(),
            angles=angles,
            ranges=ranges,
            hits=hits,
            sensor=sensor.copy(),
            max_range=self.max_range,
        )
        return scan if at is None else scan.moved(self.sim.pose(), at)

    def sensor_ranges(self, k: int, beam_angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(ranges m, hits) of scanner `k` (`sim.description.scanners` order) for beams at
        `beam_angles` (rad about its x axis, in its own counting direction: clockwise seen
        from above if it is mounted upside down) from the robot's current pose, with that
        scanner's noise and min range."""
        x, y, z, yaw = self.sensor_poses()[k]
        turn = -1.0 if self.sim.description.scanners[k].flipped else 1.0
        angles = yaw + turn * np.asarray(beam_angles, dtype=float)
        mine = self._sensor == k
        sigma = np.full(len(angles), self._sigma[mine][0])
        min_range = np.full(len(angles), self._min_range[mine][0])
        return self._cast(np.tile((x, y, z), (len(angles), 1)), angles, sigma, min_range)

    def _cast(self, origins: np.ndarray, angles: np.ndarray, sigma: np.ndarray,
              min_range: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(ranges, hits) of rays from `origins` (n, 3) along map `angles` (n,), with
        Gaussian noise of stddev `sigma` (n,) m; hits closer than `min_range` (n,) m and
        dropped beams are invalid (range NaN, hits True)."""
        ends = origins.copy()
        ends[:, 0] += self.max_range * np.cos(angles)
        ends[:, 1] += self.max_range * np.sin(angles)
        # The ray client holds the static scene only, so no beam can return from the robot.
        results = []
        t0 = time.perf_counter()
        for lo in range(0, len(angles), MAX_RAYS):
            results += p.rayTestBatch(origins[lo:lo + MAX_RAYS].tolist(),
                                      ends[lo:lo + MAX_RAYS].tolist(),
                                      physicsClientId=self.sim.ray_client)
        self.sim.rays_s += time.perf_counter() - t0
        hit_body = np.fromiter((r[0] for r in results), dtype=int, count=len(angles))
        fraction = np.fromiter((r[2] for r in results), dtype=float, count=len(angles))
        hits = hit_body >= 0
        rng = self.sim.rng
        noisy = fraction * self.max_range + sigma * rng.standard_normal(len(angles))
        ranges = np.where(hits, np.clip(noisy, 0.0, self.max_range), self.max_range)
        invalid = hits & (fraction * self.max_range < min_range)
        invalid |= rng.random(len(angles)) < self.dropout
        ranges[invalid] = np.nan
        hits |= invalid
        return ranges, hits
