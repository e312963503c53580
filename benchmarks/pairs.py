"""The benchmark worlds and their seeded start/goal pairs."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

import numpy as np

from benchmarks.occupancy import disk_offsets
from robot.grid_maps import parse_movingai
from robot.world import World
from robot.world_files import DEFAULT_CELL_SIZE, MAPS, load_world
from vrmap.app.draws import free_point
from vrmap.params import Params

END_MARGIN = 0.10
"""Extra clearance of start and goal beyond rho, m: a 5 cm grid grows an obstacle by up to one
cell more than rho (the occupied cell reaches past the surface), which must not bury an end."""
PASSAGE_MARGIN = 0.05
"""The route must exist for a disk of radius rho + PASSAGE_MARGIN m, so no pair hinges on a
C-space passage a few millimetres wide that no sensor-built map could resolve."""


WORLD_DIR = Path(__file__).resolve().parent / "worlds"
"""Worlds made for the benchmark (vrmap-world/1 JSON)."""


@dataclass(frozen=True)
class WorldSpec:
    """A benchmark world: `key` (short name), `spec` (a built-in name for
    robot.world_files.load_world, or a JSON file in WORLD_DIR), `cell_size` for MovingAI
    maps (m; None: the loader's default), `crop` (a bundled MovingAI map's top-left crop x
    crop characters only; 0: all of it), and the optimum path length range of its pairs (m)."""

    key: str
    spec: str
    cell_size: float | None = None
    min_path: float = 2.0
    max_path: float = math.inf
    seed: int = 0
    crop: int = 0

    def load(self) -> World:
        cell = self.cell_size or DEFAULT_CELL_SIZE
        if self.spec.endswith(".json"):
            return load_world(str(WORLD_DIR / self.spec))
        if not self.crop:
            return load_world(self.spec, cell_size=cell)
        text = resources.files("robot.worlds").joinpath("maps", MAPS[self.spec]).read_text()
        rows = [row[: self.crop] for row in text.splitlines()[4: 4 + self.crop]]
        header = ["type octile", f"height {len(rows)}", f"width {self.crop}", "map"]
        world = parse_movingai("\n".join(header + rows), MAPS[self.spec], cell)
        return replace(world, name=self.key, source=f"builtin:{self.spec}")

    def describe(self) -> str:
        """The world's spec, crop and cell size, for the method notes."""
        crop = f", top-left {self.crop} x {self.crop} cells" if self.crop else ""
        cell = f", {self.cell_size:g} m/cell" if self.cell_size else ""
        return f"`{self.key}` (`{self.spec}`{crop}{cell})"


WORLDS = (
    WorldSpec("lab", "lab", seed=1),
    WorldSpec("large", "large", seed=2),
    WorldSpec("depot", "depot", seed=3),
    WorldSpec("den101d", "den101d", cell_size=0.25, seed=4),
    WorldSpec("maze512", "maze512-16-0", cell_size=0.1,
              min_path=10.0, max_path=15.0, seed=5),
    WorldSpec("8room", "8room_000", cell_size=0.8, crop=33, seed=6),
    WorldSpec("office", "office.json", seed=7),
)
"""At 0.8 m a cell of 8room_000 makes its one-cell doors 2.5 rho of the built-in robot wide
and its rooms 5.6 m; the crop is its top-left 4 x 4 rooms (26.4 m square), so D* Lite's
5 cm grid over the bounds stays the size of maze512's."""


@dataclass(frozen=True)
class Pair:
    """A start/goal pair (map frame, m), its known-map optimum (m, for a disk of radius
    rho), and the simulator seed of its runs."""

    index: int
    start: tuple[float, float]
    goal: tuple[float, float]
    optimum: float
    seed: int


def make_pairs(ws: WorldSpec, count: int, rho: float = Params().rho) -> list[Pair]:
    """`count` pairs drawn with seed `ws.seed`: both ends free for rho + END_MARGIN, connected
    for rho + PASSAGE_MARGIN, optimum (for rho) in [ws.min_path, ws.max_path]. With a finite
    max_path (grid worlds only) the goal is drawn among the cells that an 8-connected wavefront
    from the start, through cells free for rho + PASSAGE_MARGIN, reaches within max_path (one
    step per cell: a step never covers more than the path it stands for)."""
    world = ws.load()
    rng = np.random.default_rng(ws.seed)
    clearance = rho + END_MARGIN
    free = None if math.isinf(ws.max_path) else _free_cells(world, rho + PASSAGE_MARGIN)
    out: list[Pair] = []
    while len(out) < count:
        start = free_point(world, rng, clearance)
        if free is None:
            goal = free_point(world, rng, clearance)
        else:
            goal = _goal_near(world, rng, clearance, free, start, ws.max_path)
            if goal is None:
                continue
        optimum, _ = world.shortest_path(start, goal, rho)
        if not ws.min_path <= optimum <= ws.max_path:
            continue
        if not math.isfinite(world.shortest_path(start, goal, rho + PASSAGE_MARGIN)[0]):
            continue
        out.append(Pair(len(out), start, goal, optimum, 1000 * ws.seed + len(out)))
    return out


def _free_cells(world: World, clearance: float) -> np.ndarray:
    """Grid cells (row 0 = lowest y) whose centre is farther than `clearance` m from every
    occupied cell's square."""
    occ = np.asarray(world.grid.occupied, bool)
    k = disk_offsets(clearance, world.grid.resolution, to_square=True)
    n = int(np.abs(k).max())
    padded = np.pad(occ, n, constant_values=True)
    near = np.zeros_like(occ)
    h, w = occ.shape
    for dr, dc in k:
        near |= padded[n + dr:n + dr + h, n + dc:n + dc + w]
    return ~near


def _goal_near(world: World, rng: np.random.Generator, clearance: float, free: np.ndarray,
               start: tuple, max_path: float) -> tuple | None:
    """A point free for `clearance` m in a cell that an 8-connected wavefront through `free`
    reaches from `start` within max_path (one step per cell), or None."""
    res, (x0, y0) = world.grid.resolution, world.grid.origin
    h, w = free.shape
    reached = np.zeros((h + 2, w + 2), bool)
    r, c = int((start[1] - y0) // res), int((start[0] - x0) // res)
    if not free[r, c]:
        return None
    reached[r + 1, c + 1] = True
    for _ in range(int(max_path / res)):
        grown = reached.copy()
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                grown[1 + dr:h + 1 + dr, 1 + dc:w + 1 + dc] |= reached[1:-1, 1:-1]
        grown[1:-1, 1:-1] &= free
        grown[0, :] = grown[-1, :] = grown[:, 0] = grown[:, -1] = False
        if (grown == reached).all():
            break
        reached = grown
    cells = np.argwhere(reached[1:-1, 1:-1])
    for _ in range(20):
        r, c = cells[rng.integers(len(cells))]
        p = (float(x0 + (c + rng.random()) * res), float(y0 + (r + rng.random()) * res))
        if world.is_free(p, clearance):
            return p
    return None
