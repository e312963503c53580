"""A Base wrapper that books the planner's CPU time apart from the simulator's; records moves."""

from __future__ import annotations

import math
import time

from vrmap.base import Base, MoveResult
from vrmap.scan import Scan


class BudgetExceeded(RuntimeError):
    """The planner used more CPU time than its run was given."""


class MeteredBase:
    """Delegates to `base`; process CPU time spent inside `scan` and `move_to` (ray casting,
    placing the robot) is excluded from `planning_s`. `move_to` raises BudgetExceeded once
    the planner has used `budget_s` CPU seconds, so no contender can hang a run.
    """

    def __init__(self, base: Base, budget_s: float = math.inf) -> None:
        self.base = base
        self.budget_s = budget_s
        self.moves = 0
        self.travelled_m = 0.0
        x, y, _ = base.pose()
        self.track = [(x, y)]
        """Positions after each move, the start first, map frame, m."""
        self._excluded = 0.0
        self._t0 = time.process_time()

    def planning_s(self) -> float:
        """CPU seconds since construction, less those spent inside the base."""
        return time.process_time() - self._t0 - self._excluded

    def check_budget(self) -> None:
        """Raise BudgetExceeded when the planner's CPU time is above the budget."""
        if self.planning_s() > self.budget_s:
            raise BudgetExceeded(f"planning CPU budget of {self.budget_s:g} s used up")

    def pose(self) -> tuple[float, float, float]:
        return self.base.pose()

    def scan(self) -> Scan:
        t = time.process_time()
        try:
            return self.base.scan()
        finally:
            self._excluded += time.process_time() - t

    def move_to(self, x: float, y: float) -> MoveResult:
        self.check_budget()
        t = time.process_time()
        try:
            result = self.base.move_to(x, y)
        finally:
            self._excluded += time.process_time() - t
        self.moves += 1
        self.travelled_m += result.travelled_m
        self.track.append(tuple(result.pose[:2]))
        return result

    def stop(self) -> None:
        self.base.stop()

    def sim_time(self) -> float:
        return self.base.sim_time()
