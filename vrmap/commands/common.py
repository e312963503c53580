"""What the commands share: checked inputs, one trial on a robot stack, atomic outputs."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

from robot.drive import DriveError
from robot.hardware import open_hardware_base
from robot.lidar import SENSOR_LINKS
from robot.stack import Stack, StackError, open_stack, reaches_hardware
from robot.urg import UrgError
from robot.world import World, WorldError, load_world
from vrmap import mapfile
from vrmap.commands.errors import CliError
from vrmap.graphmap import GraphMap
from vrmap.navigator import Navigator, RunResult
from vrmap.params import Params
from vrmap.plot import save_map_figure

OPTION = {"rmin": "--rmin", "rmax": "--rmax", "rth": "--rth", "depth": "--depth",
          "max_moves": "--max-moves"}


def world_from(args) -> World:
    if not args.cell_size > 0:
        raise CliError(f"--cell-size: must be > 0, got {args.cell_size}")
    try:
        return load_world(args.world, cell_size=args.cell_size)
    except WorldError as e:
        raise CliError(f"--world: {e}") from None


def params_from(args, base: Params | None = None) -> Params:
    """Params from the options given; a loaded map keeps the geometry it was built with."""
    given = {k: getattr(args, k) for k in OPTION if getattr(args, k, None) is not None}
    if base is not None:
        for k in ("rmin", "rmax", "rth"):
            if k in given and given[k] != getattr(base, k):
                raise CliError(f"{OPTION[k]}: the map was built with {k} = {getattr(base, k)}; "
                               "a map keeps its parameters")
    try:
        return replace(base or Params(), **given)
    except ValueError as e:
        field, _, problem = str(e).partition(": ")
        raise CliError(f"{OPTION.get(field, field)}: {problem}") from None


def check_point(world: World, p, rho: float, option: str) -> tuple[float, float]:
    if p is None:
        raise CliError(f"{option}: {world.name} has no default; give {option} X,Y")
    x0, y0, x1, y1 = world.bounds
    if not (x0 < p[0] < x1 and y0 < p[1] < y1):
        raise CliError(f"{option}: ({p[0]:g}, {p[1]:g}) is outside the bounds "
                       f"[{x0:g}, {y0:g}, {x1:g}, {y1:g}] of {world.name}")
    if not world.is_free(p, rho):
        raise CliError(f"{option}: ({p[0]:g}, {p[1]:g}) is inside an obstacle of {world.name} "
                       f"(or within rho = {rho:g} m of one)")
    return float(p[0]), float(p[1])


def load_map(path: str) -> GraphMap:
    try:
        return mapfile.load(path)
    except mapfile.MapFileError as e:
        raise CliError(f"--map: {e}") from None


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary path beside `path`, renamed onto it if the block succeeds."""
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")  # the suffix picks the format
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def status_line(quiet: bool):
    """An observer printing moves, nodes and sim time on one live line (terminals only)."""
    if quiet or not sys.stderr.isatty():
        return None
    state = {"visits": 0}

    def show(gmap, current, sim_time: float) -> None:
        state["visits"] += 1
        print(f"\r  visits {state['visits']:4d}  nodes {gmap.n:4d}  sim {sim_time:7.1f} s",
              end="", file=sys.stderr, flush=True)

    return show


def drive_trial(world: World, gmap: GraphMap, start, goal, args, out: Path,
                explore: bool = True, frames: list | None = None) -> RunResult:
    """Open the robot stack at `start`, run one trial to `goal`, record the bus to out/bus.log."""
    out.mkdir(parents=True, exist_ok=True)
    live = status_line(quiet=False)
    with atomic_path(out / "bus.log") as log:
        try:
            if hasattr(args, "lidar") and reaches_hardware(args.bus, args.channel):
                stack = open_hardware(args, start, log)
            elif getattr(args, "lidar", None):
                raise CliError("--lidar: only on a real base; the simulator casts its own rays")
            else:
                stack = open_stack(world, mode=args.mode, bus=args.bus, channel=args.channel,
                                   seed=args.seed, fault=args.fault, gui=args.gui,
                                   bus_log=log if args.mode == "physics" else None,
                                   start=start)
        except StackError as e:
            raise CliError(str(e)) from None
        with stack:
            def observe(g, current):
                if live:
                    live(g, current, stack.base.sim_time())
                if frames is not None:
                    frames.append(snapshot(g, world, current))
                if args.gui and stack.sim is not None:
                    stack.sim.draw_graph(g.xy[: g.n], [(a, b) for a in range(g.n)
                                                       for b in g.adj[a] if a < b])

            result = Navigator(stack.base, gmap, observer=observe).run(goal, explore=explore)
        if live:
            print(file=sys.stderr)
        if not log.exists():
            log.write_text("")  # kinematic mode: no bus, an empty log
    return result


