"""Where a base with wheels believes it is (`--localize`): never the simulator's truth.

- `odometry`: the wheels' encoder estimates (as they arrive on the bus) through the
  described kinematics, integrated (`robot.odometry.Odometry`), as a real base computes it;
- `scans` (the default wherever there are scanners): that odometry, corrected by matching
  every scan against the returns of the scans taken at rest so far
  (`vrmap.scan_match`): at each node, and while the base moves, at the scanners' rate.
  Each match also teaches the odometry each wheel's rolling-radius error
  (`Odometry.wheel_scale`), by recursive least squares, so that it strays less where
  there is nothing to match;
- `truth`: the simulator's pose (simulation only: the paper's experiments, comparison).

`PoseEstimator` is the same on every base: `follow` after each wheel feedback, `correct`
with each scan taken (placed at the pose it believed then). It is thread-safe: a real
base follows in its service thread and matches in its scan thread (`ScanStream`).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np

from robot.kinematics import OmniKinematics
from robot.odometry import Odometry
from vrmap.errors import SensorError, SettingError
from vrmap.scan import Scan, displace
from vrmap.scan_match import Reference, match

LOCALIZE = ("scans", "odometry", "truth")
"""Pose sources of a base with wheels, the default first."""
GROWTH = (0.02, 0.05, 0.05)
"""How the belief's uncertainty grows as the wheels turn: stddev (m per sqrt(m) driven,
rad per sqrt(m) driven, rad per sqrt(rad) turned). Above what a mismatch within
`typical` does (a 1 % radius error: 1 cm and 0.03 rad per metre)."""
FLOOR = 1e-6
"""m^2, rad^2: the least variance a belief keeps (no pose is known better than 1 mm)."""
RETURN_SIGMA = 0.06
"""m: a scan return's weight in a match. More than the range noise (1 cm), as the
returns of one scan are not independent (surfaces, beam divergence, the map's voxels)."""
GATE = 16.0
"""A correction farther than this squared Mahalanobis distance from the belief (the
chi-square 0.999 quantile at 3 degrees of freedom) is a false match."""
KEYFRAME = 0.6
"""A scan taken while moving joins the reference when less than this fraction of its
returns found a surface there (it sees somewhere new), the base turns slower than
KEYFRAME_TURN and the match left the belief within KEYFRAME_SD."""
KEYFRAME_SD = (0.006, 0.005)
"""(m, rad): the largest stddev of position and heading a moving keyframe may have."""
KEYFRAME_TURN = 0.05
"""rad/s: the fastest turn a keyframe may be taken in. The encoder estimates arrive a few
ms late, so a belief lags a turning base's heading by its rate times that, which a kept
scan would keep; driving straight, the lag is along the way (a few mm at 0.5 m/s)."""
SCALE_PRIOR = 1 / 0.03**2
"""Information of the first estimate of each wheel's rolling-radius error
(`Odometry.wheel_scale`), 1/1: a few per cent."""
SCALE_LIMIT = 0.1
"""The largest rolling-radius error believed, relative."""


def check_localize(localize: str, *, simulated: bool, scanners: int) -> str:
    """`localize` if this base can have it; SettingError (setting "localize") if not."""
    if localize not in LOCALIZE:
        raise SettingError(f"unknown localize {localize!r} ({', '.join(LOCALIZE)})",
                           setting="localize", value=localize)
    if localize == "truth" and not simulated:
        raise SettingError("truth only in simulation: a real base never knows its true pose",
                           setting="localize", value=localize)
    if localize == "scans" and not scanners:
        raise SettingError("scans needs scanners, and this robot has none (use odometry)",
                           setting="localize", value=localize)
    return localize


def estimator_for(localize: str, kinematics: OmniKinematics, start: Sequence[float],
                  angles: np.ndarray) -> PoseEstimator | None:
    """The estimator of a base that believes `localize` (LOCALIZE), from `start` and wheel
    `angles` (rad) on; None for `truth`, which needs none."""
    if localize == "truth":
        return None
    return PoseEstimator(kinematics, start, angles, scans=localize == "scans")


class PoseEstimator:
    """The belief (x m, y m, yaw rad in map; yaw continuous) from `start`: odometry of wheel
    angles through `kinematics` from `angles` (rad) on, corrected by scan matches if
    `scans`. Its `covariance` (3, 3) grows with the wheels' motion (GROWTH) and shrinks
    with each match, whose prior it is; `corrections` counts the matches applied."""

    def __init__(self, kinematics: OmniKinematics, start: Sequence[float],
                 angles: np.ndarray, scans: bool = True) -> None:
        self.odometry = Odometry(kinematics, start, angles)
        self.reference = Reference() if scans else None
        self._covariance = np.eye(3) * FLOOR
        self._driven = np.zeros(2)
        """(m driven, rad turned) since the covariance was last brought up to date."""
        self.corrections = 0
        self._velocities = np.zeros(len(angles))
        """rad/s of each wheel, as last followed."""
        self._turned = np.zeros(len(angles))
        """Wheel angles, rad, turned since the last match."""
        self._scale_information = np.eye(len(angles)) * SCALE_PRIOR
        self._lock = threading.Lock()
        self.matching_s = 0.0
        """Wall time spent in `correct` (matching scans, learning the wheels), s."""

    def follow(self, angles: np.ndarray, velocities: np.ndarray) -> None:
        """The wheels turned to `angles` (rad, wheel order) and turn at `velocities`
        (rad/s)."""
        with self._lock:
            self.odometry.update(angles)
            self._turned += self.odometry.turned
            self._velocities = velocities
            dx, dy, dyaw = self.odometry.step
            self._driven += (math.hypot(dx, dy), abs(dyaw))

    @property
    def covariance(self) -> np.ndarray:
        """(3, 3) of the belief (m^2, rad^2): what the last match left, grown by the
        driving since (GROWTH)."""
        with self._lock:
            return self._grown()

    def _grown(self) -> np.ndarray:
        """The covariance brought up to date. Called locked."""
        (driven, turned), self._driven = self._driven, np.zeros(2)
        xy, per_m, per_rad = GROWTH
        self._covariance += np.diag([xy**2 * driven, xy**2 * driven,
                                     per_m**2 * driven + per_rad**2 * turned])
        return self._covariance.copy()

    def pose(self) -> tuple[float, float, float]:
        with self._lock:
            x, y, yaw = self.odometry.pose
        return float(x), float(y), float(yaw)

    def correct(self, scan: Scan, at: Sequence[float], at_rest: bool = False) -> Scan:
        """Match `scan`, placed at belief `at` when it was taken, against the reference and
        move the belief by what the match found (also if the base moved since); returns
        the scan placed at the corrected pose (unchanged without a match that passes the
        gate). A scan `at_rest`, the first, and one taken while moving that sees somewhere
        new (KEYFRAME) join the reference."""
        if self.reference is None:
            return scan
        t0 = time.perf_counter()
        try:
            return self._correct(scan, at, at_rest)
        finally:
            self.matching_s += time.perf_counter() - t0

    def _correct(self, scan: Scan, at: Sequence[float], at_rest: bool) -> Scan:
        returns = scan.returns()
        with self._lock:
            prior = np.linalg.inv(self._grown())
        found = match(self.reference, returns, at[:2], prior, RETURN_SIGMA)
        x = found.correction
        matched = found.usable and x @ prior @ x <= GATE
        if matched:
            with self._lock:
                pose = self.odometry.pose
                pose[:2] = displace(x, np.asarray(at[:2], dtype=float), pose[None, :2])[0]
                pose[2] += x[2]
                self._covariance = np.linalg.inv(prior + found.information) + np.eye(3) * FLOOR
                self.corrections += 1
                self._learn(x, found.information, at[2])
            scan = scan.moved(at, (at[0] + x[0], at[1] + x[1], at[2] + x[2]))
        if at_rest or not len(self.reference) or (
                matched and found.pairs < KEYFRAME * len(returns) and self._steady()):
            self.reference.add(scan.returns())
        return scan

    def _steady(self) -> bool:
        """Sure enough of the belief to keep a scan taken while moving (KEYFRAME_SD,
        KEYFRAME_TURN)."""
        with self._lock:
            sd = np.sqrt(np.diag(self._grown()))
            turn = float(self.odometry.kinematics.forward(self._velocities)[2])
        return (sd[:2].max() <= KEYFRAME_SD[0] and sd[2] <= KEYFRAME_SD[1]
                and abs(turn) <= KEYFRAME_TURN)

    def _learn(self, missed: np.ndarray, information: np.ndarray, yaw: float) -> None:
        """Recursive least squares of the wheels' rolling-radius errors: the odometry since
        the last match missed the correction `missed` (dx m, dy m, dyaw rad in map, at
        heading `yaw`), known with `information`. A wheel error e moves the body by
        F diag(turned) e (F the forward kinematics), so each match is one linear
        observation of e. Called locked."""
        turned, self._turned = self._turned, np.zeros_like(self._turned)
        odometry = self.odometry
        c, s = math.cos(yaw), math.sin(yaw)
        to_body = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        design = odometry.kinematics.forward(np.diag(turned))
        weight = to_body @ information @ to_body.T
        self._scale_information += design.T @ weight @ design
        step = np.linalg.solve(self._scale_information, design.T @ weight @ (to_body @ missed))
        odometry.wheel_scale = np.clip(odometry.wheel_scale + step, -SCALE_LIMIT, SCALE_LIMIT)


class ScanStream:
    """Scans while a base on the wall clock moves: a thread takes `take(belief)` every
    `period` s and corrects `estimator` with it, until `close` or a scanner fails (a
    SensorError, which the next scan at rest meets too). `lock` is held around each scan,
    so a scan at rest (which takes it too) never interleaves with one."""

    def __init__(self, estimator: PoseEstimator, take: Callable[[Sequence[float]], Scan],
                 period: float) -> None:
        self.estimator = estimator
        self.take = take
        self.period = period
        self.lock = threading.Lock()
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="scan-stream")
        self._thread.start()

    def _run(self) -> None:
        while not self._done.wait(self.period):
            with self.lock:
                at = self.estimator.pose()
                try:
                    scan = self.take(at)
                except SensorError:  # ends the stream; the next scan at rest reports it
                    return
            self.estimator.correct(scan, at)

    def close(self) -> None:
        self._done.set()
        if self._thread.is_alive():
            self._thread.join()
