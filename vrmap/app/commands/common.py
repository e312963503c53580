"""What the commands share: checked inputs, one trial on a base (recorded), atomic outputs.

Commands raise `vrmap.errors` errors naming settings by their own names; `vrmap.app.cli`
turns those into flag names.
"""

from __future__ import annotations

import signal
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import replace
from pathlib import Path

import foxglove
import numpy as np

from robot.assembly import BaseOptions, Stack, open_base
from robot.description import RobotDescription
from robot.real_base import sensor_poses
from robot.world import World
from robot.world_files import load_world
from vrmap import mapfile
from vrmap.app.animation import Animation
from vrmap.app.batch import run_batch
from vrmap.app.commands.observe import ObservedBase, control_tap
from vrmap.app.live import Address, live_view
from vrmap.app.plot import save_map_figure
from vrmap.app.progress import Progress
from vrmap.app.recording import Recorder
from vrmap.app.track import Track
from vrmap.atomic import atomic_path, write_json
from vrmap.errors import DriveError, SettingError
from vrmap.graphmap import GraphMap
from vrmap.navigator import Navigator, RunResult
from vrmap.params import Params, RunSettings

GEOMETRY = ("rmin", "rmax", "rth")
"""Map parameters a run may set; a loaded map keeps the ones it was built with."""
TRACKS_DIFFER = 0.005
"""m: run.png draws the true and the estimated path apart once they differ by this."""


def world_from(args) -> World:
    if not args.cell_size > 0:
        raise SettingError(f"must be > 0, got {args.cell_size}", setting="cell_size")
    return load_world(args.world, cell_size=args.cell_size)


def params_from(args, robot: RobotDescription, base: Params | None = None) -> Params:
    """Map parameters from the options given, rho from the rho option or else the robot's
    footprint radius + clearance; a loaded map keeps the geometry it was built with, and
    serves no robot wider than it was built for."""
    given = {k: getattr(args, k) for k in GEOMETRY if getattr(args, k, None) is not None}
    rho = getattr(args, "rho", None)
    if rho is not None:
        check_rho(rho, robot)
    setting = "rho" if rho is not None else "robot"
    rho = robot.rho if rho is None else rho
    if base is None:
        return replace(Params(), rho=rho, **given)
    for k, v in given.items():
        if v != getattr(base, k):
            raise SettingError(f"the map was built with {k} = {getattr(base, k)}; "
                               "a map keeps its parameters", setting=k, value=v)
    if rho > base.rho:
        raise SettingError(f"the map was built for rho = {base.rho:g} m, less than this "
                           f"robot's {rho:g} m: its cells would let the body touch",
                           setting=setting, value=rho)
    return base


def check_rho(rho: float, robot: RobotDescription) -> None:
    """SettingError unless the C-space radius `rho` covers the robot's footprint: a smaller
    one calls free the places where its body touches an obstacle."""
    if not rho >= robot.footprint_radius:
        raise SettingError(f"must be >= {robot.name}'s footprint radius "
                           f"{robot.footprint_radius:.3f} m, got {rho:g}: a smaller C-space "
                           "radius calls free where the body touches an obstacle",
                           setting="rho", value=rho)


def check_seed(args) -> None:
    """SettingError for a negative seed (numpy's generators take none)."""
    seed = getattr(args, "seed", None)
    if seed is not None and seed < 0:
        raise SettingError(f"must be >= 0, got {seed}", setting="seed", value=seed)


def settings_from(args) -> RunSettings:
    """The run settings (planner, look-ahead, move budget) from the options given."""
    given = {k: getattr(args, k) for k in ("depth", "max_moves", "planner")
             if getattr(args, k, None) is not None}
    return RunSettings(**given)


TWIN = "typical"
"""The mismatch `run`, `drive` and `serve` simulate unless told (issue 25): a twin that
differs from its URDF as a real robot does."""


def options_from(args, *, twin: bool = False, **fixed) -> BaseOptions:
    """The base options from the command line's robot options; `fixed` overrides. `twin`
    (run, drive): without a --mismatch, a base whose wheels are simulated (physics on a
    simulated bus) gets TWIN."""
    check_seed(args)
    given = {k: getattr(args, k) for k in ("mode", "bus", "channel", "fault", "mismatch",
                                           "seed", "gui", "hil", "robot", "localize",
                                           "calibration")
             if hasattr(args, k)}
    if getattr(args, "heartbeat_ms", None) is not None:
        given["heartbeat_period"] = args.heartbeat_ms / 1000.0
    lidar = getattr(args, "lidar", None)
    if lidar is not None:
        given["lidar"] = tuple(lidar.split(","))
    given.update(fixed)
    options = BaseOptions(**given)
    if twin and options.mismatch is None and options.kind == "physics":
        options = replace(options, mismatch=TWIN)
    return options


