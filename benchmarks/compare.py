"""vrmap against the baselines a user would pick instead, side by side on the same runs.

Run: python -m benchmarks.compare [--quick] [--workers N] [--executor local|dask [--address A]]
                                  [--robot FILE.urdf] [--rho R] [--out DIR]
                                  [--pairs N] [--worlds W,...] [--contenders C,...]

Every contender drives the same simulated robot (KinematicBase: PyBullet rays, the robot
placed at each target; `--robot`, default the built-in omni3) in the same worlds, from the
same seeded start/goal pairs drawn for its rho (`--rho`, default the robot's), with the
same sensor noise seed per pair. Prints the tables and writes DIR/results.md, the summary
DIR/results.json and the per-run records DIR/results-runs.csv (DIR: benchmarks/).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import datetime
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks import contenders as C
from benchmarks.pairs import END_MARGIN, PASSAGE_MARGIN, WORLDS, Pair, WorldSpec, make_pairs
from benchmarks.report import (
    decision_percentiles,
    goal_table,
    paired_table,
    results_json,
    summary_table,
)
from benchmarks.robotargs import robot_and_rho
from robot.bullet import p
from robot.description import RobotDescription, load_robot
from vrmap.app.batch import EXECUTORS, Trial, run_batch, worker_cache
from vrmap.app.cli import add_description
from vrmap.errors import SettingError

HERE = Path(__file__).resolve().parent
QUICK_PAIRS, FULL_PAIRS = 5, 20
"""Pairs per world with --quick and without."""

SPECS = {w.key: w for w in WORLDS}


def _pairs_task(settings: dict) -> dict:
    pairs = make_pairs(SPECS[settings["world"]], settings["count"], settings["rho"])
    return {"pairs": [dataclasses.asdict(p) for p in pairs]}


def _run_task(settings: dict) -> dict:
    """One run in a worker; the worker keeps one simulator per world and robot between runs.
    settings: world, pair, contender, robot (as given; None: the built-in), rho."""
    ws, pair = SPECS[settings["world"]], _pair(settings["pair"])
    setups = worker_cache()
    key = (ws.key, settings["robot"], settings["rho"])
    if key not in setups:
        setups[key] = C.Setup(ws.key, ws.load(), pair.start, load_robot(settings["robot"]),
                              settings["rho"])
    return C.run(setups[key], pair, settings["contender"]).to_dict()


def _pair(d: dict) -> Pair:
    return Pair(d["index"], tuple(d["start"]), tuple(d["goal"]), d["optimum"], d["seed"])


def _batch(fn, trials: list[Trial], args, label: str) -> list[dict]:
    """Run through vrmap.app.batch; a failed trial is printed and left out."""
    try:
        records = run_batch(fn, trials, executor=args.executor, workers=args.workers,
                            address=args.address, label=label)
    except SettingError as e:
        sys.exit(f"python -m benchmarks.compare: --{e.setting}: {e.why}")
    for r in records:
        if not r["ok"]:
            print(f"  {label} {r['key']} failed: {r['error']}", file=sys.stderr)
    return [r["result"] for r in records if r["ok"]]


def _csv_row(r: C.Record) -> dict:
    """A run's row of results-runs.csv: its decision times as their median and p99, ms."""
    row = r.to_dict()
    p50, p99 = decision_percentiles([r])
    del row["decision_ms"]
    return {**row, "decision_ms_median": p50, "decision_ms_p99": p99}


def machine() -> list[str]:
    """Lines describing this machine and software."""
    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return [
        f"- machine: {os.cpu_count()} CPUs (nproc), {model}, {platform.platform()}",
        f"- python {platform.python_version()}, numpy {np.__version__}, "
        f"pybullet API {p.getAPIVersion()}",
    ]