def open_hardware(args, start, log: Path) -> Stack:
    """The real base at `start` (map frame, m, heading 0) as a Stack: wheels on
    --bus/--channel, scanners on --lidar; the bus recorded to `log` once the wheels are up."""
    if not args.lidar:
        where = f"--bus {args.bus}" + (f" --channel {args.channel}" if args.channel else "")
        raise CliError("--lidar: a real base needs its two scanners: --lidar FRONT,BACK "
                       f"({where} drives real wheels)")
    ports = args.lidar.split(",")
    if len(ports) != len(SENSOR_LINKS) or not all(ports):
        raise CliError(f"--lidar: expected FRONT,BACK ({len(SENSOR_LINKS)} ports), "
                       f"got {args.lidar!r}")
    for option, value in (("--mode", args.mode != "physics"), ("--fault", args.fault),
                          ("--gui", args.gui)):
        if value:
            raise CliError(f"{option}: only for the simulator, not on a real base")
    try:
        base = open_hardware_base(args.bus, args.channel, ports, (*start, 0.0))
    except UrgError as e:
        raise CliError(f"--lidar: {e}") from None
    except DriveError as e:
        raise CliError(f"--bus {args.bus}: the wheels did not come up: {e}") from None
    resources = contextlib.ExitStack()
    resources.callback(base.close)
    base.driver.transport.record(log)
    return Stack(base, None, log, _resources=resources)


def snapshot(gmap: GraphMap, world: World, current: int):
    """One animation frame of the map as it stands (a PIL image)."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    save_map_figure(buf, gmap, obstacles=world.obstacles, bounds=world.bounds,
                    start=None, goal=gmap.goal, path=None, title=f"{gmap.n} nodes")
    buf.seek(0)
    return Image.open(buf).convert("P", palette=Image.ADAPTIVE)


def write_outputs(out: Path, world: World, gmap: GraphMap, result: RunResult, seed: int,
                  frames: list | None = None) -> dict:
    """result.json, map.json, run.png (and run.gif), each complete or not there at all."""
    doc = {"status": result.status, "message": result.message, "world": world.name,
           "start": list(result.start), "goal": list(result.goal),
           "params": {k: getattr(gmap.params, k) for k in ("rmin", "rmax", "rth", "rho",
                                                             "depth", "m")}}
    doc.update({k: v for k, v in result.to_dict().items() if k not in doc})
    doc["seed"] = seed
    mapfile.save(gmap, out / "map.json")
    with atomic_path(out / "run.png") as tmp:
        save_map_figure(tmp, gmap, obstacles=world.obstacles, bounds=world.bounds,
                        path=result.waypoints, start=result.start, goal=result.goal,
                        title=f"{world.name}: {result.status}, {result.moves} moves, "
                              f"{result.path_length_m:.2f} m, {result.nodes} nodes")
    if frames:
        with atomic_path(out / "run.gif") as tmp:
            frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:],
                           duration=250, loop=0)
    mapfile.write_json_atomic(out / "result.json", doc)
    return doc


def summary(result: RunResult) -> str:
    ms = result.decision_ms()
    return (f"{result.status}: {result.moves} moves, {result.path_length_m:.2f} m, "
            f"{result.nodes} nodes ({result.visited_nodes} visited), {result.links} links; "
            f"decision median {ms['median']:.2f} ms; sim {result.sim_time_s:.1f} s in "
            f"{result.wall_time_s:.1f} s wall")
