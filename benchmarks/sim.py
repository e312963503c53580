"""Simulator figures: twist tracking, a 2 m move, physics real-time factor, scan time, and
what the loop around the engine costs.

Run: python -m benchmarks.sim [--robot FILE.urdf] [--runs N] [--loop-only]
(prints; not a test)

The robot is the built-in omni3 unless `--robot` names another (docs/your-robot.md). The
loop cost drives `vrmap run` itself (its defaults: physics on virtual CAN, the `typical`
twin, localised on scans) on the lab and `large`, with omni3 and quad4, with bus.log and
run.mcap written and without: per case the medians over `--runs` runs (alternated) of
result.json's `timing`, the ratio (wall - engine - rays - planning) / engine that issue 27
sets at most 1, and the real-time factor.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from benchmarks.robotargs import robot_and_rho
from firmware_proto.transport import CanTransport
from robot.description import RobotDescription
from robot.kinematics import OmniKinematics, world_to_body
from robot.sim import DT, Simulator
from robot.sim_bases import DirectWheels, PhysicsBase
from robot.sim_lidar import SimLidar
from robot.world_files import load_world
from vrmap.app.cli import add_description, build_parser
from vrmap.app.commands.common import drive_trial
from vrmap.app.commands.run import trial_from

SCAN_WORLDS = [
    ("lab", {}),
    ("depot", {}),
    ("maze512-16-0", {"cell_size": 0.1}),
]
LAB_TOUR = [
    (1.8, 1.85),
    (1.8, 0.6),
    (3.0, 0.6),
    (5.2, 0.6),
    (5.55, 1.85),
    (5.2, 0.6),
    (1.8, 0.6),
    (0.45, 1.85),
]
"""Free straight legs through the lab world (m, map)."""


def tracking(robot: RobotDescription) -> None:
    """Relative error of the body twist averaged over 3 s after 1 s of spin-up."""
    floor = SimpleNamespace(
        name="floor", bounds=(0, 0, 12, 12), obstacles=[], grid=None, start=(6.0, 6.0)
    )
    for twist in ([0.3, 0, 0], [0, 0.3, 0], [0, 0, 1.0], [0.2, -0.15, 0.5]):
        with Simulator(floor, robot=robot) as sim:
            DirectWheels.for_sim(sim).command(OmniKinematics(sim.geometry).inverse(twist))
            for _ in range(240):
                sim.step()
            got = []
            for _ in range(720):
                sim.step()
                got.append(world_to_body(sim.twist(), sim.pose()[2]))
            mean = np.mean(got, axis=0)
            err = np.linalg.norm(mean - twist) / np.linalg.norm(twist)
            print(
                f"  twist {twist}: achieved {np.round(mean, 5).tolist()}, error {100 * err:.3f} %"
            )
    with Simulator(floor, robot=robot) as sim:
        result = PhysicsBase(sim, SimLidar(sim), DirectWheels.for_sim(sim)).move_to(8.0, 6.0)
        x, y, yaw = result.pose
        print(
            f"  2 m move: {result.status}, end error {1000 * math.hypot(x - 8, y - 6):.2f} mm, "
            f"yaw {yaw:+.5f} rad, travelled {result.travelled_m:.4f} m, {sim.time:.2f} s simulated"
        )


def real_time_factor(robot: RobotDescription) -> None:
    """Simulated over wall time while PhysicsBase drives a tour of the lab (no scans)."""
    with Simulator(load_world("lab"), robot=robot) as sim:
        base = PhysicsBase(sim, SimLidar(sim), DirectWheels.for_sim(sim))
        t0, s0 = time.perf_counter(), sim.time
        worst = 0.0
        for x, y in LAB_TOUR:
            result = base.move_to(x, y)
            worst = max(worst, math.hypot(result.pose[0] - x, result.pose[1] - y))
        wall, simulated = time.perf_counter() - t0, sim.time - s0
    print(
        f"  lab tour: {simulated:.1f} s simulated in {wall:.2f} s wall: real-time factor "
        f"{simulated / wall:.1f}x ({1e6 * wall * DT / simulated:.0f} us per tick incl. control); "
        f"worst arrival error {1000 * worst:.2f} mm"
    )


def free_points(world, clearance: float, count: int, rng: np.random.Generator) -> np.ndarray:
    """Random (x, y) at least `clearance` m from every occupied cell or obstacle and wall."""
    if world.grid is None:
        import shapely

        xmin, ymin, xmax, ymax = world.bounds
        blocked = shapely.union_all(world.obstacles).buffer(clearance) if world.obstacles else None
        out = []
        while len(out) < count:
            pt = rng.uniform(
                (xmin + clearance, ymin + clearance), (xmax - clearance, ymax - clearance)
            )
            if blocked is None or not blocked.contains(shapely.Point(pt)):
                out.append(pt)
        return np.array(out)
    g = world.grid
    occ = np.asarray(g.occupied, dtype=bool)
    k = math.ceil(clearance / g.resolution)
    padded = np.pad(occ, k, constant_values=True).astype(np.int32)
    window = padded.cumsum(0).cumsum(1)
    window = np.pad(window, ((1, 0), (1, 0)))
    n = 2 * k + 1
    count_occ = window[n:, n:] - window[:-n, n:] - window[n:, :-n] + window[:-n, :-n]
    cells = np.argwhere(count_occ == 0)
    pick = cells[rng.choice(len(cells), count)]
    return np.column_stack(
        (
            g.origin[0] + (pick[:, 1] + 0.5) * g.resolution,
            g.origin[1] + (pick[:, 0] + 0.5) * g.resolution,
        )
    )


def scan_times(robot: RobotDescription, rho: float, scans: int = 200, poses: int = 20) -> None:
    """Median time of SimLidar.scan() over `scans` scans at `poses` random poses free for rho."""
    rng = np.random.default_rng(0)
    for spec, kwargs in SCAN_WORLDS:
        world = load_world(spec, **kwargs)
        points = free_points(world, rho, poses, rng)
        t0 = time.perf_counter()
        sim = Simulator(world, start=tuple(points[0]), robot=robot)
        build = time.perf_counter() - t0
        lidar = SimLidar(sim)
        times, hits = [], 0
        for i in range(scans):
            x, y = points[i % poses]
            sim.set_pose(x, y, rng.uniform(-math.pi, math.pi))
            t = time.perf_counter()
            scan = lidar.scan()
            times.append(time.perf_counter() - t)
            hits += int(np.sum(scan.hits & scan.valid()))
        sim.close()
        print(
            f"  {world.name}: build {1000 * build:.0f} ms; scan of {len(scan)} beams median "
            f"{1000 * statistics.median(times):.2f} ms, "
            f"p90 {1000 * np.percentile(times, 90):.2f} ms; "
            f"{100 * hits / (scans * len(scan)):.0f} % of beams hit"
        )


LOOP_CASES = [(world, robot) for world in ("lab", "large") for robot in ("omni3", "quad4")]


def loop_run(world: str, robot: str, record: bool, out: Path) -> dict:
    """result.json's `timing`, sim_time_s and the frames bus.log holds (recorded) of
    `vrmap run --world WORLD --robot ROBOT`."""
    trial = trial_from(build_parser().parse_args(["run", "--world", world, "--robot", robot]))
    result = drive_trial(trial.world, trial.gmap, trial.start, trial.goal, trial.options,
                         trial.settings, out, record=record)
    if not result.reached:
        raise SystemExit(f"{world}/{robot}: {result.status}: {result.message}")
    frames = len((out / "bus.log").read_text().splitlines()) if record else None
    return {**result.timing, "sim_s": result.sim_time_s, "frames": frames}


def loop_cost(runs: int) -> None:
    """The loop's share of the wall time per case, recorded and not (medians of `runs`),
    and the ratio python-can's virtual bus alone would give the frames of the run."""
    import tempfile

    per_frame = bus_frame_cost()
    print(f"  python-can virtual bus alone: {1e6 * per_frame:.1f} us a frame (send, receipt)")
    print(f"  {'case':<22} {'wall s':>7} {'engine':>7} {'rays':>6} {'plan':>6} {'match':>6}"
          f" {'other':>7} {'ratio':>6} {'RTF':>6} {'frames':>7} {'bus':>5}")
    with tempfile.TemporaryDirectory() as tmp:
        for world, robot in LOOP_CASES:
            rows: dict[bool, list[dict]] = {True: [], False: []}
            for _ in range(runs):
                for record in (True, False):
                    rows[record].append(loop_run(world, robot, record, Path(tmp)))
            frames = rows[True][0]["frames"]
            for record in (True, False):
                got = rows[record]

                def med(key, got=got):
                    return statistics.median(r[key] for r in got)

                ratio = statistics.median(r["other_s"] / r["engine_s"] for r in got)
                rtf = statistics.median(r["sim_s"] / r["wall_s"] for r in got)
                case = f"{world}/{robot}" + (" recorded" if record else "")
                print(f"  {case:<22} {med('wall_s'):7.2f} {med('engine_s'):7.3f}"
                      f" {med('rays_s'):6.3f} {med('planning_s'):6.3f}"
                      f" {med('matching_s'):6.2f} {med('other_s'):7.2f} {ratio:6.1f}"
                      f" {rtf:6.1f} {frames:7d} {frames * per_frame / med('engine_s'):5.1f}")
    print("  (ratio: (wall - engine - rays - planning) / engine; match: the estimator's part"
          " of other; bus: frames x the bus's cost a frame / engine)")


