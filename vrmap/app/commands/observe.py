"""What a run shows while it drives: the base as the navigator sees it, handing every scan,
move and visit to the run's Foxglove recorder (vrmap.app.recording) and GIF animation
(vrmap.app.animation); and the tap on a base's control ticks."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from robot.odometry import Odometry
from vrmap.app.animation import Animation
from vrmap.app.recording import Recorder
from vrmap.app.track import Track
from vrmap.base import Base, MoveResult
from vrmap.graphmap import GraphMap
from vrmap.scan import Scan


class ObservedBase:
    """`base` (a vrmap.base.Base) that also records: each scan and pose to `recorder`,
    each move's end as a pose and an animation frame, each node visit (`visited`) as the
    map's scene update. `clock()` is the run's time, s. `path` holds the positions so
    far (map, m): the start, then where each move ended. A placed robot (no control
    ticks) adds a row to `track` after each move, where it is and believes it is alike."""

    def __init__(self, base: Base, gmap: GraphMap, clock: Callable[[], float],
                 recorder: Recorder | None = None, animation: Animation | None = None,
                 start=None, goal=None, track: Track | None = None) -> None:
        self.base = base
        self.track = track
        self.gmap = gmap
        self.clock = clock
        self.recorder = recorder
        self.animation = animation
        self.start, self.goal = start, goal
        pose = base.pose()
        self.path: list[tuple[float, float]] = [(float(pose[0]), float(pose[1]))]
        self.moves = 0
        if recorder is not None:
            recorder.pose(clock(), pose)

    def pose(self) -> tuple[float, float, float]:
        return self.base.pose()

    def sim_time(self) -> float:
        return self.base.sim_time()

    def stop(self) -> None:
        self.base.stop()

    def scan(self) -> Scan:
        scan = self.base.scan()
        if self.recorder is not None:
            pose, t = self.base.pose(), self.clock()
            self.recorder.pose(t, pose)
            self.recorder.scan(t, scan, pose)
        return scan

    def move_to(self, x: float, y: float) -> MoveResult:
        result = self.base.move_to(x, y)
        self.moves += 1
        self.path.append((float(result.pose[0]), float(result.pose[1])))
        if self.track is not None:
            self.track.add(self.clock(), result.pose, result.pose)
        if self.recorder is not None:
            self.recorder.pose(self.clock(), result.pose)
        if self.animation is not None:
            self.animation.frame(self.gmap, result.pose, self.path, self.moves)
        return result

    def visited(self, gmap: GraphMap) -> None:
        """A navigator observer call: the map changed. Records it; the first visit also
        draws the animation's first frame (move 0)."""
        if self.recorder is not None:
            self.recorder.graph(self.clock(), gmap, np.asarray(self.path), self.start,
                                self.goal)
        if self.animation is not None and not self.animation.frames:
            self.animation.frame(gmap, self.base.pose(), self.path, 0)


def control_tap(recorder: Recorder | None, base, clock: Callable[[], float],
                track: Track | None = None) -> Callable[[np.ndarray], None]:
    """A wheeled base's `on_control` (PhysicsBase, HardwareBase): at each control tick, the
    commanded and measured wheel speeds (`base.measured()`), the true pose
    (`base.true_pose()`, None on a real base), the odometry (the wheels' encoder angles
    through `base.kinematics`, integrated from where the base stands now) and the pose the
    base believes (`base.pose()`) go to `recorder` (if any), the truth and the belief to
    `track` (if any)."""
    odometry = Odometry(base.kinematics, base.pose(), base.measured()[0])

    def tap(command: np.ndarray) -> None:
        t = clock()
        true, believed = base.true_pose(), base.pose()
        if track is not None:
            track.add(t, true, believed)
        if recorder is None:
            return
        angles, speeds = base.measured()
        recorder.wheels(t, command, speeds)
        odom = odometry.update(angles)
        if true is None:
            recorder.pose(t, believed, odom)  # a real base: base_link is where it believes
        else:
            recorder.pose(t, true, odom, believed)

    return tap