def check_point(world: World, p, rho: float, setting: str,
                source: str | None = None) -> tuple[float, float]:
    """`p` as floats if it lies in the world's bounds and free C-space; else SettingError
    (about `source`, the file `p` came from, if given)."""
    if p is None:
        raise SettingError(f"{world.name} has no default; give one as X,Y", setting=setting)
    x0, y0, x1, y1 = world.bounds
    if not (x0 < p[0] < x1 and y0 < p[1] < y1):
        raise SettingError(f"({p[0]:g}, {p[1]:g}) is outside the bounds "
                           f"[{x0:g}, {y0:g}, {x1:g}, {y1:g}] of {world.name}",
                           setting=setting, value=p, source=source)
    if not world.is_free(p, rho):
        raise SettingError(f"({p[0]:g}, {p[1]:g}) is inside an obstacle of {world.name} "
                           f"(or within rho = {rho:g} m of one)", setting=setting, value=p,
                           source=source)
    return float(p[0]), float(p[1])


def output_dir(path: str | Path, setting: str = "out") -> Path:
    """`path` as a directory to write outputs in, created if missing. Checked before any
    work is done: SettingError if it is a file, cannot be created or cannot be written in."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise SettingError(f"{path} is a file, not a directory", setting=setting, value=path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise SettingError(f"cannot create directory {path}: {e.strerror or e}",
                           setting=setting, value=path) from None
    _probe(out, setting)
    return out


def output_file(path: str | Path, setting: str) -> Path:
    """`path` as a file to write, checked before any work is done: SettingError if it is a
    directory, or its directory does not exist or cannot be written in."""
    target = Path(path)
    if target.is_dir():
        raise SettingError(f"{path} is a directory, not a file", setting=setting, value=path)
    if not target.parent.is_dir():
        raise SettingError(f"directory {target.parent} does not exist", setting=setting,
                           value=path)
    _probe(target.parent, setting)
    return target


def _probe(directory: Path, setting: str) -> None:
    """SettingError unless a file can be created in `directory` (permissions, read-only or
    pseudo file systems: only trying tells)."""
    try:
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as e:
        raise SettingError(f"cannot write in {directory}: {e.strerror or e}",
                           setting=setting, value=str(directory)) from None


def run_trials(fn, trials, args, store: Path, label: str,
               budget_s: float | None = None) -> list[dict]:
    """The trials through vrmap.app.batch with the command's executor, workers, address, resume
    and time budget (else `budget_s`); records kept in `store`. SIGTERM stops it like
    Ctrl-C: the records written so far stay, to resume from."""
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        return run_batch(fn, trials, executor=args.executor, workers=args.workers,
                         address=args.address, store=store, resume=args.resume,
                         budget_s=args.time_budget if args.time_budget is not None
                         else budget_s, label=label)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def status_line(progress: Progress | None = None):
    """An observer showing visits, nodes and sim time: as the detail of `progress`, else on
    one live line (terminals only; None when there is none)."""
    if progress is None and not sys.stderr.isatty():
        return None
    state = {"visits": 0}

    def show(gmap, current, sim_time: float) -> None:
        state["visits"] += 1
        text = f"visits {state['visits']:4d}  nodes {gmap.n:4d}  sim {sim_time:7.1f} s"
        if progress is not None:
            progress.note(text)
        else:
            print(f"\r  {text}", end="", file=sys.stderr, flush=True)

    return show


def robot_recorder(path: Path | None, robot: RobotDescription,
                   context: foxglove.Context | None = None) -> Recorder:
    """A recorder of `robot`'s runs (on `context`, e.g. `live_view`'s): its scanners' frames
    and poses, its footprint."""
    return Recorder(path, [s.link for s in robot.scanners], sensor_poses(robot)[:, :3],
                    robot_radius=robot.footprint_radius, context=context)


@contextmanager
def recording(out: Path, robot: RobotDescription,
              live_at: Address | None = None) -> Iterator[tuple[Path, Recorder]]:
    """(the path to write out/bus.log to, a recorder of `robot`'s run into out/run.mcap,
    served at `live_at` (`--live`) while the block runs). Each file is complete or not
    there at all; without a bus the log is left empty; the recorder is closed at the end."""
    with atomic_path(out / "bus.log") as log, atomic_path(out / "run.mcap") as mcap, \
            live_view(live_at) as context:
        recorder = robot_recorder(mcap, robot, context)
        try:
            yield log, recorder
        finally:
            recorder.close()
        if not log.exists():
            log.write_text("")  # no bus: an empty log


def drive_trial(world: World, gmap: GraphMap, start, goal, options: BaseOptions,
                settings: RunSettings, out: Path, explore: bool = True,
                animation: Animation | None = None, progress: Progress | None = None,
                track: Track | None = None, live_at: Address | None = None,
                record: bool = True) -> RunResult:
    """Open the base at `start`, run one trial to `goal`; record the bus to out/bus.log and
    the run to out/run.mcap (vrmap.app.recording) and serve it at `live_at` (`--live`),
    unless not `record` (no recorder at all: benchmarks.sim's unrecorded loop), frames
    into `animation`, the true and believed poses into `track`. Live detail goes to
    `progress` if given, else to a status line."""
    out.mkdir(parents=True, exist_ok=True)
    live = status_line(progress)
    recorded = (recording(out, options.description, live_at) if record
                else nullcontext((None, None)))
    with recorded as (log, recorder):
        try:
            stack = open_base(world, start, options, bus_log=log,
                              bus_tap=recorder.can_frame if recorder else None)
        except DriveError as e:
            raise DriveError(f"the wheels did not come up: {e.why}", setting="bus",
                             source=e.source) from None
        with stack:
            result = _navigate(stack, world, gmap, start, goal, options, settings,
                               explore, recorder, animation, live, track)
    if live and progress is None:
        print(file=sys.stderr)
    return result


def _navigate(stack: Stack, world: World, gmap: GraphMap, start, goal, options: BaseOptions,
              settings: RunSettings, explore: bool, recorder: Recorder | None,
              animation: Animation | None, live, track: Track | None) -> RunResult:
    """One trial on an open base, each scan, move and visit shown to the recorder (if any)
    and the animation, each visit to the status line and (gui) the PyBullet window."""
    if recorder is not None:
        recorder.world(stack.clock(), world.bounds, world.obstacles)
    wheeled = stack.rig is not None  # a base with wheels: simulated, real, or in the loop
    base = ObservedBase(stack.base, gmap, stack.clock, recorder, animation, start, goal,
                        track=None if wheeled else track)
    if wheeled and (recorder is not None or track is not None):
        stack.base.on_control = control_tap(recorder, stack.base, stack.clock, track)

    def observe(g, current):
        base.visited(g)
        if live:
            live(g, current, stack.base.sim_time())
        if options.gui and stack.sim is not None:
            stack.sim.draw_graph(g.xy[: g.n], [(a, b) for a in range(g.n)
                                               for b in g.adj[a] if a < b])

    before = _meters(stack)
    result = Navigator(base, gmap, settings, observer=observe).run(goal, explore=explore)
    engine, rays, matching = np.subtract(_meters(stack), before).tolist()
    result.timing = {"wall_s": result.wall_time_s, "engine_s": engine, "rays_s": rays,
                     "planning_s": result.planning_s,
                     "other_s": result.wall_time_s - engine - rays - result.planning_s,
                     "matching_s": matching}
    return result


def _meters(stack: Stack) -> tuple[float, float, float]:
    """Wall time so far inside the physics step, casting rays and matching scans, s."""
    sim = stack.sim
    estimator = stack.rig.estimator if stack.rig is not None else None
    return (sim.engine_s if sim is not None else 0.0, sim.rays_s if sim is not None else 0.0,
            estimator.matching_s if estimator is not None else 0.0)


def write_outputs(out: Path, world: World, gmap: GraphMap, result: RunResult,
                  settings: RunSettings, options: BaseOptions,
                  animation: Animation | None = None, track: Track | None = None) -> dict:
    """result.json, map.json, run.png (and run.gif), track.csv (given a `track`), each
    complete or not there at all; result.json records the pose source, what the mismatch
    drew if the simulated robot had one, and the pose error where there is a truth."""
    robot, seed, mismatch = options.description, options.seed, options.drawn
    doc = {"status": result.status, "message": result.message, "world": world.name,
           "robot": {"name": robot.name, "urdf": robot.source, "node_ids":
                     list(robot.node_ids), "footprint_radius": robot.footprint_radius},
           "start": list(result.start), "goal": list(result.goal),
           "params": {**{k: getattr(gmap.params, k) for k in ("rmin", "rmax", "rth", "rho",
                                                                "m")},
                      "depth": settings.depth, "max_moves": settings.max_moves},
           "planner": settings.planner}
    doc.update({k: v for k, v in result.to_dict().items() if k not in doc})
    doc["seed"] = seed
    doc["localize"] = options.localization
    if mismatch is not None:
        doc["mismatch"] = mismatch.to_dict()
    tracks = None
    if track is not None:
        doc["pose_error_m"] = error = track.pose_error()
        track.write_csv(out / "track.csv")
        if error is not None and error["max"] > TRACKS_DIFFER:
            tracks = track.paths()
    mapfile.save(gmap, out / "map.json")
    with atomic_path(out / "run.png") as tmp:
        save_map_figure(tmp, gmap, obstacles=world.obstacles, bounds=world.bounds,
                        path=result.waypoints, start=result.start, goal=result.goal,
                        title=f"{world.name}: {result.status}, {result.moves} moves, "
                              f"{result.path_length_m:.2f} m, {result.nodes} nodes",
                        tracks=tracks)
    if animation is not None and animation.frames:
        with atomic_path(out / "run.gif") as tmp:
            animation.save(tmp)
    write_json(out / "result.json", doc)
    return doc


def summary(result: RunResult) -> str:
    """One line: the status (and why, as result.json's message, unless reached), moves,
    length, map and timings."""
    ms = result.decision_ms()
    why = "" if result.reached else f" {result.message};"
    return (f"{result.status}:{why} {result.moves} moves, {result.path_length_m:.2f} m, "
            f"{result.nodes} nodes ({result.visited_nodes} visited), {result.links} links; "
            f"decision median {ms['median']:.2f} ms; sim {result.sim_time_s:.1f} s in "
            f"{result.wall_time_s:.1f} s wall")