def notes(worlds: list[WorldSpec], count: int, robot: RobotDescription, rho: float) -> str:
    """The method section of results.md."""
    listed = ", ".join(w.describe() for w in worlds)
    maze = [w for w in worlds if w.max_path != float("inf")]
    restricted = "".join(
        f" In `{w.key}` pairs are restricted to an optimum of {w.min_path:g}-{w.max_path:g} m "
        f"(goal drawn among cells an 8-connected wavefront from the start reaches within "
        f"{w.max_path:g} m), so runs finish." for w in maze)
    scanners = ", ".join(f"{s.link}: {s.samples} beams, {s.max_range:g} m, σ = {100 * s.noise:g} cm"
                         for s in robot.scanners)
    headings = len(robot.scan_headings())
    turns = (f"; it turns on the spot through {headings} headings at every scan, its scanners "
             "not seeing all around" if headings > 1 else "")
    return f"""## Method

- Worlds: {listed}.
- {count} seeded start/goal pairs per world: both ends free for a disk of rho + {END_MARGIN} m
  (rho = {rho:g} m; a 5 cm grid may grow an obstacle by one cell more than rho), connected for
  rho + {PASSAGE_MARGIN} m (so no pair hinges on a C-space passage a few mm wide), optimum
  (for rho) at least 2 m.{restricted}
- Same robot, sensor and noise seed for every contender on a pair: {robot.summary()};
  {scanners}; KinematicBase (the robot is placed at each target{turns}).
- Contenders: `vrmap` = Params() (rmin 0.3, rmax 4.0, rth 0.04) with the default planner,
  `frontier` (global search optimistic only about space no cell has seen, around the walls
  the scans showed; docs/method.md); `vrmap-rtastar` = the same map with the paper's RTA*
  (depth 0, h erased per trial); `uniform-0.3` and `uniform-1.2` = RTA* with rmin = rmax
  fixed; `dstar-lite` = D* Lite (optimized,
  km + binary heap with lazy deletion) on a {C.GRID_CELL} m 8-connected occupancy grid over
  the room's bounds, obstacles grown by rho (cells whose centre is within rho of an occupied
  cell's square), unknown = free, no corner cutting, integer costs; grid updated from the same
  scans (vectorised ray sampling at half-cell spacing; inflation only around newly occupied
  cells), {C.LEG_M} m legs between rescans (string-pulled), a leg ends before a cell no
  scan has seen; `optimum` = World.shortest_path on the known map (visibility graph).
- Budgets: {C.MOVE_BUDGET} moves (graph maps: node moves; D* Lite: legs) and
  {C.CPU_BUDGET_S:g} s planning CPU per run; a budget-out is a failure (`step_limit`,
  `budget`). A run succeeds when it reaches the goal and the driven track keeps the robot's
  {robot.footprint_radius:.3f} m disk (its footprint radius) clear of the true obstacles
  (else `collision`).
- moves: vrmap node moves; D* Lite rescans (= legs, each followed by a plan repair);
  optimum: path legs. moves and path / optimum are over successful runs; CPU, CPU per move,
  map elements and memory over all runs.
- Planning CPU: process CPU time of the run minus the time spent inside the base's `scan`
  and `move_to` (PyBullet ray casting and placing the robot, shared by all contenders). It
  includes building the map from scans (vrmap: free distance, cells, rules A/B; D* Lite: the
  occupancy update, inflation, plan repair, path extraction). Optimum: the search only.
- Decision time (graph maps): the wall-clock time of each node visit's decision (free
  distance, cell, rules A/B, walls, the search; `vrmap.navigator.RunResult.decision_s`),
  pooled over the world's runs for its median and p99.
- Map elements: graph maps nodes + links + wall segments (frontier only); D* Lite the grid's
  cells over the bounds (all are allocated and hold g, rhs, occupancy and C-space); optimum:
  C-obstacle polygon vertices.
- Map memory: `benchmarks.memory.deep_sizeof` of what the method keeps between decisions:
  `sys.getsizeof` of every distinct reachable object (numpy arrays report their buffers;
  shared objects once; allocator overhead ignored). vrmap: the GraphMap (walls included) less
  the rows its per-node and per-wall arrays reserve for growth (every node's row holds
  m = 1000 free-distance samples, 8 kB, so nodes dominate); D* Lite: occupancy and C-space
  grids plus g, rhs (Python lists, 8 bytes a slot) and the open list; optimum: 16 bytes per
  vertex.
"""


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.compare", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true",
                        help=f"{QUICK_PAIRS} pairs per world instead of {FULL_PAIRS}")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes (default: number of cores)")
    parser.add_argument("--executor", choices=EXECUTORS, default="local")
    parser.add_argument("--address", help="dask: the scheduler to join (tcp://HOST:PORT)")
    parser.add_argument("--pairs", type=int, default=None,
                        help=f"pairs per world (default {FULL_PAIRS}, or {QUICK_PAIRS} with "
                             "--quick)")
    parser.add_argument("--worlds", default=",".join(SPECS),
                        help=f"comma-separated worlds (default all: {','.join(SPECS)})")
    parser.add_argument("--contenders", default=",".join(C.CONTENDERS),
                        help="comma-separated contenders (default all: "
                             f"{','.join(C.CONTENDERS)})")
    add_description(parser)
    parser.add_argument("--out", type=Path, default=HERE,
                        help="directory for results.md, results.json and results-runs.csv "
                             "(default benchmarks/)")
    args = parser.parse_args(argv)
    robot, rho = robot_and_rho(parser, args)
    out_dir = args.out
    count = args.pairs if args.pairs is not None else QUICK_PAIRS if args.quick else FULL_PAIRS
    if count < 1:
        parser.error(f"--pairs {args.pairs}: at least 1")
    asked = {"--worlds": args.worlds.split(","), "--contenders": args.contenders.split(",")}
    for flag, known in (("--worlds", SPECS), ("--contenders", C.CONTENDERS)):
        unknown = [k for k in asked[flag] if k not in known]
        if unknown:
            parser.error(f"{flag}: unknown {', '.join(unknown)} (known: {', '.join(known)})")
    worlds = [w for w in WORLDS if w.key in asked["--worlds"]]
    names = [n for n in C.CONTENDERS if n in asked["--contenders"]]
    command = "python -m benchmarks.compare " + " ".join(argv if argv is not None else sys.argv[1:])
    started = datetime.datetime.now(datetime.UTC)
    t0 = time.perf_counter()
    for w in worlds:
        if w.max_path != float("inf"):
            print(f"{w.key}: pairs restricted to an optimum of {w.min_path:g}-{w.max_path:g} m "
                  "so runs finish", flush=True)
    drawn = _batch(_pairs_task, [Trial(w.key, {"world": w.key, "count": count,
                                               "rho": rho}) for w in worlds], args, "pairs")
    if len(drawn) != len(worlds):
        sys.exit("python -m benchmarks.compare: drawing pairs failed (above)")
    pairs = {w.key: [_pair(p) for p in d["pairs"]] for w, d in zip(worlds, drawn, strict=True)}
    print(f"pairs drawn in {time.perf_counter() - t0:.0f} s", flush=True)
    tasks = [Trial(f"{w.key}-{p.index:03d}-{n}", {"world": w.key, "pair": dataclasses.asdict(p),
                                                  "contender": n, "robot": args.robot,
                                                  "rho": rho})
             for w in worlds for p in pairs[w.key] for n in names]
    records = [C.Record(**r) for r in _batch(_run_task, tasks, args, "runs")]
    records.sort(key=lambda r: (r.world, r.pair, names.index(r.contender)))
    wall = time.perf_counter() - t0
    keys = [w.key for w in worlds]
    table = summary_table(records, keys, names)
    paired = "\n\n".join(paired_table(records, keys, a=a) for a in ("vrmap", "vrmap-rtastar")
                         if a in names and "dstar-lite" in names)
    summary = {"robot": {"name": robot.name, "urdf": robot.source, "rho": rho},
               **results_json(records, keys, names)}
    goals = goal_table(summary)
    print(table, "\n", goals, "\n", paired, sep="\n")
    text = "\n".join([
        "# vrmap against the baselines",
        "",
        f"- command: `{command.strip()}` ({args.workers or os.cpu_count()} workers, "
        f"{args.executor}), {wall / 60:.1f} min wall",
        f"- robot: {robot.summary()}; planning for rho = {rho:g} m",
        f"- date: {started:%Y-%m-%d %H:%M} UTC",
        *machine(),
        "",
        "## Per world and contender",
        "",
        table,
        "",
        "## The goals of issues 15 and 28 (vrmap = the frontier planner)",
        "",
        goals,
        "",
        "## vrmap against D* Lite on the same runs",
        "",
        "Medians of per-pair ratios over the pairs both reached; first the default planner "
        "(frontier), then the paper's (RTA*).",
        "",
        paired,
        "",
        notes(worlds, count, robot, rho),
    ])
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "results.md").write_text(text)
    (out_dir / "results.json").write_text(json.dumps(summary, indent=1) + "\n")
    runs_csv = out_dir / "results-runs.csv"
    with runs_csv.open("w", newline="") as f:
        rows = [_csv_row(r) for r in records]
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(f"\nwrote results.md, results.json and {runs_csv.name} in {out_dir} "
          f"({wall / 60:.1f} min)")


if __name__ == "__main__":
    main()
