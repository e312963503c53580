"""Parameters of the method (SPEC.md), with the paper's values as defaults."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

ROBOT_RADIUS = 0.21
"""Radius of the disk that approximates the paper's 420 x 400 mm base, m."""
CLEARANCE = 0.03
"""Margin added to the robot radius for C-space (SPEC.md [ours]), m."""


@dataclass(frozen=True)
class Params:
    """rmin, rmax, rth, rho, jump, inset in metres; depth in link steps; m directions."""

    rmin: float = 0.30
    rmax: float = 4.0
    rth: float = 0.04
    rho: float = ROBOT_RADIUS + CLEARANCE
    depth: int = 0
    m: int = 1000
    jump: float = 0.15
    inset: float = 0.05
    max_moves: int = 500

    def __post_init__(self) -> None:
        problems = self.problems()
        if problems:
            raise ValueError(problems[0])

    def problems(self) -> list[str]:
        """Each violated constraint as "name: problem"."""
        out = []
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
                out.append(f"{f.name}: must be a finite number, got {v!r}")
        if out:
            return out
        if self.rmin <= 0:
            out.append(f"rmin: must be > 0, got {self.rmin}")
        if self.rmin > self.rmax:
            out.append(f"rmin: must be <= rmax ({self.rmax}), got {self.rmin}")
        if self.rth < 0:
            out.append(f"rth: must be >= 0, got {self.rth}")
        if self.rho <= 0:
            out.append(f"rho: must be > 0, got {self.rho}")
        if self.depth < 0 or int(self.depth) != self.depth:
            out.append(f"depth: must be an integer >= 0, got {self.depth}")
        if self.m < 8 or int(self.m) != self.m:
            out.append(f"m: must be an integer >= 8, got {self.m}")
        if self.jump <= 0:
            out.append(f"jump: must be > 0, got {self.jump}")
        if self.inset < 0:
            out.append(f"inset: must be >= 0, got {self.inset}")
        if self.max_moves < 1:
            out.append(f"max_moves: must be >= 1, got {self.max_moves}")
        return out

    @property
    def merge(self) -> float:
        """Proposals closer than this to an existing node are dropped, m."""
        return self.rmin / 2

    def to_dict(self) -> dict:
        return asdict(self)