def bus_frame_cost(frames: int = 20000) -> float:
    """Wall time, s, of one frame on python-can's virtual bus alone (a send through a
    CanTransport and its receipt on another, one receiver): the least each frame pays."""
    import can

    channel = f"floor{time.monotonic_ns()}"
    a = CanTransport(can.Bus(interface="virtual", channel=channel))
    b = CanTransport(can.Bus(interface="virtual", channel=channel))
    try:
        data = bytes(8)
        t0 = time.perf_counter()
        for _ in range(frames):
            a.send(0x2D, data)
            b.recv(0.0)
        return (time.perf_counter() - t0) / frames
    finally:
        a.close()
        b.close()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.sim",
                                     description=__doc__.splitlines()[0])
    add_description(parser, rho=False)
    parser.add_argument("--runs", type=int, default=3, help="runs per loop-cost case")
    parser.add_argument("--loop-only", action="store_true", help="only the loop cost")
    args = parser.parse_args(argv)
    print("loop cost (vrmap run; ratio = (wall - engine - rays - planning) / engine):")
    loop_cost(args.runs)
    if args.loop_only:
        return
    robot, rho = robot_and_rho(parser, args)
    print(robot.summary())
    print("twist tracking (physics, open floor):")
    tracking(robot)
    print("physics real-time factor (headless):")
    real_time_factor(robot)
    print("scan time:")
    scan_times(robot, rho)


if __name__ == "__main__":
    main()
